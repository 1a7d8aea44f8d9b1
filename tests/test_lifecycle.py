"""bha_advisor_lifecycle_node as a separate process, driven through its lifecycle services.

The test process calls ``~/change_state`` and ``~/get_state`` (lifecycle_msgs) over real DDS
and publishes WOB, steering and survey samples in every state: the node advises only while
active. Samples sent while it is not active never reach the advisor (the advisory published
on the next activation shows it), and its --help lists exactly its graph while active.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from bha_advisor_msgs.msg import Advisory
from lifecycle_msgs.msg import Transition
from nodegraph import BIN, LifecycleClient, call, help_listing, node_graph, resolve
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rosutil import PARAMS_FILE, Harness, stop_node

from bha_advisor.params.calibration_state import assembly_hash, load_state
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.ros.node import INTERFACE, SERVICE, SUBSCRIBES
from bha_advisor.ros.profiles import LATCHED_QOS
from bha_advisor.twin.advisor import AdvisoryFlag

INC = math.pi / 8
MODEL, SETTINGS = build_from_params(params_from_yaml(PARAMS_FILE))
PROGRAM = "bha_advisor_lifecycle_node"
WAIT_S = 30.0  # s: the longest any step waits on a loaded machine
RESEND_S = 0.5  # s between resends while a new subscription's data path completes


def start_lifecycle_node(*ros_args: str) -> subprocess.Popen[str]:
    args = [str(BIN / PROGRAM), "--ros-args", "--params-file", str(PARAMS_FILE), *ros_args]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ))


class Rig:
    """The node process, a harness publishing the inputs, and the lifecycle client."""

    def __init__(self, proc: subprocess.Popen[str], name: str) -> None:
        self.proc = proc
        self.h = Harness(name)
        self.lc = LifecycleClient(self.h.node, lambda: self.h.executor.spin_once(timeout_sec=0.05))
        self.t = 10.0  # s: input stamps, increasing through the test
        self.seen: list[Advisory] = []  # every advisory received, in order (never pruned)
        self.h.node.create_subscription(Advisory, "advisory", self.seen.append, LATCHED_QOS)

    def transition(self, transition_id: int, expect_state: str) -> None:
        assert self.lc.change(transition_id), f"transition {transition_id} refused"
        assert self.lc.state() == expect_state

    def activate(self) -> Advisory:
        """Activate the node; the first advisory received from then on (the current one, latched)."""
        mark = len(self.seen)
        self.transition(Transition.TRANSITION_ACTIVATE, "active")
        assert self.h.wait_for(lambda: len(self.seen) > mark, WAIT_S), f"no advisory within {WAIT_S} s"
        return self.seen[mark]

    def send(self, wob_n: float, force_n: float = 3e3) -> None:
        self.t += 10.0
        self.h.send_wob(self.t, wob_n)
        self.h.send_steer(self.t + 0.01, force_n)

    def advise(self, wob_n: float, force_n: float = 3e3) -> Advisory:
        """Send WOB and steering until the advisory of these values arrives (bounded): a new
        subscription's data path may complete after the graph shows it."""
        self.h.wait_subscribers(timeout_s=WAIT_S)
        end = time.monotonic() + WAIT_S
        start = len(self.seen)

        def found() -> list[Advisory]:
            return [a for a in self.seen[start:] if a.wob_n == wob_n and a.force_n == force_n]

        while time.monotonic() < end:
            self.send(wob_n, force_n)
            if self.h.wait_for(lambda: bool(found()), RESEND_S):
                return found()[0]
        raise AssertionError(f"no advisory for wob_n={wob_n} within {WAIT_S} s")

    def close(self) -> tuple[int, str]:
        self.h.close()
        return stop_node(self.proc, signal.SIGINT)


@pytest.fixture(params=["events", "single"])
def rig(request: pytest.FixtureRequest) -> Iterator[Rig]:
    r = Rig(start_lifecycle_node("-p", f"executor:={request.param}"), f"lc_harness_{request.param}")
    try:
        yield r
    finally:
        code, out = r.close()
        assert code == 0 and "Traceback" not in out, out


def test_advises_only_while_active(rig: Rig) -> None:
    h, lc = rig.h, rig.lc
    assert lc.state() == "unconfigured"
    rig.send(140e3)  # unconfigured: no advisor, no subscription
    rig.transition(Transition.TRANSITION_CONFIGURE, "inactive")
    rig.send(141e3)  # inactive: the publishers exist, the subscriptions do not
    h.send_survey(rig.t + 0.02, 1000.0, INC)  # latched: delivered once the node subscribes
    assert not rig.seen, "an advisory before the first activation"

    first = rig.activate()  # the current advisory, latched: no WOB was ever received
    assert first.validity_mask & AdvisoryFlag.INPUT_MISSING
    assert any("wob never received" in r for r in first.reasons), first.reasons
    adv = rig.advise(150e3)
    p = MODEL.predict(150e3, 3e3, INC)
    assert adv.build_rate_deg_per_30m == p.build_rate_deg_per_30m and adv.survey_md_m == 1000.0
    assert adv.recommended_force_n == pytest.approx(
        MODEL.steer(150e3, INC, SETTINGS.target_build_rate_deg_per_30m).force_n, rel=1e-12)

    rig.transition(Transition.TRANSITION_DEACTIVATE, "inactive")
    rig.send(160e3)  # inactive again: never reaches the advisor
    again = rig.activate()  # re-published on activation: still the last active input
    assert again.wob_n == 150e3, again.wob_n
    assert rig.advise(170e3).build_rate_deg_per_30m == MODEL.predict(170e3, 3e3, INC).build_rate_deg_per_30m
    assert all(a.wob_n not in (140e3, 141e3, 160e3) for a in rig.seen), "an input sent while not active"

    # cleanup drops the advisor and its publishers; configure builds a new one
    rig.transition(Transition.TRANSITION_DEACTIVATE, "inactive")
    rig.transition(Transition.TRANSITION_CLEANUP, "unconfigured")
    assert h.wait_for(lambda: h.node.count_publishers("/advisory") == 0, WAIT_S)
    rig.transition(Transition.TRANSITION_CONFIGURE, "inactive")
    fresh = rig.activate()
    assert any("wob never received" in r for r in fresh.reasons), fresh.reasons

    # shutdown from active: finalized, the process stays up until it is stopped
    rig.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN, "finalized")
    assert h.wait_for(lambda: h.node.count_publishers("/advisory") == 0, WAIT_S)
    assert rig.proc.poll() is None


def _graph_becomes(rig: Rig, expected: dict[str, set[tuple[str, str]]]) -> None:
    """Wait (bounded) for the node's graph to equal ``expected``; assert it does."""
    end = time.monotonic() + WAIT_S
    graph = node_graph(rig.h.node)
    while time.monotonic() < end and graph != expected:
        rig.h.executor.spin_once(timeout_sec=0.05)
        graph = node_graph(rig.h.node)
    for role in expected:
        assert graph[role] == expected[role], (role, graph[role] ^ expected[role])


def test_each_state_has_its_graph_and_help_lists_the_active_one() -> None:
    """Unconfigured: only what rclpy and rcl_lifecycle create; inactive: the advisor's publishers
    too; active: everything --help lists (the inputs and the reset service on top)."""
    roles, params = help_listing(PROGRAM)
    own = {resolve(e.default_name) for e in INTERFACE}
    inputs = {resolve(e.default_name) for e in INTERFACE if e.role in (SUBSCRIBES, SERVICE)}

    def without(names: set[str]) -> dict[str, set[tuple[str, str]]]:
        return {role: {(n, t) for n, t in pairs if n not in names} for role, pairs in roles.items()}

    rig = Rig(start_lifecycle_node(), "lc_help_harness")
    try:
        assert rig.lc.parameter_names() == params  # declared in every state
        _graph_becomes(rig, without(own))
        rig.transition(Transition.TRANSITION_CONFIGURE, "inactive")
        _graph_becomes(rig, without(inputs))
        rig.transition(Transition.TRANSITION_ACTIVATE, "active")
        _graph_becomes(rig, roles)
        rig.transition(Transition.TRANSITION_DEACTIVATE, "inactive")
        _graph_becomes(rig, without(inputs))
    finally:
        code, out = rig.close()
    assert code == 0 and "Traceback" not in out, out


def _set_parameter(rig: Rig, name: str, value: float) -> bool:
    client = rig.h.node.create_client(SetParameters, "/bha_advisor/set_parameters")
    req = SetParameters.Request()
    req.parameters = [ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                                    double_value=value))]
    res = call(rig.h.node, lambda: rig.h.executor.spin_once(timeout_sec=0.05), client, req)
    return bool(res.results[0].successful)


def test_configure_fails_on_a_set_that_builds_no_model_and_recovers(tmp_path: Path) -> None:
    """lambda3 inconsistent with the length: configure fails, the node stays unconfigured and
    says why; a consistent value (accepted by the same rule as the plain node's) configures."""
    rig = Rig(start_lifecycle_node("-p", "assembly.lambda3_m:=2.0"), "lc_bad_harness")
    try:
        assert rig.lc.state() == "unconfigured"
        assert not rig.lc.change(Transition.TRANSITION_CONFIGURE)
        assert rig.lc.state() == "unconfigured"
        assert not _set_parameter(rig, "assembly.length_m", 1000.0)  # outside its range: refused
        good = float(params_from_yaml(PARAMS_FILE)["assembly.lambda3_m"])
        assert _set_parameter(rig, "assembly.lambda3_m", good)
        rig.transition(Transition.TRANSITION_CONFIGURE, "inactive")
        rig.h.send_survey(1.0, 1000.0, INC)
        rig.transition(Transition.TRANSITION_ACTIVATE, "active")
        adv = rig.advise(150e3)
        assert adv.survey_md_m == 1000.0
        assert adv.build_rate_deg_per_30m == MODEL.predict(150e3, 3e3, INC).build_rate_deg_per_30m
    finally:
        code, out = rig.close()
    assert code == 0 and "Traceback" not in out, out
    assert "configure failed" in out and "k1+k2+k3+k4" in out, out


def test_cleanup_saves_the_calibration_state(tmp_path: Path) -> None:
    """The state file is written by cleanup (and after each update), loadable for this assembly."""
    state = tmp_path / "state.yaml"
    rig = Rig(start_lifecycle_node("-p", f"calibration.state_path:={state}"), "lc_state_harness")
    try:
        rig.transition(Transition.TRANSITION_CONFIGURE, "inactive")
        rig.activate()
        rig.transition(Transition.TRANSITION_DEACTIVATE, "inactive")
        assert not state.exists()  # no update yet: nothing written
        rig.transition(Transition.TRANSITION_CLEANUP, "unconfigured")
        assert state.is_file()
        loaded = load_state(state, assembly_hash(params_from_yaml(PARAMS_FILE)))
        assert loaded.updates == 0
    finally:
        code, out = rig.close()
    assert code == 0 and "Traceback" not in out, out
