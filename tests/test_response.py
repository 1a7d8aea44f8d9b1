"""The tool-response check (twin/response.py) against known truth: synthetic holes drilled by a
tool that responds and by one that does not, and the Volve F-10 reports' words."""

from __future__ import annotations

import json
import math
import random
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.jobs.steering_response import check_bag
from bha_advisor.model.rss_command import RssCommand, wrap_toolface_rad
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.response import (
    STEERING_NO_RESPONSE,
    ResponseConfig,
    ResponseTracker,
    Segment,
    Station,
    check_response,
)
from bha_advisor.units import curvature_to_dls_deg_per_30m, dls_deg_per_30m_to_curvature

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
RATED = dls_deg_per_30m_to_curvature(3.0)  # 1/m at 100 %
STEP_M = 10.0
SIGMA_INC_RAD = math.radians(0.05)  # survey noise of the synthetic stations
SIGMA_AZI_RAD = math.radians(0.1)


def _hole(build_per_m: float, right_per_m: float, since_md: float, seed: int, n: int = 8,
          inc0_deg: float = 30.0) -> list[Station]:
    """Stations every STEP_M from 1000 m: straight to ``since_md``, then the given curvature
    (integrated in small steps: d(theta)/ds = K_b, d(alpha)/ds = K_r / sin(theta)), plus noise."""
    rng = random.Random(seed)
    inc, azi, md = math.radians(inc0_deg), math.radians(120.0), 1000.0
    out = []
    ds = 0.1
    for k in range(n + 1):
        target = 1000.0 + k * STEP_M
        while md < target - 1e-9:
            if md >= since_md:
                inc += build_per_m * ds
                azi += right_per_m / math.sin(inc) * ds
            md += ds
        out.append(Station(target, inc + rng.gauss(0.0, SIGMA_INC_RAD), azi + rng.gauss(0.0, SIGMA_AZI_RAD)))
    return out


CMD = RssCommand(1.0, wrap_toolface_rad(math.radians(342.0)))


def _since(md: float, command: RssCommand = CMD) -> list[Segment]:
    """Not recorded above ``md``, ``command`` from it on."""
    return [Segment(0.0, md, None), Segment(md, math.inf, command)]


@pytest.mark.parametrize("seed", range(5))
def test_a_tool_that_responds_is_not_flagged_and_its_rate_is_measured(seed: int) -> None:
    kb, kr = RATED * math.cos(CMD.toolface_rad), RATED * math.sin(CMD.toolface_rad)
    stations = _hole(kb, kr, 1005.0, seed)
    assert check_response(stations[:2], _since(1005.0), RATED) is None  # 1000-1010 m: half before the command
    for k in range(3, len(stations) + 1):
        v = check_response(stations[:k], _since(1005.0), RATED)
        assert v is not None and not v.no_response, v.reason
        assert abs(v.measured_per_m[0] - kb) < 3 * v.measured_sigma_per_m[0]  # the truth inside 3 sigma
        assert abs(v.measured_per_m[1] - kr) < 3 * v.measured_sigma_per_m[1]


@pytest.mark.parametrize("seed", range(5))
def test_a_tool_that_does_not_respond_is_flagged_with_the_reason_in_words(seed: int) -> None:
    stations = _hole(0.0, 0.0, 1005.0, seed)
    verdicts = [check_response(stations[:k], _since(1005.0), RATED) for k in range(3, len(stations) + 1)]
    assert all(v is not None and v.no_response for v in verdicts), [v.reason for v in verdicts if v]
    last = verdicts[-1]
    assert last is not None
    assert last.reason.startswith("commanded 342°/100 % since 1005 m: "
                                  "expected +2.9 deg/30 m build, -0.9 right")
    assert "the tool is not responding: less than commanded" in last.reason
    assert abs(last.measured_per_m[0]) < 3 * last.measured_sigma_per_m[0]  # a straight hole, within 3 sigma


def test_a_response_in_another_direction_is_flagged_as_such() -> None:
    build = RssCommand(1.0, 0.0)
    stations = _hole(RATED, RATED, 1000.0, 1)  # builds as commanded, and turns right as much
    v = check_response(stations, _since(1000.0, build), RATED)
    assert v is not None and v.no_response and abs(v.z_side) > 3 and v.z_short < 3
    assert "another direction than commanded" in v.reason


def test_the_assembly_tendency_is_part_of_the_expectation() -> None:
    """A drop of the assembly's own, commanded away: the tool that adds its rating is responding."""
    base = -dls_deg_per_30m_to_curvature(1.0)
    stations = _hole(base + RATED, 0.0, 1000.0, 2)
    v = check_response(stations, _since(1000.0, RssCommand(1.0, 0.0)), RATED, (base, 0.0))
    assert v is not None and not v.no_response, v.reason
    v0 = check_response(stations, _since(1000.0, RssCommand(1.0, 0.0)), RATED)  # no tendency: expects more
    assert v0 is not None and v0.z_short > v.z_short + 1.0


def test_no_verdict_without_an_interval_or_a_command() -> None:
    stations = _hole(0.0, 0.0, 1000.0, 3, n=3)
    assert check_response(stations, _since(1000.0, RssCommand(0.0, 0.0)), RATED) is None  # neutral
    assert check_response(stations, _since(1025.0), RATED) is None  # no interval after 1025 m
    assert check_response(stations, [Segment(1000.0, 1005.0, CMD), Segment(1005.0, math.inf, None)],
                          RATED) is None  # not recorded over the last interval


def test_the_window_keeps_the_last_metres() -> None:
    stations = _hole(0.0, 0.0, 1000.0, 4, n=8)
    v = check_response(stations, _since(1000.0), RATED, cfg=ResponseConfig(window_m=30.0))
    assert v is not None and v.intervals == 3 and v.window_from_m == 1050.0 and v.md_m == 1080.0


def test_a_change_of_setting_inside_an_interval_weights_both() -> None:
    """Half the interval at 100 % build, half at 100 % right: the truth drilled that way agrees,
    and the expectation is the length-weighted mean of the two settings."""
    right = RssCommand(1.0, math.pi / 2)
    segments = [Segment(1000.0, 1005.0, RssCommand(1.0, 0.0)), Segment(1005.0, math.inf, right)]
    stations = [Station(1000.0, math.radians(30.0), math.radians(120.0))]
    inc, azi = stations[0].inclination_rad, stations[0].azimuth_rad
    ds = 0.01
    for k in range(1000):  # 1000-1010 m in 1 cm steps
        md = 1000.0 + k * ds
        if md < 1005.0:
            inc += RATED * ds
        else:
            azi += RATED / math.sin(inc) * ds
    stations.append(Station(1010.0, inc, azi))
    v = check_response(stations, segments, RATED)
    assert v is not None and not v.no_response, v.reason
    assert v.expected_per_m == pytest.approx((RATED / 2, RATED / 2), rel=1e-9)
    assert v.measured_per_m == pytest.approx((RATED / 2, RATED / 2), rel=1e-2)  # sin(mean inclination)
    assert "0°/100 % since 1000 m, then 90°/100 % since 1005 m" in v.reason


def test_f10_the_twin_says_what_the_reports_say() -> None:
    """17 1/2 in, 1405-1463 m: "no response from powerdrive" (342 and 270 deg at 100 %): flagged
    at every survey. 8 1/2 in: "no right hand response" at 20 % then 60 % right (4159-4170 m):
    flagged at 4170 m; 4170-4205 m at 80 % right, "obtained right hand movement": not flagged."""
    rows17 = check_bag(BAGS / "volve_f10_17in.mcap", params_from_yaml(BAGS / "volve_f10_17in_params.yaml"))
    rows8 = check_bag(BAGS / "volve_f10_8in.mcap", params_from_yaml(BAGS / "volve_f10_8in_params.yaml"))
    surveyed = [r["survey_md_m"] for r in rows17]
    assert surveyed == pytest.approx([1420.0, 1430.0, 1440.0, 1450.0, 1460.0], abs=1e-3)
    assert all(r["flag"] == STEERING_NO_RESPONSE for r in rows17), [r["reason"] for r in rows17]
    by_md = {round(r["survey_md_m"]): r for r in rows8}
    assert by_md[4170.0]["flag"] == STEERING_NO_RESPONSE, by_md[4170.0]["reason"]
    assert [g["ratio"] for g in by_md[4170.0]["settings"]] == [0.2, 0.6]
    only_80 = [r for r in rows8 if r["window_from_m"] >= 4170.0 - 1e-3]
    assert only_80 and not any(r["flag"] for r in only_80), [r["reason"] for r in only_80]
    assert all(r["measured_right_deg_per_30m"] > 0 for r in only_80)  # it turned right, as the report says


def test_cli_steering_response_json(tmp_path: Path) -> None:
    cli = [sys.executable, "-m", "bha_advisor.cli", "steering-response"]
    res = subprocess.run([*cli, str(BAGS / "volve_f10_17in.mcap"), "--json"], capture_output=True, text=True,
                         check=False)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["params"].endswith("volve_f10_17in_params.yaml")  # the bag's own params, found beside it
    assert doc["checks"] and doc["checks"][0]["reason"].startswith("commanded 342°/100 % since 1405 m")
    bad = subprocess.run([*cli, str(tmp_path / "none.mcap")], capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_synthetic_truth_responds_at_its_own_rating_and_not_at_a_real_tools() -> None:
    """bags/synthetic.mcap is drilled by the model itself (+5 kN, 0, -5 kN). Rated at the model's
    own curvature at full force, every window agrees with its command; rated as a real
    point-the-bit tool (6 deg/30 m, ~37x more), the steered windows are flagged."""
    params = params_from_yaml(REPO / "bha_advisor" / "config" / "advisor_params.yaml")
    model, _ = build_from_params(params)
    own = model.curvature_terms(150e3, math.radians(30.0)).per_force_per_m_n * model.force_max_n  # at 150 kN
    rows = check_bag(BAGS / "synthetic.mcap", {**params, "actuator.rated_dls_deg_per_30m":
                                               curvature_to_dls_deg_per_30m(own)})
    assert len(rows) == 20 and not any(r["flag"] for r in rows), [r["reason"] for r in rows if r["flag"]]
    assert max(abs(r["z_short"]) for r in rows) < 0.5
    real = check_bag(BAGS / "synthetic.mcap", params)
    steered = [r for r in real if max(g["ratio"] or 0.0 for g in r["settings"]) > 0.5]
    assert steered and all(r["flag"] == STEERING_NO_RESPONSE for r in steered)
    assert not any(r["flag"] for r in real if r not in steered)  # the unsteered middle is not flagged
    # a noisy force (sigma 0.1 kN) is a few settings, not one per message (~180 per 30 m window)
    assert all(len(r["settings"]) <= 10 for r in real)


def test_tracker_keeps_a_bounded_history_over_a_long_well() -> None:
    tracker = ResponseTracker(7500.0, RATED)
    for k in range(2000):  # 20 km of hole, a survey every 10 m, a new setting every 50 m
        md = 1000.0 + k * STEP_M
        tracker.bit_depth(md)
        tracker.steering(7500.0 * (0.5 + 0.5 * (k // 5 % 2)), 0.0)
        tracker.survey(Station(md, math.radians(30.0), math.radians(120.0)))
    assert len(tracker.stations) <= 8 and len(tracker.segments) <= 4


finite_or_not = st.one_of(st.floats(-1e4, 1e4), st.sampled_from([math.nan, math.inf, -math.inf, 1e308]))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["bit", "steer", "survey"]), finite_or_not, finite_or_not,
                          st.floats(0.0, math.pi)), max_size=60))
def test_tracker_on_any_stream_gives_finite_verdicts_or_none(
        stream: list[tuple[str, float, float, float]]) -> None:
    tracker = ResponseTracker(7500.0, RATED)
    for kind, a, b, inc in stream:
        if kind == "bit":
            tracker.bit_depth(a)
        elif kind == "steer":
            tracker.steering(a, b)
        elif math.isfinite(a):
            v = tracker.survey(Station(a, inc, b if math.isfinite(b) else 0.0))
            if v is not None:
                values = (*v.expected_per_m, *v.measured_per_m, v.z_short, v.z_side)
                assert all(math.isfinite(x) for x in values)
