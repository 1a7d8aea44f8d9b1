"""End to end on real processes: ``wits-serve`` a bag -> the WITS bridge -> the advisor node.

Real TCP on loopback between the simulator and the bridge, real DDS between the bridge, the
node and this test. The advisories must equal those of the offline replay of the same inputs
(the served bytes parsed by the codec offline), to the rules of ``test_live.py``.
"""

from __future__ import annotations

import math
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from bha_advisor_msgs.msg import Advisory, SteeringCommand, SurveyStation, WeightOnBit
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosutil import PARAMS_FILE, Harness, start_node, stop_node

from bha_advisor.bag.bags import BagWriter, read_all
from bha_advisor.jobs.replay import replay
from bha_advisor.msgs.messages import INPUT_TOPICS, sample_to_dict
from bha_advisor.params.table import params_from_yaml
from bha_advisor.rig.wits_map import load_map
from bha_advisor.rig.wits_sim import Faults, build_units, decode_units, samples_from_bag
from bha_advisor.ros.wits_bridge import DIAGNOSTIC_NAME
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample

REPO = Path(__file__).resolve().parents[1]
CLI = Path(sys.executable).with_name("bha-advisor")
BRIDGE_EXE = Path(sys.executable).with_name("bha_advisor_wits_bridge")
BAG = REPO / "bags" / "synthetic.mcap"
# 10 h of synthetic drilling in 36 s: about 200 frames/s. At 3000x (600 frames/s, test_live's
# rate) a node starved of CPU on a loaded 2-core machine (load average 15+, with the bridge as
# a third busy process) falls behind, its two input queues are served in bursts and a WOB and
# the steering command of one step swap places 5-18 % of the time, so fewer than 95 % of the
# offline input combinations occur live; at 1000x all 7,127 did, at load average 22.
RATE = 1000.0
CATCH_UP_S = 180.0  # s the bridge and the node get to work through what the simulator sent
FAULTS = Faults(split=True, garbage_every=7, drop_every=1500, null_every=13, seed=5)
NS = 1_000_000_000


def _ns(t: Any) -> int:
    return int(t.sec) * NS + int(t.nanosec)


def _key(a: Any) -> tuple[int, int, int]:
    return _ns(a.wob_stamp), _ns(a.force_stamp), _ns(a.survey_stamp)


def _bridge_values(h: Harness) -> dict[str, str]:
    """The key/values of the bridge's newest diagnostics (empty before the first)."""
    for d in reversed(h.diagnostics):
        for st in d.status:
            if st.name == DIAGNOSTIC_NAME:
                return {kv.key: kv.value for kv in st.values}
    return {}


def _bridge_subscribers(h: Harness) -> int:
    """The fewest subscribers of one input, as the bridge's newest diagnostics count them (0: none yet)."""
    values = _bridge_values(h)
    return min(int(values.get(f"subscribers{t}", "0")) for t in ("/wob", "/rss_command", "/survey"))


def _fault_args(f: Faults) -> list[str]:
    if f == Faults():
        return []
    return ["--split", "--garbage-every", str(f.garbage_every), "--drop-every", str(f.drop_every),
            "--null-every", str(f.null_every), "--seed", str(f.seed)]


@pytest.mark.slow
@pytest.mark.parametrize("faults", [Faults(), FAULTS], ids=["clean", "faults"])
def test_wits_serve_bridge_node_equals_offline_replay(tmp_path: Path, faults: Faults) -> None:
    """Tolerances as test_live: every matched advisory equal to the offline one (build rate,
    tilt, recommended force, overgauge to rel 1e-12; status and mask equal); at least 95 % of
    the offline advisories seen live; the last advisories equal. The inputs the bridge
    published: none lost at the start; every sample of the clean stream, every survey and at
    least 99 % of the WOB and steering samples of the faulty one; each equal to its sample of
    the offline decode.
    """
    params = params_from_yaml(PARAMS_FILE)
    wits_map = load_map()
    force_max_n = float(params["actuator.force_max_n"])
    expected = decode_units(build_units(samples_from_bag(BAG), wits_map, force_max_n, faults), wits_map,
                            force_max_n)
    inputs_bag = tmp_path / "wits_inputs.mcap"
    with BagWriter(inputs_bag) as w:
        for s in expected:
            type_name, d = sample_to_dict(s)
            w.write(INPUT_TOPICS[type_name], type_name, d, s.stamp_ns)
    replay(inputs_bag, tmp_path / "offline", params, progress=False)
    offline_msgs, _ = read_all(tmp_path / "offline" / "advisories.mcap")
    offline = {_key(d): d for d in (m.decode() for m in offline_msgs)}

    node = start_node("-p", "qos.advisory_depth:=100000")
    h = Harness("wits_e2e_harness")
    deep = QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
    live: list[Advisory] = []
    got: dict[str, list[Any]] = {"wob": [], "steer": [], "survey": []}
    h.node.create_subscription(Advisory, "advisory", live.append, deep)
    subs = [h.node.create_subscription(WeightOnBit, "wob", got["wob"].append, QoSProfile(depth=100000)),
            h.node.create_subscription(SteeringCommand, "rss_command", got["steer"].append,
                                       QoSProfile(depth=100000)),
            h.node.create_subscription(SurveyStation, "survey", got["survey"].append, deep)]
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    # The bridge first (it retries the connection), so that every subscription is matched before
    # the first frame: both ends of each match (this test's readers see the bridge's writers;
    # the bridge's diagnostics count two subscribers, the node and this test, on each input).
    # The bridge's first sample of each topic then waits for both acknowledgements, so no
    # sample may be lost at the start.
    bridge = subprocess.Popen([str(BRIDGE_EXE), "--ros-args", "-p", f"wits.port:={port}",
                               "-p", "wits.reconnect_min_s:=0.05", "-p", "wits.reconnect_max_s:=0.2"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    serve: subprocess.Popen[str] | None = None
    try:
        assert h.wait_for(lambda: bool(live), 20.0)  # the node is up (its latched first advisory)
        for sub in subs:
            assert h.wait_for(lambda s=sub: s.get_publisher_count() >= 1, 20.0), sub.topic_name  # type: ignore[misc]
        assert h.wait_for(lambda: _bridge_subscribers(h) >= 2, 20.0), _bridge_subscribers(h)
        serve = subprocess.Popen([str(CLI), "wits-serve", str(BAG), "--port", str(port), "--rate", str(RATE),
                                  *_fault_args(faults)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True)
        end = time.monotonic() + 180.0
        while serve.poll() is None and time.monotonic() < end:
            h.spin_for(0.1)
        serve_out, serve_err = serve.communicate(timeout=10)
        assert serve.returncode == 0, serve_out + serve_err
        # The bridge and the node may be far behind the simulator on a loaded machine: wait
        # until the bridge has read everything (link closed) and this test has every sample
        # it published, and the node has advised on the last inputs.
        last = _key(offline_msgs[-1].decode())

        def caught_up() -> bool:
            st = _bridge_values(h)
            return (st.get("connected") == "false"
                    and all(int(st.get(f"published.{name}", "-1")) == len(got[kind])
                            for kind, name in (("wob", "wob"), ("steer", "steering"), ("survey", "survey")))
                    and bool(live) and _key(live[-1]) == last)

        h.wait_for(caught_up, CATCH_UP_S)
    finally:
        h.close()
        if serve is not None and serve.poll() is None:
            serve.kill()
        code_b, out_b = stop_node(bridge, signal.SIGINT)
        code, out = stop_node(node, signal.SIGINT)
    assert code == 0, out
    assert code_b == 0, out_b
    assert "Traceback" not in out_b

    # The inputs, as the bridge published them.
    by_stamp = {(type(s).__name__, s.stamp_ns): s for s in expected}
    kinds = {"wob": WobSample, "steer": SteeringSample, "survey": SurveySample}
    for kind, msgs in got.items():
        assert msgs, kind
        stamps = sorted(s.stamp_ns for s in expected if isinstance(s, kinds[kind]))
        # No start-up loss: the first sample the simulator served arrived. Then every sample
        # of a clean stream, and every survey and 99 % of the WOB and steering samples of a
        # faulty one (a dropped connection cuts the record in flight).
        first = min(_ns(m.header.stamp) for m in msgs)
        lost_at_start = sum(1 for t in stamps if t < first)
        assert lost_at_start == 0, f"{kind}: the first {lost_at_start} samples were lost"
        need = len(stamps) if kind == "survey" or faults == Faults() else 0.99 * len(stamps)
        assert len(msgs) >= need, (kind, len(msgs), len(stamps))
        for msg in msgs:
            s = by_stamp[(kinds[kind].__name__, _ns(msg.header.stamp))]
            for name in type(s).__dataclass_fields__:
                if name not in ("stamp_ns", "stamp_problem"):  # stamps matched above
                    x, y = getattr(msg, name), getattr(s, name)
                    assert (math.isnan(x) and math.isnan(y)) or x == y, (kind, name, x, y)
    if faults.drop_every:
        assert "closed the connection" in out_b  # the drops happened and were survived

    # The advisories, matched by the stamps of the inputs they used (test_live's rules).
    matched = [a for a in live if _key(a) in offline]
    assert len(matched) >= 0.95 * len(offline), (len(matched), len(offline), len(live))
    for a in matched:
        o = offline[_key(a)]
        for f in ("build_rate_deg_per_30m", "bit_tilt_rad", "recommended_force_n", "overgauge"):
            x, y = getattr(a, f), getattr(o, f)
            assert (math.isnan(x) and math.isnan(y)) or abs(x - y) <= 1e-12 * abs(y), (f, x, y)
        assert a.status == o.status and a.validity_mask == o.validity_mask
    assert _key(live[-1]) == _key(offline_msgs[-1].decode())
