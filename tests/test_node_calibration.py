"""The running node's calibration: the latched topic, the state file across restarts, reset.

Real bha_advisor_node subprocesses on real DDS (tests/rosutil.py). Each test remaps its own
topics so that nothing leaks between them.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
from collections.abc import Sequence
from pathlib import Path

import pytest
from bha_advisor_msgs.msg import CalibrationState
from rosutil import PARAMS_FILE, Harness, params_for_any_node, start_node, stop_node
from std_srvs.srv import Trigger

from bha_advisor.model.dimensional import StationaryModel
from bha_advisor.params.calibration_state import load_state
from bha_advisor.params.table import build_from_params, params_from_yaml, rated_steering_gain
from bha_advisor.ros.profiles import LATCHED_QOS
from bha_advisor.units import curvature_to_dls_deg_per_30m

INC = 0.6
WOB = 150e3
FORCE_N = 5e3  # the steering force commanded while drilling (_learn)
MEASURED_BUILD_DEG_PER_30M = 1.5  # what the surveys of _learn show: 1.5 deg over each 30 m


def _build_deg_per_30m(values: Sequence[float], model: StationaryModel) -> float:
    """The build rate a calibration state (g_Phi, g_w, b_b deg/30 m, ...) predicts where _learn drilled."""
    t = model.curvature_terms(WOB, INC + math.radians(1.5))
    k = values[0] * t.per_force_per_m_n * FORCE_N + values[1] * t.weight_per_m
    return curvature_to_dls_deg_per_30m(k) + values[2]


def _remaps(tag: str) -> list[str]:
    pairs = (("__node", f"cal_{tag}"), ("wob", f"wob_{tag}"), ("rss_command", f"rss_{tag}"),
             ("survey", f"survey_{tag}"), ("advisory", f"advisory_{tag}"),
             ("calibration", f"calibration_{tag}"))
    return [x for a, b in pairs for x in ("-r", f"{a}:={b}")]


class CalHarness(Harness):
    """The harness on one test's topics, also listening to the calibration topic."""

    def __init__(self, tag: str) -> None:
        super().__init__(f"cal_harness_{tag}")
        from bha_advisor_msgs.msg import SteeringCommand, SurveyStation, WeightOnBit

        from bha_advisor.ros.profiles import SURVEY_QOS, input_qos

        n = self.node
        self.wob = n.create_publisher(WeightOnBit, f"wob_{tag}", input_qos(100))
        self.steer = n.create_publisher(SteeringCommand, f"rss_{tag}", input_qos(100))
        self.survey = n.create_publisher(SurveyStation, f"survey_{tag}", SURVEY_QOS)
        self.states: list[CalibrationState] = []
        n.create_subscription(CalibrationState, f"calibration_{tag}", self.states.append, LATCHED_QOS)
        self.reset = n.create_client(Trigger, f"/cal_{tag}/reset_calibration")

    def wait_state(self, pred, timeout_s: float = 15.0) -> CalibrationState:  # type: ignore[no-untyped-def]
        assert self.wait_for(lambda: any(pred(s) for s in self.states), timeout_s), [
            (s.updates, s.load_error) for s in self.states]
        return next(s for s in reversed(self.states) if pred(s))

    def drill(self, t0: float, md0: float, n: int, force: float) -> None:
        """n WOB samples, 1 m apart in bit depth, with a steering command each."""
        for k in range(n):
            self.send_wob(t0 + k, WOB, md0 + k)
            self.send_steer(t0 + k + 0.5, force)
            self.spin_for(0.005)


def _learn(h: CalHarness) -> None:
    """Two survey intervals that build other than the prior predicts (with the shipped rating,
    6 deg/30 m at 100 %, 5 kN commands 4 deg/30 m; the physics alone 0.1): the twin must learn."""
    h.send_survey(1.0, 1000.0, INC)
    h.drill(2.0, 1000.0, 35, FORCE_N)
    h.send_survey(40.0, 1030.0, INC + math.radians(MEASURED_BUILD_DEG_PER_30M))
    h.drill(41.0, 1035.0, 30, FORCE_N)
    h.send_survey(80.0, 1060.0, INC + math.radians(3.0))


@pytest.mark.parametrize("executor", ["events"])
def test_calibration_topic_state_file_restart_and_reset(tmp_path: Path, executor: str) -> None:
    state_file = tmp_path / "state.yaml"
    args = [*_remaps("a"), "-p", f"executor:={executor}", "-p", "calibration.mode:=online",
            "-p", f"calibration.state_path:={state_file}"]
    proc = start_node(*args, params_file=params_for_any_node(tmp_path))
    h = CalHarness("a")
    try:
        h.wait_subscribers(timeout_s=20.0)
        first = h.wait_state(lambda s: True)  # latched at start: the prior
        assert first.updates == 0 and first.mode == "online" and first.load_error == ""
        assert list(first.names) == ["steering_gain", "gravity_gain", "build_bias_deg_per_30m",
                                     "walk_bias_deg_per_30m"]
        _learn(h)
        learnt = h.wait_state(lambda s: s.updates == 2)
        model, _ = build_from_params(params_from_yaml(PARAMS_FILE))
        prior_miss = abs(_build_deg_per_30m(first.values, model) - MEASURED_BUILD_DEG_PER_30M)
        learnt_miss = abs(_build_deg_per_30m(learnt.values, model) - MEASURED_BUILD_DEG_PER_30M)
        assert prior_miss > 1.0 and learnt_miss < 0.25 * prior_miss, (prior_miss, learnt_miss)
        assert learnt.last_station_md_m == 1060.0 and len(learnt.covariance) == 16
        saved = load_state(state_file, learnt.assembly_hash)
        assert saved.updates == 2
    finally:
        h.close()
        code, out = stop_node(proc, signal.SIGINT)
    assert code == 0 and "Traceback" not in out, out
    assert load_state(state_file, learnt.assembly_hash).updates == 2  # saved at shutdown too

    # A restart does not forget the well.
    proc = start_node(*args, params_file=params_for_any_node(tmp_path))
    h = CalHarness("a")
    try:
        h.wait_subscribers(timeout_s=20.0)
        again = h.wait_state(lambda s: s.updates == 2)
        assert again.values[2] == pytest.approx(learnt.values[2], rel=1e-12)
        assert h.reset.wait_for_service(timeout_sec=10.0)
        fut = h.reset.call_async(Trigger.Request())
        assert h.wait_for(fut.done, 10.0) and fut.result().success
        reset = h.wait_state(lambda s: s.updates == 0)
        assert list(reset.values) == list(first.values) and reset.values[2] == 0.0  # the prior again
        assert reset.values[0] == pytest.approx(rated_steering_gain(params_from_yaml(PARAMS_FILE), model))
    finally:
        h.close()
        code, out = stop_node(proc, signal.SIGINT)
    assert code == 0 and "Traceback" not in out, out
    assert load_state(state_file, learnt.assembly_hash).updates == 0


def _learnt_state(tmp_path: Path, tag: str, state_file: Path) -> None:
    """A state learnt by the running node with the shipped assembly, saved at ``state_file``."""
    proc = start_node(*_remaps(tag), "-p", "calibration.mode:=online", "-p",
                      f"calibration.state_path:={state_file}", params_file=params_for_any_node(tmp_path))
    h = CalHarness(tag)
    try:
        h.wait_subscribers(timeout_s=20.0)
        _learn(h)
        h.wait_state(lambda s: s.updates == 2)
    finally:
        h.close()
        code, out = stop_node(proc, signal.SIGINT)
    assert code == 0, out


def _make(kind: str, path: Path, tmp_path: Path, tag: str) -> None:
    if kind == "corrupt state":
        path.write_text("format: [\n")
    elif kind == "a bag":
        path.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 8)
    elif kind == "a folder":
        path.mkdir()
        (path / "keep.txt").write_text("the user's")
    elif kind == "a FIFO":
        os.mkfifo(path)
    elif kind == "another assembly's state":
        _learnt_state(tmp_path, tag, path)
    elif kind == "a tampered state":
        _learnt_state(tmp_path, tag, path)
        path.write_text(path.read_text().replace("updates: 2", "updates: 100000000000000000000000000000"))


def _snapshot(path: Path) -> object:
    if path.is_fifo():
        return "fifo"
    if path.is_dir():
        return sorted((p.name, p.read_bytes()) for p in path.iterdir())
    return path.read_bytes()


@pytest.mark.parametrize(("kind", "extra", "needle"), [
    ("corrupt state", [], "is not valid YAML"),
    ("a bag", [], "is not valid YAML"),
    ("a folder", [], "is a directory"),
    ("a FIFO", [], "is a FIFO"),
    ("another assembly's state", ["-p", "assembly.od_m:=0.2"], "belongs to another assembly"),
    ("a tampered state", [], "field 'updates'"),
])
def test_a_state_path_that_is_not_our_state_stops_the_start_and_nothing_is_moved(
        tmp_path: Path, kind: str, extra: list[str], needle: str) -> None:
    """The node refuses at start-up (exit 2, one line naming the path), reads no more than the
    bound, never waits on a FIFO, and leaves the path exactly as it was."""
    state_file = tmp_path / "state.yaml"
    tag = "r" + "".join(c for c in kind if c.isalpha())
    _make(kind, state_file, tmp_path, tag)
    before = _snapshot(state_file)
    proc = start_node(*_remaps(tag), "-p", "calibration.mode:=online", "-p",
                      f"calibration.state_path:={state_file}", *extra,
                      params_file=params_for_any_node(tmp_path))
    try:
        out, err = proc.communicate(timeout=120)  # generous: it must exit by itself, not hang
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate(timeout=30)
        raise AssertionError(f"the node did not exit on {kind}: {out + err}") from None
    assert proc.returncode == 2, out + err
    lines = [ln for ln in err.splitlines() if "error" in ln]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert needle in lines[0] and str(state_file) in lines[0] and "calibration.state_path" in lines[0], lines
    assert _snapshot(state_file) == before  # not moved, not overwritten
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("state")) == ["state.yaml"]


@pytest.mark.parametrize("where", ["a missing folder", "a file as the folder"])
def test_a_state_path_whose_folder_cannot_hold_it_stops_the_start(tmp_path: Path, where: str) -> None:
    """A state learnt for hours would be lost at shutdown: refused at start-up (exit 2) instead."""
    if where == "a missing folder":
        state_file = tmp_path / "missing" / "state.yaml"
    else:
        (tmp_path / "notes.txt").write_text("the user's")
        state_file = tmp_path / "notes.txt" / "state.yaml"
    tag = "f" + "".join(c for c in where if c.isalpha())
    params = params_for_any_node(tmp_path)
    before = {p: _snapshot(p) for p in tmp_path.iterdir()}
    proc = start_node(*_remaps(tag), "-p", "calibration.mode:=online", "-p",
                      f"calibration.state_path:={state_file}", params_file=params)
    try:
        out, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate(timeout=30)
        raise AssertionError(f"the node did not exit on {where}: {out + err}") from None
    assert proc.returncode == 2, out + err
    lines = [ln for ln in err.splitlines() if "error" in ln]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "calibration.state_path" in lines[0] and "cannot be written: the folder" in lines[0], lines
    assert f"{state_file.parent} {'does not exist' if 'missing' in where else 'is not a folder'}" in lines[0]
    assert {p: _snapshot(p) for p in tmp_path.iterdir()} == before  # nothing created, nothing changed
