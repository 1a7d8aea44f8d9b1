"""bha_advisor_node as a separate process with the shipped parameters, on real DDS.

The test process publishes the inputs and checks the advisories against the model, then
sends the whole bad-rig-data list and checks that the node stays up, flags each case with
the field and value, and answers a good input correctly afterwards.
"""

from __future__ import annotations

import math
import signal
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from rosutil import PARAMS_FILE, Harness, start_node, stop_node

from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.advisor import AdvisoryFlag

INC = math.pi / 8
SHIPPED = params_from_yaml(PARAMS_FILE)
MODEL, SETTINGS = build_from_params(SHIPPED)
TARGET = SETTINGS.target_build_rate_deg_per_30m


@pytest.fixture(scope="module", params=["events", "single"])
def live(request: pytest.FixtureRequest) -> Iterator[tuple[Harness, subprocess.Popen[str]]]:
    """The node with the shipped params, once per executor."""
    proc = start_node("-p", f"executor:={request.param}")
    h = Harness("mp_harness")
    try:
        h.wait_subscribers(timeout_s=20.0)
        yield h, proc
    finally:
        h.close()
        code, out = stop_node(proc, signal.SIGINT)
        assert code == 0, out
        assert "Traceback" not in out, out


def md_at(t: float) -> float:
    """Survey md (m) for a stamp t (s): increasing with the stamps across all tests, at a rate the
    bit can drill (0.1 m/s = 360 m/h: a faster one is an implausible depth jump)."""
    return 1000.0 + 0.1 * t


def _good(h: Harness, t: float, wob: float = 150e3, force: float = 3e3, md: float | None = None,
          timeout_s: float = 10.0):
    md = md_at(t) if md is None else md
    h.send_wob(t, wob)
    h.send_steer(t + 0.01, force)
    h.send_survey(t + 0.02, md, INC)
    return h.wait_advisory(lambda a: a.wob_n == wob and a.force_n == force and a.survey_md_m == md
                           and a.survey_stamp.sec == int(t + 0.02) and a.validity_mask == 0, timeout_s)


def test_advisory_equals_model(live: tuple[Harness, subprocess.Popen[str]]) -> None:
    h, proc = live
    adv = _good(h, 10.0)
    p = MODEL.predict(150e3, 3e3, INC)
    assert adv.status == 0
    assert adv.build_rate_deg_per_30m == p.build_rate_deg_per_30m
    assert adv.curvature_per_m == p.curvature_per_m and adv.overgauge == p.overgauge
    assert adv.tendency == p.tendency and adv.region == p.region
    s = MODEL.steer(150e3, INC, TARGET)  # the inverse: equal to round-off (rel 1e-12)
    assert adv.recommended_force_n == pytest.approx(s.force_n, rel=1e-12)
    assert (adv.achievable_min_deg_per_30m, adv.achievable_max_deg_per_30m) == pytest.approx(
        (s.achievable_min_deg_per_30m, s.achievable_max_deg_per_30m), rel=1e-12)
    assert proc.poll() is None


BURST_CATCH_UP_S = 180.0  # s a node starved of CPU gets to work through a 10,000-sample burst

# (input, value(s), expected flag, a substring of the reason). Stamps run forward from 100 s.
BAD = [
    ("wob", (math.nan,), AdvisoryFlag.INPUT_REJECTED, "wob_n=nan"),
    ("wob", (math.inf,), AdvisoryFlag.INPUT_REJECTED, "wob_n=inf"),
    ("wob", (-2e4,), AdvisoryFlag.INPUT_REJECTED, "wob_n=-20000"),
    ("wob", (8e3,), AdvisoryFlag.WOB_AT_OR_BELOW_G1, "weight on bit 8 kN"),
    ("steer", (math.nan,), AdvisoryFlag.INPUT_REJECTED, "force_n=nan"),
    ("steer", (9e3,), AdvisoryFlag.FORCE_BEYOND_LIMIT, "steering force +9 kN"),
    ("survey", (5.0, math.nan), AdvisoryFlag.INPUT_REJECTED, "survey.inclination_rad=nan"),
    ("survey", (5.0, -0.2), AdvisoryFlag.INPUT_REJECTED, "survey.inclination_rad=-0.2"),
    ("survey", (5.0, 45.0), AdvisoryFlag.INPUT_REJECTED, "degrees sent as radians"),
    ("survey", (math.inf, INC), AdvisoryFlag.INPUT_REJECTED, "survey.md_m=inf"),
    ("survey", (-5.0, INC), AdvisoryFlag.SURVEY_MD_BACKWARDS, "does not increase"),
    ("wob_old_stamp", (150e3,), AdvisoryFlag.STAMP_OUT_OF_ORDER, "out of order"),
    ("stale", (), AdvisoryFlag.INPUT_STALE, "steering stale"),
]


@pytest.mark.parametrize(("kind", "values", "flag", "needle"), BAD, ids=[f"{b[0]}-{b[3]}" for b in BAD])
def test_bad_rig_data_is_flagged_and_node_recovers(live: tuple[Harness, subprocess.Popen[str]], kind: str,
                                                   values: tuple[float, ...], flag: AdvisoryFlag,
                                                   needle: str) -> None:
    h, proc = live
    t = 100.0 + 100.0 * BAD.index(next(b for b in BAD if b[0] == kind and b[3] == needle))
    _good(h, t)
    if kind == "wob":
        h.send_wob(t + 1, values[0])
    elif kind == "steer":
        h.send_steer(t + 1, values[0])
    elif kind == "survey":
        dmd, inc = values  # md offset from the last good station
        h.send_survey(t + 1, md_at(t + 0.02) + dmd, inc)
    elif kind == "wob_old_stamp":
        h.send_wob(t - 50, values[0])
    else:  # stale: advance WOB stamps 30 s past the steering command (limit 10 s)
        h.send_wob(t + 30, 150e3)
    adv = h.wait_advisory(lambda a: bool(a.validity_mask & flag))
    assert any(needle in r for r in adv.reasons), adv.reasons
    assert adv.status >= 1
    assert proc.poll() is None, "the node died"
    good = _good(h, t + 50, wob=151e3)  # recovery: a correct advisory again
    assert good.build_rate_deg_per_30m == MODEL.predict(151e3, 3e3, INC).build_rate_deg_per_30m


def test_renamed_node_refuses_a_file_for_the_old_name() -> None:
    """rcl would silently run a node renamed to 'fresh' on defaults; ours says why and stops."""
    proc = start_node("-r", "__node:=fresh")
    try:
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 2 and "no section applies to node /fresh" in err, out + err


def test_never_received_input_is_flagged(tmp_path: Path) -> None:
    every_node = tmp_path / "every_node.yaml"  # the shipped file, for any node name (/**)
    every_node.write_text(PARAMS_FILE.read_text(encoding="utf-8").replace("\nbha_advisor:\n", "\n/**:\n"),
                          encoding="utf-8")
    proc = start_node("-r", "__node:=fresh", "-r", "wob:=wob_fresh", "-r", "advisory:=advisory_fresh",
                      params_file=every_node)
    h = Harness("fresh_harness")
    try:
        from bha_advisor_msgs.msg import Advisory

        from bha_advisor.ros.profiles import LATCHED_QOS
        got: list[Advisory] = []
        h.node.create_subscription(Advisory, "advisory_fresh", got.append, LATCHED_QOS)
        assert h.wait_for(lambda: bool(got), 20.0)
        assert got[0].validity_mask & AdvisoryFlag.INPUT_MISSING and got[0].status == 2
        assert "wob never received: no prediction" in got[0].reasons
    finally:
        h.close()
        code, out = stop_node(proc, signal.SIGTERM)
    assert code == 0 and "Traceback" not in out, out  # SIGTERM: clean shutdown


def test_burst_of_10000_messages(live: tuple[Harness, subprocess.Popen[str]]) -> None:
    h, proc = live
    _good(h, 5000.0)
    for k in range(10_000):
        h.send_wob(5001.0 + k * 1e-4, 150e3 + k)
    flagged = h.wait_advisory(lambda a: bool(a.validity_mask & AdvisoryFlag.INPUT_RATE_HIGH), 20.0)
    assert any("wob input rate" in r for r in flagged.reasons)
    h.spin_for(1.0)
    assert proc.poll() is None
    # The WOB input is reliable keep-all (msgs/qos.live_input): the node takes every sample of
    # the burst before the next good triplet, so the bound is for a loaded machine.
    good = _good(h, 5100.0, wob=152e3, timeout_s=BURST_CATCH_UP_S)
    assert good.build_rate_deg_per_30m == MODEL.predict(152e3, 3e3, INC).build_rate_deg_per_30m


@pytest.mark.parametrize(("content", "needle"), [
    ("bha_advisor:\n  ros__parameters:\n    assembly: [unclosed\n", "not valid YAML"),
    ("bha_advisor:\n  ros__parameters:\n    bit:\n      xi: 75.0\n      xi: 10.0\n", "duplicate key"),
    ("a: &a [1, 1]\nb: &b [*a, *a]\nbha_advisor:\n  ros__parameters: {}\n", "aliases are not accepted"),
    ("other_node:\n  ros__parameters:\n    bit:\n      xi: 12.0\n",
     "no section applies to node /bha_advisor"),
    ("bha_advisor:\n  ros__parameters:\n    bit:\n      xi: 75\n", "'bit.xi'"),
    ("bha_advisor:\n  ros__parameters:\n    assembly:\n      length_m: 500.0\n", "assembly.length_m"),
    (PARAMS_FILE.read_text(encoding="utf-8").replace("lambda3_m: 4.191", "lambda3_m: 2.0"), "k1+k2+k3+k4"),
    (PARAMS_FILE.read_text(encoding="utf-8").replace("      od_m: 0.18415", ""),
     "key 'assembly.od_m' = '<missing>': the assembly must be given in full: missing assembly.od_m"),
    ("bha_advisor:\n  ros__parameters:\n    bit:\n", "empty section"),
    ("bha_advisor:\n  ros__parameters:\n    assembly:\n      lenght_m: 7.0\n", "'assembly.lenght_m'"),
    ("bha_advisor:\n  ros__parameters:\n    model:\n      upper: hinged\n", "'model.upper'"),
])
def test_malformed_params_file_exits_with_clear_message(tmp_path: Path, content: str, needle: str) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(content)
    proc = start_node(params_file=bad)
    try:
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 2, out + err
    out = err
    assert needle in out and "Traceback" not in out, out
    assert len(out.strip().splitlines()) == 1, out  # one line


def test_unknown_p_argument_exits_with_clear_message() -> None:
    proc = start_node("-p", "assembly.lenght_m:=7.0")
    try:
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 2 and "'assembly.lenght_m'" in err and "unknown parameter" in err, out + err
