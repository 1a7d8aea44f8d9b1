"""The fixed estimator's calibration against surveys (docs/model.md §7, ``calibration.estimator:
fixed``): a truth it was not given, gating, bad input. (The adaptive estimator, the package
default, against the same truth: tests/test_estimator.py.)

The synthetic truth drills with a mismatch the advisor's physics does not know (steering
gain 1.8, gravity gain 1.5, build bias +0.5, walk bias -0.4 deg/30 m) and survey noise of
0.1 deg (the filter's default sigma: a known sensor spec, not the truth). Tolerances:
each parameter within 3 sigma of the truth; the calibrated hindcast RMS within 1.5x the
noise floor, the RMS a projection that knew the true parameters makes on the same intervals.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.jobs.replay import feed
from bha_advisor.params.table import build_from_params
from bha_advisor.twin.advisor import Advisor, AdvisoryFlag, SteeringSample, SurveySample, WobSample
from bha_advisor.twin.calibration import (
    PARAMETER_NAMES,
    CalibrationConfig,
    IntervalRegressors,
    Station,
    depth_weights,
    interval_regressors,
    measurement,
    prior_state,
    update,
)
from bha_advisor.twin.hindcast import summarize
from bha_advisor.twin.simulate import SimulationSpec, simulate
from bha_advisor.units import DEG_PER_RAD, RAD_PER_DEG
from bha_advisor.well.geometry import march, wrap_angle

TRUTH = {
    "steering_gain": 1.8,
    "gravity_gain": 1.5,
    "build_bias_deg_per_30m": 0.5,
    "walk_bias_deg_per_30m": -0.4,
}
NOISE_DEG = 0.1
BASE = {"advisor.project_survey_to_bit": True, "calibration.mode": "online", "calibration.estimator": "fixed"}


@cache
def mismatch_run() -> tuple[Advisor, Advisor]:
    """(calibrated twin, twin that was given the truth as its fixed parameters) on one well."""
    model, settings_ = build_from_params(BASE)
    sim = simulate(model, SimulationSpec(length_m=1500.0, survey_noise_deg=NOISE_DEG, **TRUTH))
    learner = Advisor(model, settings_)
    feed(learner, sim.samples, lambda _a: None)
    told = {f"calibration.prior_{k}": v for k, v in TRUTH.items()}
    # The oracle's prior is the truth (its "uncalibrated" predictor projects with it).
    model2, settings2 = build_from_params({**BASE, **told})
    oracle = Advisor(model2, settings2)
    feed(oracle, sim.samples, lambda _a: None)
    return learner, oracle


def test_calibration_recovers_each_parameter_within_3_sigma() -> None:
    learner, _ = mismatch_run()
    state = learner.twin.state
    params = state.parameters()
    assert state.updates == 50 and state.outliers == 0  # 51 stations, 1000-2500 m every 30 m
    for name in PARAMETER_NAMES:
        v, s = params[name]["value"], params[name]["sigma"]
        assert abs(v - TRUTH[name]) <= 3.0 * s, (name, v, s)
    # It learnt: the steering gain and the walk bias are far tighter than their priors.
    assert params["steering_gain"]["sigma"] < 0.9 and params["walk_bias_deg_per_30m"]["sigma"] < 0.2
    # Started at the physics (1.0), the steering gain moved most of the way to 1.8.
    assert params["steering_gain"]["value"] > 1.4


def test_calibrated_hindcast_is_within_1_5_times_the_noise_floor() -> None:
    learner, oracle = mismatch_run()
    h = summarize(learner.twin.hindcasts)
    floor = summarize(oracle.twin.hindcasts)["rms_inclination_error_deg"]["uncalibrated"]
    floor_azi = summarize(oracle.twin.hindcasts)["rms_azimuth_error_deg"]["uncalibrated"]
    assert h["intervals"] == 49  # from the third station on (the constant rate needs two intervals)
    # The analytic floor of the inclination: two stations of noise, sqrt(2) sigma.
    assert floor == pytest.approx(math.sqrt(2.0) * NOISE_DEG, rel=0.25)
    assert h["rms_inclination_error_deg"]["calibrated"] <= 1.5 * floor
    assert h["rms_azimuth_error_deg"]["calibrated"] <= 1.5 * floor_azi
    # Both baselines are worse on the same intervals.
    for key in ("rms_inclination_error_deg", "rms_azimuth_error_deg"):
        assert (
            h[key]["calibrated"] < h[key]["uncalibrated"] and h[key]["calibrated"] < h[key]["constant_rate"]
        )
    assert 0.8 <= h["coverage_2sigma"] <= 1.0


def test_learnt_build_rate_follows_the_true_one() -> None:
    """At the end the calibrated build rate is the truth's; the physics is off by the mismatch."""
    learner, _ = mismatch_run()
    adv = learner.last
    assert adv is not None and adv.twin is not None and adv.physics is not None and adv.prediction is not None
    model, _ = build_from_params(BASE)
    sim = simulate(model, SimulationSpec(length_m=1500.0, survey_noise_deg=NOISE_DEG, **TRUTH))
    true_rate = sim.truth[-1]["build_rate_deg_per_30m"]
    sigma = adv.twin.build_rate_sigma_deg_per_30m
    assert abs(adv.prediction.build_rate_deg_per_30m - true_rate) <= 3.0 * sigma
    assert abs(adv.physics.build_rate_deg_per_30m - true_rate) > abs(
        adv.prediction.build_rate_deg_per_30m - true_rate
    )


def _interval(x: np.ndarray, k_fb: float, k_w: float, k_fr: float) -> tuple[float, float]:
    return float(x[1] * k_w + x[0] * k_fb + x[2]), float(x[0] * k_fr + x[3])


def test_gating_rejects_an_injected_outlier() -> None:
    cfg = CalibrationConfig(estimator="fixed")
    state = update(prior_state(cfg), Station(1000.0, 0.5, 1.0, 0), None, cfg)[0]
    reg = IntervalRegressors(1e-4, 5e-5, 0.0, 30.0, 100, False)
    x = state.mean
    kb, _kr = _interval(x, reg.k_force_build, reg.k_weight, reg.k_force_right)
    good = Station(1030.0, 0.5 + kb * 30.0, 1.0, 1)
    state, rep = update(state, good, reg, cfg)
    assert rep.status == "updated" and state.updates == 1
    # A station 3 deg off (a survey typo): beyond the 4 sigma gate.
    bad = Station(1060.0, good.inclination_rad + kb * 30.0 + 3.0 * RAD_PER_DEG, 1.0, 2)
    after, rep = update(state, bad, reg, cfg)
    assert rep.status == "outlier" and after.outliers == 1
    assert "build innovation" in rep.reason and "outlier, not used" in rep.reason
    assert abs(rep.innovation_sigmas[0]) > cfg.gate_sigma
    # The build row was not used: the build parameters moved only by the (gated-in) turn row.
    assert after.mean[2] == pytest.approx(state.mean[2], abs=1e-12)
    assert after.mean[0] == pytest.approx(state.mean[0], abs=1e-12)


def test_short_interval_is_skipped_and_named() -> None:
    cfg = CalibrationConfig(estimator="fixed")
    state = update(prior_state(cfg), Station(1000.0, 0.5, 1.0, 0), None, cfg)[0]
    reg = IntervalRegressors(1e-4, 5e-5, 0.0, 0.5, 3, False)
    after, rep = update(state, Station(1000.5, 0.51, 1.0, 1), reg, cfg)
    assert rep.status == "skipped" and "survey interval 0.5 m < 1 m" in rep.reason
    assert after.last_station == state.last_station and after.skipped == 1
    np.testing.assert_array_equal(after.mean, state.mean)


def test_azimuth_wrap_across_north_is_a_small_turn() -> None:
    cfg = CalibrationConfig(estimator="fixed")
    prev = Station(1000.0, 0.5, 359.9 * RAD_PER_DEG, 0)
    new = Station(1030.0, 0.5, 0.1 * RAD_PER_DEG, 1)
    z, _ = measurement(prev, new, cfg)
    assert z[1] == pytest.approx(math.sin(0.5) * 0.2 * RAD_PER_DEG / 30.0, rel=1e-9)
    back, _ = measurement(new, Station(1060.0, 0.5, 359.9 * RAD_PER_DEG, 2), cfg)
    assert back[1] < 0.0


def test_near_vertical_turn_comes_from_the_dogleg() -> None:
    cfg = CalibrationConfig(estimator="fixed")
    z, _ = measurement(Station(0.0, 0.01, 0.0, 0), Station(30.0, 0.01, math.pi / 2, 1), cfg)
    # Two directions 0.01 rad from vertical, 90 deg apart: a dogleg of 0.01*sqrt(2) rad, all turn.
    assert z[0] == 0.0 and z[1] == pytest.approx(0.01 * math.sqrt(2.0) / 30.0, rel=1e-4)


@pytest.mark.parametrize("estimator", ["fixed", "adaptive"])
def test_no_bit_depth_falls_back_to_stamps_and_is_flagged(estimator: str) -> None:
    model, settings_ = build_from_params({"calibration.mode": "online", "calibration.estimator": estimator})
    a = Advisor(model, settings_)
    ns = 1_000_000_000
    a.on_survey(SurveySample(0, 1000.0, 0.5, 1.0))
    for k in range(1, 100):
        a.on_wob(WobSample(k * ns, 150e3))  # no bit depth
        a.on_steering(SteeringSample(k * ns + 1, 3e3))
    adv = a.on_survey(SurveySample(100 * ns, 1030.0, 0.52, 1.0))
    rep = a.twin.last_report
    assert rep is not None and rep.status == "updated" and rep.approximate
    assert adv.flags & AdvisoryFlag.CALIBRATION_APPROXIMATE
    assert any("no bit depth" in r and "approximate" in r for r in adv.reasons)
    # the chord inclination without a bit depth is the interval's: a finite update
    assert np.isfinite(a.twin.state.mean).all() and np.isfinite(a.twin.state.covariance).all()
    assert all(math.isfinite(v) for v in rep.innovation_sigmas)


def test_no_samples_at_all_is_skipped_and_named() -> None:
    cfg = CalibrationConfig(estimator="fixed")
    state = update(prior_state(cfg), Station(1000.0, 0.5, 1.0, 0), None, cfg)[0]
    after, rep = update(state, Station(1030.0, 0.5, 1.0, 1), None, cfg)
    assert rep.status == "skipped" and "no samples drilled" in rep.reason and after.updates == 0


def test_calibration_off_keeps_the_physics() -> None:
    model, settings_ = build_from_params({"calibration.mode": "off"})
    sim = simulate(model, SimulationSpec(length_m=300.0, **TRUTH))
    a = Advisor(model, settings_)
    out = []
    feed(a, sim.samples, out.append)
    assert a.twin.state.updates == 0
    for adv in out:
        assert adv.prediction is adv.physics
        if adv.prediction is not None:
            assert adv.steering == model.steer_from(adv.physics, settings_.target_build_rate_deg_per_30m)


# -- properties ----------------------------------------------------------------------------

depths = st.lists(st.one_of(st.floats(900.0, 1100.0), st.just(math.nan)), min_size=1, max_size=60)


@given(depths, st.floats(900.0, 1100.0), st.floats(0.0, 200.0))
def test_depth_weights_are_the_new_hole_inside_the_interval(
    d: list[float], md1: float, length: float
) -> None:
    arr = np.array(d)
    md2 = md1 + length
    w = depth_weights(arr, md1, md2)
    assert w.shape == arr.shape and (w >= 0.0).all() and w[-1] == 0.0
    finite = arr[np.isfinite(arr)]
    if finite.size:
        run_max = np.maximum.accumulate(np.where(np.isfinite(arr), arr, -np.inf))
        top = float(run_max[-1])
        first = float(run_max[np.isfinite(run_max)][0])
        expect = max(0.0, min(top, md2) - max(first, md1))
        assert float(w.sum()) == pytest.approx(expect, abs=1e-9)
    assert float(w.sum()) <= length + 1e-9


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(-5e-3, 5e-3),
            st.floats(-5e-4, 5e-4),
            st.floats(-5e-3, 5e-3),
            st.floats(-0.02, 0.02),
            st.floats(-0.02, 0.02),
        ),
        min_size=1,
        max_size=12,
    )
)
def test_filter_keeps_the_covariance_symmetric_and_positive(steps: list[tuple[float, ...]]) -> None:
    cfg = CalibrationConfig(estimator="fixed")
    state = update(prior_state(cfg), Station(0.0, 1.0, 1.0, 0), None, cfg)[0]
    md, inc, azi = 0.0, 1.0, 1.0
    for k, (kfb, kw, kfr, dinc, dazi) in enumerate(steps, 1):
        md += 30.0
        inc = min(max(inc + dinc, 0.1), 3.0)
        azi = (azi + dazi) % (2 * math.pi)
        state, rep = update(
            state, Station(md, inc, azi, k), IntervalRegressors(kfb, kw, kfr, 30.0, 10, False), cfg
        )
        p = state.covariance
        assert np.allclose(p, p.T, rtol=1e-9, atol=1e-18)
        assert np.linalg.eigvalsh(p)[0] > -1e-12 * np.abs(p).max()
        assert np.isfinite(state.mean).all() and rep.status in ("updated", "outlier")


@given(st.floats(1e-5, 1e-3), st.floats(-1e-3, 1e-3), st.floats(1e-5, 1e-3))
def test_an_exact_measurement_leaves_the_mean_unchanged(kfb: float, kw: float, kfr: float) -> None:
    cfg = CalibrationConfig(estimator="fixed")
    state = update(prior_state(cfg), Station(1000.0, 1.0, 1.0, 0), None, cfg)[0]
    kb, kr = _interval(state.mean, kfb, kw, kfr)
    new = Station(1030.0, 1.0 + kb * 30.0, 1.0 + kr * 30.0 / math.sin(1.0 + kb * 15.0), 1)
    after, _ = update(state, new, IntervalRegressors(kfb, kw, kfr, 30.0, 10, False), cfg)
    np.testing.assert_allclose(after.mean, state.mean, atol=2e-6 / DEG_PER_RAD)
    assert (np.diag(after.covariance) <= np.diag(state.covariance_at(1030.0, cfg)) + 1e-18).all()


@given(st.floats(-50.0, 50.0))
def test_wrap_angle_is_in_range_and_equivalent(a: float) -> None:
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9) and math.sin(w) == pytest.approx(
        math.sin(a), abs=1e-9
    )


@given(st.floats(0.2, 2.9), st.floats(-1e-3, 1e-3), st.floats(0.0, 200.0))
def test_march_of_a_constant_build_is_exact(inc: float, a: float, length: float) -> None:
    th, az, i_sin, i_inv = march(inc, 1.0, length, a, 0.0, 0.0)
    assert th == pytest.approx(min(max(inc + a * length, 0.0), math.pi), abs=1e-12)
    assert az == 1.0 and i_sin >= 0.0 and i_inv >= 0.0


def test_march_with_gravity_matches_the_ode_solution() -> None:
    """theta' = b sin(theta) has tan(theta/2) = tan(theta0/2) exp(b s)."""
    b, inc0, length = 2e-3, 0.6, 300.0
    th, *_ = march(inc0, 0.0, length, 0.0, b, 0.0)
    exact = 2.0 * math.atan(math.tan(inc0 / 2.0) * math.exp(b * length))
    assert th == pytest.approx(exact, abs=1e-6)


def test_interval_regressors_are_depth_weighted() -> None:
    depth = np.array([995.0, 1000.0, 1010.0, 1010.0, 1030.0, 1040.0])
    stamp = np.arange(6, dtype=np.int64)
    kfb = np.array([9.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    reg = interval_regressors(depth, stamp, kfb, kfb, kfb, 1000.0, 1030.0, 0, 5)
    # rows in force: [1000, 1010] row 1, [1010, 1010] row 2 (nothing), [1010, 1030] row 3.
    assert reg is not None and not reg.approximate and reg.weight_m == pytest.approx(30.0)
    assert reg.k_force_build == pytest.approx((10 * 1.0 + 20 * 3.0) / 30.0)
