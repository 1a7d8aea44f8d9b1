"""The advice in the driller's words: the tool's ratio and toolface, the plan inside the advisor, the line.

- :func:`steering_setting` (model/rss_command.py): within the tool the setting reaches the
  required curvature exactly; beyond it, full command in the same toolface is the nearest
  reachable curvature (no point of the reachable disc is nearer); one toolface convention
  (0 high side, pi/2 right); floats and arrays agree.
- The plan inside the advisor (twin/plan_target.py): the offset at the bit's md and the arc back
  against an independent computation (wellpathpy's minimum curvature for positions and dogleg,
  the industry's toolface formula cos(tf) = (cos i0 cos b - cos i1) / (sin i0 sin b)) to 1e-6;
  the advisories' plan fields against the same computation from their own projected bit;
  FLAG_OFF_PLAN exactly where the offset exceeds advisor.off_plan_sigma.
- The one line (twin/advice.py): what it says for a setting within and beyond the tool, a
  plan, and no prediction; the direction word of every toolface sector.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import wellpathpy.mincurve as wellpathpy_mincurve  # the test extra: an independent check
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.model.rss_command import steering_setting
from bha_advisor.params.table import build_from_params
from bha_advisor.twin.advice import DIRECTIONS, advice_line, direction_word
from bha_advisor.twin.advisor import Advisor, AdvisoryFlag, SteeringSample, SurveySample, WobSample
from bha_advisor.twin.columns import advisory_record
from bha_advisor.twin.plan_target import PlanFrame, plan_fields
from bha_advisor.twin.simulate import SimulationSpec, simulate
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M, RAD_PER_DEG
from bha_advisor.well.plan import plan_from_stations, point_at, points_at

TOL = 1e-6
RATED = 6.0 * RAD_PER_DEG / DLS_COURSE_30M_M  # 1/m at 100 %
curv = st.floats(-5 * RATED, 5 * RATED, allow_nan=False)


# --- the tool's setting ------------------------------------------------------------------------

@settings(max_examples=200, deadline=None)
@given(rb=curv, rr=curv, ob=curv, orr=curv)
def test_setting_reaches_the_target_or_the_nearest_reachable(rb: float, rr: float, ob: float,
                                                             orr: float) -> None:
    s = steering_setting(rb, rr, ob, orr, RATED)
    need = math.hypot(rb - ob, rr - orr) / RATED
    assert s.required_ratio == pytest.approx(need, rel=1e-12, abs=1e-15)
    assert 0.0 <= s.ratio <= 1.0
    # the setting's curvature is the assembly's own plus ratio x rated in the toolface direction
    assert s.reach_build_per_m == pytest.approx(ob + s.ratio * RATED * math.cos(s.toolface_rad), abs=1e-12)
    assert s.reach_right_per_m == pytest.approx(orr + s.ratio * RATED * math.sin(s.toolface_rad), abs=1e-12)
    miss = math.hypot(rb - s.reach_build_per_m, rr - s.reach_right_per_m)
    if need <= 1.0:
        assert s.ratio == s.required_ratio and miss <= 1e-12
    else:  # no point of the reachable disc (own + rated x unit disc) is nearer the target
        assert s.ratio == 1.0
        for phi in np.linspace(0.0, 2 * math.pi, 73):
            for frac in (0.5, 1.0):
                pb, pr = ob + frac * RATED * math.cos(phi), orr + frac * RATED * math.sin(phi)
                assert miss <= math.hypot(rb - pb, rr - pr) + 1e-12
    assert -math.pi < s.toolface_rad <= math.pi


def test_toolface_convention_and_arrays() -> None:
    right = steering_setting(0.0, 0.5 * RATED, 0.0, 0.0, RATED)
    assert right.toolface_rad == pytest.approx(math.pi / 2) and right.ratio == pytest.approx(0.5)
    low = steering_setting(-RATED, 0.0, 0.0, 0.0, RATED)
    assert low.toolface_rad == math.pi and low.ratio == 1.0  # drop: 180 deg, never -180
    rng = np.random.default_rng(3)
    cols = rng.normal(0.0, 2 * RATED, (4, 50))
    arr = steering_setting(*cols, RATED)
    for k in range(50):
        one = steering_setting(*(float(c[k]) for c in cols), RATED)
        for a, b in zip(arr, one, strict=True):
            assert float(a[k]) == pytest.approx(b, rel=1e-12, abs=1e-15)
    assert all(math.isnan(v) for v in steering_setting(math.nan, 0.0, 0.0, 0.0, RATED)[:3])


# --- the plan in columns against the plan's own functions and wellpathpy -----------------------

def random_plan(rng: np.random.Generator, n: int = 14):
    md = 100.0 + np.cumsum(rng.uniform(10.0, 60.0, n))
    inc = np.clip(0.6 + np.cumsum(rng.normal(0.0, 0.06, n)), 0.05, 2.5)
    azi = (1.0 + np.cumsum(rng.normal(0.0, 0.08, n))) % (2 * math.pi)
    return md, inc, azi


def slerp_attitude(md: np.ndarray, inc: np.ndarray, azi: np.ndarray, at: float) -> tuple[float, float]:
    """The plan's attitude at an md, as the textbook writes the minimum-curvature tangent:
    t(s) = (sin((1 - s) b) t1 + sin(s b) t2) / sin b."""
    k = int(np.searchsorted(md, at, side="right") - 1)
    k = min(max(k, 0), md.size - 2)
    s = (at - md[k]) / (md[k + 1] - md[k])
    t1 = np.array([math.sin(inc[k]) * math.cos(azi[k]), math.sin(inc[k]) * math.sin(azi[k]),
                   math.cos(inc[k])])
    t2 = np.array([math.sin(inc[k + 1]) * math.cos(azi[k + 1]), math.sin(inc[k + 1]) * math.sin(azi[k + 1]),
                   math.cos(inc[k + 1])])
    b = math.acos(min(1.0, float(np.dot(t1, t2))))
    t = t1 + s * (t2 - t1) if b < 1e-9 else (math.sin((1 - s) * b) * t1 + math.sin(s * b) * t2) / math.sin(b)
    t /= np.linalg.norm(t)
    return math.atan2(math.hypot(t[0], t[1]), t[2]), math.atan2(t[1], t[0]) % (2 * math.pi)


def wellpathpy_position(md: np.ndarray, inc: np.ndarray, azi: np.ndarray, at: float) -> np.ndarray:
    """(north, east, TVD) at an md from wellpathpy through the stations and that md."""
    i_at, a_at = slerp_attitude(md, inc, azi, at)
    k = int(np.searchsorted(md, at))
    if k < md.size and md[k] == at:  # a station: wellpathpy's own
        tvd, north, east, _ = wellpathpy_mincurve.minimum_curvature(md, inc * DEG_PER_RAD, azi * DEG_PER_RAD)
        return np.array([north[k], east[k], tvd[k]])
    tvd, north, east, _ = wellpathpy_mincurve.minimum_curvature(
        np.insert(md, k, at), np.insert(inc, k, i_at) * DEG_PER_RAD, np.insert(azi, k, a_at) * DEG_PER_RAD)
    return np.array([north[k], east[k], tvd[k]])


def industry_arc(i0: float, a0: float, i1: float, a1: float, length_m: float) -> tuple[float, float]:
    """DLS (deg/30 m, wellpathpy's dogleg) and toolface (rad) from cos(tf) = (cos i0 cos b - cos i1)
    / (sin i0 sin b), right of the high side when the azimuth increases."""
    _, _, _, dls = wellpathpy_mincurve.minimum_curvature(
        np.array([0.0, length_m]), np.array([i0, i1]) * DEG_PER_RAD, np.array([a0, a1]) * DEG_PER_RAD,
        course_length=DLS_COURSE_30M_M)
    b = float(dls[1]) * RAD_PER_DEG / DLS_COURSE_30M_M * length_m
    cos_tf = (math.cos(i0) * math.cos(b) - math.cos(i1)) / (math.sin(i0) * math.sin(b))
    tf = math.acos(max(-1.0, min(1.0, cos_tf)))
    turn = math.remainder(a1 - a0, 2 * math.pi)
    return float(dls[1]), tf if turn >= 0.0 else -tf


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_points_at_is_point_at_in_columns(seed: int) -> None:
    rng = np.random.default_rng(seed)
    plan = plan_from_stations(*random_plan(rng))
    mds = np.concatenate([rng.uniform(plan.md_m[0] - 20, plan.md_m[-1] + 20, 40), plan.md_m, [math.nan]])
    pos, t = points_at(plan, mds)
    for k, md in enumerate(mds[:-1]):
        p1, t1 = point_at(plan, float(md))
        assert np.allclose(pos[k], p1, atol=1e-9) and np.allclose(t[k], t1, atol=1e-12)
    assert np.isnan(pos[-1]).all() and np.isnan(t[-1]).all()


@pytest.mark.parametrize("seed", [4, 5, 6, 7])
def test_plan_fields_match_wellpathpy_and_the_industry_toolface(seed: int) -> None:
    """Offset (high/right) of a bit near the plan at its md, and the arc back, against wellpathpy."""
    rng = np.random.default_rng(seed)
    md, inc, azi = random_plan(rng)
    plan = plan_from_stations(md, inc, azi)
    look = 30.0
    origin = rng.normal(0.0, 50.0, 3)
    cov = np.diag(rng.uniform(0.05, 2.0, 3))
    frame = PlanFrame(plan, origin, cov)
    n = 12
    bit_md = rng.uniform(md[0], md[-1] - look, n)
    rows = []
    for m in bit_md:
        p = wellpathpy_position(md, inc, azi, float(m)) + plan.positions[0]
        i_p, a_p = slerp_attitude(md, inc, azi, float(m))
        h = np.array([math.cos(i_p) * math.cos(a_p), math.cos(i_p) * math.sin(a_p), -math.sin(i_p)])
        r = np.array([-math.sin(a_p), math.cos(a_p), 0.0])
        up, right = rng.normal(0.0, 3.0, 2)
        q = p + up * h + right * r  # plan frame
        twin = q - origin  # the twin's (north, east, TVD)
        i_b = float(np.clip(i_p + rng.normal(0.0, 0.05), 0.05, 2.5))
        a_b = float(a_p + rng.normal(0.0, 0.05))
        rows.append((up, right, twin, i_b, a_b, h, r))
    survey_md = float(bit_md.min() - 5.0)
    sig_i, sig_a = rng.uniform(0.001, 0.01, n), rng.uniform(0.001, 0.02, n)
    got = plan_fields(frame, look, survey_md, bit_md, np.array([x[2][0] for x in rows]),
                      np.array([x[2][1] for x in rows]), np.array([x[2][2] for x in rows]),
                      np.array([x[3] for x in rows]), np.array([x[4] for x in rows]), sig_i, sig_a)
    for k, (up, right, _, i_b, a_b, h, r) in enumerate(rows):
        assert got.high_m[k] == pytest.approx(up, abs=TOL)
        assert got.right_m[k] == pytest.approx(right, abs=TOL)
        half = 0.5 * (bit_md[k] - survey_md)
        sh = math.sqrt(h @ cov @ h + (half * sig_i[k]) ** 2)
        sr = math.sqrt(r @ cov @ r + (half * sig_a[k] * math.sin(i_b)) ** 2)
        assert got.sigma[k] == pytest.approx(math.hypot(up / sh, right / sr), rel=1e-9)
        i1, a1 = slerp_attitude(md, inc, azi, float(bit_md[k]) + look)
        dls, tf = industry_arc(i_b, a_b, i1, a1, look)
        assert got.arc_dls_deg_per_30m[k] == pytest.approx(dls, abs=TOL)
        assert math.remainder(got.arc_toolface_rad[k] - tf, 2 * math.pi) == pytest.approx(0.0, abs=TOL)
        k_arc = dls * RAD_PER_DEG / DLS_COURSE_30M_M
        assert got.build_per_m[k] == pytest.approx(k_arc * math.cos(tf), abs=1e-9)
        assert got.right_per_m[k] == pytest.approx(k_arc * math.sin(tf), abs=1e-9)
    # beyond the plan's md range, or without a position: NaN (the advisor steers to its other target)
    out = plan_fields(frame, look, survey_md, np.array([md[0] - 1.0, md[-1] + 1.0, bit_md[0]]),
                      np.array([0.0, 0.0, math.nan]), np.zeros(3), np.zeros(3), np.full(3, 0.5),
                      np.full(3, 1.0), np.full(3, 0.01), np.full(3, 0.01))
    assert all(np.isnan(v).all() for v in out)


# --- the advisor with a plan -------------------------------------------------------------------

def _advisories_with_plan(off_plan_sigma: float) -> tuple[list[Any], Any, Any]:
    model, st_ = build_from_params({"calibration.mode": "online", "advisor.off_plan_sigma": off_plan_sigma})
    spec = SimulationSpec(length_m=240.0, sample_period_s=20.0, dropouts_s=())
    sim = simulate(model, spec)
    surveys = [s for s in sim.samples if isinstance(s, SurveySample)]
    md = np.array([s.md_m for s in surveys] + [surveys[-1].md_m + 300.0])
    inc = np.array([s.inclination_rad for s in surveys] + [surveys[-1].inclination_rad])
    azi = np.array([s.azimuth_rad for s in surveys] + [surveys[-1].azimuth_rad])
    # the plan: the drilled stations, held 1.5 deg higher and 3 deg further right after the first
    inc[1:] += 1.5 * RAD_PER_DEG
    azi[1:] += 3.0 * RAD_PER_DEG
    plan = plan_from_stations(md, inc, azi)
    settings_ = dataclasses.replace(st_, plan=plan)
    advisor = Advisor(model, settings_)
    out = []
    for s in sim.samples:
        if isinstance(s, WobSample):
            out.append(advisor.on_wob(s))
        elif isinstance(s, SteeringSample):
            out.append(advisor.on_steering(s))
        else:
            out.append(advisor.on_survey(s))
    return out, advisor, settings_


def test_the_advisories_plan_fields_are_the_independent_computation() -> None:
    advisories, advisor, settings_ = _advisories_with_plan(3.0)
    frame = advisor.plan_frame()
    assert frame is not None
    plan = settings_.plan
    md, inc, azi = plan.md_m, plan.path.inclination_rad, plan.path.azimuth_rad
    # the frame: the twin's first station sits on the plan at its md
    first = next(a for a in advisories if a.twin is not None and math.isfinite(a.twin.bit.north_m))
    assert first is not None
    checked = 0
    for a in advisories[::25]:
        r = advisory_record(a)
        if r.target_source != "plan":
            continue
        q = frame.origin_ned_m + np.array([r.projected_north_at_bit_m, r.projected_east_at_bit_m,
                                            r.projected_tvd_at_bit_m])
        p = wellpathpy_position(md, inc, azi, r.projected_md_at_bit_m) + plan.positions[0]
        i_p, a_p = slerp_attitude(md, inc, azi, r.projected_md_at_bit_m)
        h = np.array([math.cos(i_p) * math.cos(a_p), math.cos(i_p) * math.sin(a_p), -math.sin(i_p)])
        rr = np.array([-math.sin(a_p), math.cos(a_p), 0.0])
        assert r.plan_offset_high_m == pytest.approx(float((q - p) @ h), abs=TOL)
        assert r.plan_offset_right_m == pytest.approx(float((q - p) @ rr), abs=TOL)
        assert r.plan_inclination_at_bit_rad == pytest.approx(i_p, abs=1e-9)
        i1, a1 = slerp_attitude(md, inc, azi, r.projected_md_at_bit_m + settings_.plan_look_ahead_m)
        dls, tf = industry_arc(r.projected_inclination_at_bit_rad, r.projected_azimuth_at_bit_rad, i1, a1,
                               settings_.plan_look_ahead_m)
        assert r.plan_arc_dls_deg_per_30m == pytest.approx(dls, abs=TOL)
        assert math.remainder(r.plan_arc_toolface_rad - tf, 2 * math.pi) == pytest.approx(0.0, abs=TOL)
        # the target is the arc: its build and right rates, and the tool's setting reaches them
        to30 = DEG_PER_RAD * DLS_COURSE_30M_M
        assert r.target_build_rate_deg_per_30m == pytest.approx(dls * math.cos(tf), abs=TOL)
        tool = a.tool
        assert tool is not None and r.recommended_steering_ratio_pct == pytest.approx(100 * tool.ratio)
        if tool.required_ratio <= 1.0:
            assert tool.reach_build_per_m * to30 == pytest.approx(dls * math.cos(tf), abs=TOL)
            assert tool.reach_right_per_m * to30 == pytest.approx(dls * math.sin(tf), abs=TOL)
        assert r.advice.startswith("plan ") and f"set {r.recommended_steering_ratio_pct:.0f} %" in r.advice
        checked += 1
    assert checked >= 10


@pytest.mark.parametrize("limit", [0.5, 3.0, 50.0])
def test_off_plan_flag_is_raised_exactly_beyond_the_limit(limit: float) -> None:
    advisories, _, _ = _advisories_with_plan(limit)
    raised = beyond = 0
    for a in advisories:
        r = advisory_record(a)
        over = math.isfinite(r.plan_offset_sigma) and r.plan_offset_sigma > limit
        assert bool(a.flags & AdvisoryFlag.OFF_PLAN) == over
        assert any("off the plan" in x for x in a.reasons) == over
        raised += over
        beyond += math.isfinite(r.plan_offset_sigma)
    assert beyond > 100
    if limit == 0.5:
        assert raised > 0
    assert raised < beyond or limit == 0.5  # the first projections, near the tie-in, are on the plan


# --- the line ----------------------------------------------------------------------------------

def _fields(**over: Any) -> SimpleNamespace:
    base: dict[str, Any] = dict(
        status=1, reasons=(), recommended_steering_ratio_pct=35.2, required_steering_ratio_pct=35.2,
        recommended_toolface_rad=95.0 * RAD_PER_DEG, tool_rated_dls_deg_per_30m=6.0,
        target_source="build_rate",
        target_build_rate_deg_per_30m=0.0, target_turn_rate_deg_per_30m=0.0,
        projected_inclination_at_bit_rad=59.4 * RAD_PER_DEG,
        projected_inclination_at_bit_sigma_rad=0.6 * RAD_PER_DEG,
        projected_azimuth_at_bit_rad=192.0 * RAD_PER_DEG, projected_md_at_bit_m=2310.0,
        survey_inclination_rad=59.1 * RAD_PER_DEG, survey_azimuth_rad=192.0 * RAD_PER_DEG,
        plan_inclination_at_bit_rad=59.1 * RAD_PER_DEG, plan_azimuth_at_bit_rad=192.0 * RAD_PER_DEG,
        plan_offset_high_m=1.2, plan_offset_right_m=-0.4, plan_offset_sigma=0.8)
    base.update(over)
    return SimpleNamespace(**base)


def test_the_line_says_the_setting_the_target_and_the_projection() -> None:
    assert advice_line(_fields()) == ("hold 59.4° / 192°: set 35 % at 95° (right); tool rated 6.0°/30 m; "
                                      "projection at bit 59.4° ± 0.6°")
    plan = advice_line(_fields(target_source="plan"))
    assert plan.startswith("plan 59.1° / 192° at 2,310 m: bit 1.2 m high, 0.4 m left (0.8 σ): "
                           "set 35 % at 95°")
    beyond = advice_line(_fields(recommended_steering_ratio_pct=100.0, required_steering_ratio_pct=140.4,
                                 target_build_rate_deg_per_30m=8.0))
    assert beyond.startswith("build +8.0°/30 m from 59.4° / 192°: set 100 % at 95° (right), beyond the tool: "
                             "needs 140 %")
    assert advice_line(_fields(status=2, reasons=("WOB never received",))) == "no advice: WOB never received"
    assert advice_line(_fields(target_build_rate_deg_per_30m=math.nan)) == "no advice: no prediction"
    assert advice_line(_fields(recommended_steering_ratio_pct=math.nan)).endswith(
        ": no setting (no tool rating, actuator.rated_dls_deg_per_30m)")


@given(st.floats(-720.0, 720.0))
def test_direction_words_are_the_nearest_sector(deg: float) -> None:
    word = direction_word(deg * RAD_PER_DEG)
    centre = DIRECTIONS.index(word) * 45.0
    assert abs(math.remainder(deg - centre, 360.0)) <= 22.5 + 1e-9
