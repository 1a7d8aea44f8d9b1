"""The adaptive estimator, the survey QC and the hindcast statistics, against truths they were not given.

- The interval-mean update's moments against a Monte Carlo of the random walk it models.
- A walking bias (``SimulationSpec.bias_walk_deg_per_30m_per_sqrt_m``) recovered by q_hat
  within the grid's spacing; a steady truth gives a small q_hat.
- A mismatch truth (steering gain 1.8, gravity gain 1.5, biases +0.5/-0.4 deg/30 m): each
  parameter within 3 sigma, the gravity gain inside [0, 2.5], the published hindcast at most
  half of physics-only's.
- Survey QC: a repeated station, NaN, 1e308 m, an md out of order, 179.99 deg: each named by
  md and reason, never a NaN in the state.
- A tampered adaptive state (NaN, a negative variance, a non-symmetric covariance in a
  filter of the bank, ...) refused by the field's name.
- The statistics: the sign test's binomial p-value by hand, the bootstrap interval around the
  ratio, no ranking below 30 intervals.
"""

from __future__ import annotations

import math
import re
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from bha_advisor.jobs.replay import feed
from bha_advisor.params.calibration_state import CalibrationStateError, assembly_hash, load_state, write_state
from bha_advisor.params.table import build_from_params, defaults
from bha_advisor.twin.advisor import Advisor, SurveySample
from bha_advisor.twin.assimilation import UNEXPLAINED_BIAS_NOISE, SurveyAssimilator, TwinConfig
from bha_advisor.twin.calibration import (
    BIAS_NOISE_GRID_DEG_PER_30M_PER_SQRT_M,
    GRAVITY_GAIN_MAX,
    GRAVITY_GAIN_MIN,
    PARAMETER_NAMES,
    PRIOR_NOMINAL_WOB_N,
    CalibrationConfig,
    Station,
    clip_gravity_gain,
    interval_mean_update,
)
from bha_advisor.twin.hindcast import (
    MIN_INTERVALS_TO_RANK,
    WITHIN_NOISE,
    bootstrap_ratio,
    sign_test,
    summarize,
    verdict,
)
from bha_advisor.twin.limits import MAX_MD_M
from bha_advisor.twin.projection import Row
from bha_advisor.twin.simulate import SimulationSpec, simulate
from bha_advisor.twin.survey_qc import check_station
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M, RAD_PER_DEG

ADAPTIVE = {"advisor.project_survey_to_bit": True, "calibration.mode": "online",
            "calibration.estimator": "adaptive", "calibration.sigma_gravity_gain": 0.5}
TRUTH = {"steering_gain": 1.8, "gravity_gain": 1.5, "build_bias_deg_per_30m": 0.5,
         "walk_bias_deg_per_30m": -0.4}
NOISE_DEG = 0.1
GRID_RATIO = BIAS_NOISE_GRID_DEG_PER_30M_PER_SQRT_M[1] / BIAS_NOISE_GRID_DEG_PER_30M_PER_SQRT_M[0]


def physics_rating_params() -> dict[str, float]:
    """The synthetic tool's data sheet: the thesis physics itself (its rated curvature is the
    model's at full force, so the steering gain's prior is 1 +/- 1)."""
    model, _ = build_from_params(ADAPTIVE)
    k_per_n = model.predict(PRIOR_NOMINAL_WOB_N, 0.0, 0.5 * math.pi).curvature_per_newton_force
    k_full = k_per_n * model.force_max_n
    return {**ADAPTIVE, "actuator.rated_dls_deg_per_30m": k_full * DEG_PER_RAD * DLS_COURSE_30M_M}


def run(spec: SimulationSpec) -> Advisor:
    params = physics_rating_params()
    model, settings = build_from_params(params)
    advisor = Advisor(model, settings)
    assert advisor.twin.prior.mean[0] == pytest.approx(1.0, rel=1e-9)
    feed(advisor, simulate(model, spec).samples, lambda _a: None)
    return advisor


@cache
def mismatch() -> Advisor:
    return run(SimulationSpec(length_m=1500.0, survey_noise_deg=NOISE_DEG, sample_period_s=30.0, **TRUTH))


def test_interval_mean_moments_match_a_monte_carlo_of_the_walk() -> None:
    """x walks by q per metre from N(x0, P); the survey sees the mean of x over L. The update's
    S and C must be the walk's Var(mean) and Cov(x_L, mean): 4 sigma of the sampling error."""
    rng = np.random.default_rng(3)
    p0, q, length, steps, n = 0.4, 0.02, 30.0, 300, 20_000
    x0 = rng.normal(0.0, math.sqrt(p0), n)
    walk = np.cumsum(rng.normal(0.0, math.sqrt(q * length / steps), (n, steps)), axis=1)
    path = x0[:, None] + walk
    mean = path.mean(axis=1)
    end = path[:, -1]
    var_mean, cov_end = float(np.var(mean)), float(np.cov(end, mean)[0, 1])
    r = 1e-6
    h = np.eye(1)
    _, p1, _, s, _ = interval_mean_update(np.zeros(1), np.array([[p0]]), np.array([[q]]), length, h,
                                          np.zeros(1), np.array([[r]]))
    assert s[0, 0] - r == pytest.approx(var_mean, rel=4.0 * math.sqrt(2.0 / n) + 0.01)
    # P+ = P + qL - C^2 / S: the walk's conditional variance of x_L given the mean
    want = float(np.var(end)) - cov_end**2 / (var_mean + r)
    assert p1[0, 0] == pytest.approx(want, rel=0.05)


def test_walking_bias_is_recovered_by_q_hat() -> None:
    walk = 0.05
    adv = run(SimulationSpec(length_m=1500.0, start_inclination_deg=60.0, survey_noise_deg=NOISE_DEG,
                             sample_period_s=60.0, bias_walk_deg_per_30m_per_sqrt_m=walk))
    q_hat = adv.twin.bias_noise_deg_per_30m_per_sqrt_m
    assert walk / GRID_RATIO**2 <= q_hat <= walk * GRID_RATIO**2, q_hat


def test_steady_truth_gives_a_small_q_hat() -> None:
    q_hat = mismatch().twin.bias_noise_deg_per_30m_per_sqrt_m
    assert q_hat <= 0.03, q_hat  # a steady truth: far below the Volve sections' 0.12
    # the physics explains this hole: no note in the summary or the advisories
    adv = mismatch()
    assert adv.twin.physics_note() == "" and adv.last is not None
    assert not any("not explaining" in r for r in adv.last.reasons)
    assert adv.last.twin is not None and adv.last.twin.bias_noise_deg_per_30m_per_sqrt_m == q_hat


def test_a_fast_walking_bias_is_said_in_words() -> None:
    """Biases walking at 0.3 deg/30 m per sqrt(m) (a formation that keeps changing, or unrecorded
    steering): q_hat at or above UNEXPLAINED_BIAS_NOISE, and the advisory says the physics is not
    explaining the hole, naming q_hat and the threshold."""
    adv = run(SimulationSpec(length_m=600.0, start_inclination_deg=60.0, survey_noise_deg=NOISE_DEG,
                             sample_period_s=60.0, bias_walk_deg_per_30m_per_sqrt_m=0.3))
    q_hat = adv.twin.bias_noise_deg_per_30m_per_sqrt_m
    assert q_hat >= UNEXPLAINED_BIAS_NOISE, q_hat
    assert adv.last is not None
    notes = [r for r in adv.last.reasons if "the physics is not explaining the hole" in r]
    assert len(notes) == 1 and f"the biases walk by {q_hat:.3g} deg/30 m per sqrt(m), at least" in notes[0]
    assert adv.twin.estimator_block()["physics_note"] in notes[0]


def test_mismatch_recovered_within_3_sigma_and_gravity_gain_in_range() -> None:
    twin = mismatch().twin
    params = twin.state.parameters()
    for name in PARAMETER_NAMES:
        v, s = params[name]["value"], params[name]["sigma"]
        assert abs(v - TRUTH[name]) <= 3.0 * s, (name, v, s)
    for _md, values, _sig in twin.state.history:
        assert GRAVITY_GAIN_MIN <= values[1] <= GRAVITY_GAIN_MAX
    assert twin.state.bank is not None


def test_mismatch_published_hindcast_beats_physics_and_holds_its_sigma() -> None:
    h = summarize(mismatch().twin.hindcasts)
    rms = h["rms_inclination_error_deg"]
    assert rms["published"] <= 0.5 * rms["uncalibrated"]
    assert rms["published"] <= rms["constant_rate"], rms
    assert 0.85 <= h["coverage_2sigma_by_predictor"]["published"] <= 1.0
    assert 0.5 <= h["z_rms"]["published"] <= 1.5


def test_gravity_gain_clip_moves_the_correlated_bias() -> None:
    x = np.array([1.0, -1.0, 1e-3, 0.0])
    p = np.diag([1.0, 0.25, 1e-6, 1e-6])
    p[1, 2] = p[2, 1] = -4e-4  # g_w and b_b trade off (no steering data)
    out, moved = clip_gravity_gain(x, p)
    assert moved and out[1] == GRAVITY_GAIN_MIN
    assert out[2] == pytest.approx(1e-3 + (-4e-4) * (1.0 / 0.25))
    same, moved = clip_gravity_gain(np.array([1.0, 2.0, 0.0, 0.0]), p)
    assert not moved and same[1] == 2.0


def _assimilator() -> SurveyAssimilator:
    twin = SurveyAssimilator(TwinConfig(calibration=CalibrationConfig(estimator="adaptive")))
    for k in range(400):
        twin.add_row(Row(k * 1_000_000_000, 1000.0 + k * 0.5, 1e-5, 2e-5, 0.0, 0.0))
    return twin


def _finite_state(twin: SurveyAssimilator) -> bool:
    s = twin.state
    return bool(np.isfinite(s.mean).all() and np.isfinite(s.covariance).all()
                and math.isfinite(twin.bias_noise_deg_per_30m_per_sqrt_m) and math.isfinite(twin.twin_weight))


def test_survey_qc_names_each_bad_station_and_keeps_the_state_finite() -> None:
    twin = _assimilator()
    good = [Station(1000.0, 0.50, 1.00, 0), Station(1030.0, 0.51, 1.00, 60), Station(1060.0, 0.52, 1.01, 120)]
    for s in good:
        twin.on_survey(s)
    bad = [
        (Station(1090.0, 0.52, 1.01, 180), "repeats the station at md 1060 m"),
        (Station(math.nan, 0.5, 1.0, 181), "is not finite"),
        (Station(1e308, 0.5, 1.0, 182), "deeper than any well"),
        (Station(1091.0, 200.0 * RAD_PER_DEG, 1.0, 184), "outside [0, pi]"),
    ]
    for s, words in bad:
        rep = twin.on_survey(s)
        assert rep.status == "rejected" and words in rep.reason, rep.reason
        assert twin.rejected_stations[-1] == (s.md_m, rep.reason) or math.isnan(s.md_m)
        assert _finite_state(twin)
    assert twin.state.rejected == len(bad) and len(twin.rejected_stations) == len(bad)
    assert twin.state.last_station == good[-1]
    block = twin.estimator_block()
    assert block["rejected"] == len(bad) and block["rejected_stations"][0]["md_m"] == 1090.0
    # out of order: named, and the filter re-anchors there (parameters kept)
    mean = twin.state.mean.copy()
    rep = twin.on_survey(Station(1040.0, 0.5, 1.0, 190))
    assert "survey md 1040.0 m is not beyond the state's last station 1060.0 m" in rep.reason
    assert np.array_equal(twin.state.mean, mean) and _finite_state(twin)
    # 179.99 deg is a valid (if odd) inclination: used, and nothing goes NaN
    rep = twin.on_survey(Station(1100.0, 179.99 * RAD_PER_DEG, 1.0, 240))
    assert rep.status == "updated" and _finite_state(twin)


def test_a_repeat_in_a_straight_hold_is_a_measurement() -> None:
    twin = _assimilator()
    for k in range(4):
        rep = twin.on_survey(Station(1000.0 + 30.0 * k, 0.5, 1.0, 60 * k))
        assert rep.status == "updated" or k == 0, rep.reason
    assert twin.state.rejected == 0


def test_repeated_last_station_is_named_in_the_advisory() -> None:
    """The Volve F-9 A 8 1/2 in case: the last station repeats the one before (a projection to TD)."""
    model, settings = build_from_params(physics_rating_params())
    sim = simulate(model, SimulationSpec(length_m=300.0, sample_period_s=30.0))
    advisor = Advisor(model, settings)
    feed(advisor, sim.samples, lambda _a: None)
    last = next(s for s in reversed(sim.samples) if isinstance(s, SurveySample))
    repeat = SurveySample(last.stamp_ns + 10**9, last.md_m + 25.0, last.inclination_rad, last.azimuth_rad)
    adv = advisor.on_survey(repeat)
    assert any(f"survey station at md {last.md_m + 25.0:g} m rejected: it repeats" in r for r in adv.reasons)
    assert advisor.twin.rejected_stations[-1][0] == repeat.md_m


@given(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True),
       st.floats(allow_nan=True, allow_infinity=True))
def test_check_station_accepts_only_finite_in_range_values(md: float, inc: float, azi: float) -> None:
    why = check_station(md, inc, azi, (1000.0, 0.5, 1.0), (970.0, 0.49, 1.0))
    assert isinstance(why, str)
    if not why:
        assert math.isfinite(md) and 0.0 <= md <= MAX_MD_M and 0.0 <= inc <= math.pi
        assert 0.0 <= azi <= 2.0 * math.pi and not (md > 1000.0 and (inc, azi) == (0.5, 1.0))
    else:
        assert why.startswith("survey station at md ")


def test_sign_test_p_value_by_hand() -> None:
    res = sign_test([0.1] * 8 + [0.5, 0.5], [1.0] * 8 + [0.5, 0.5])
    assert (res["closer"], res["farther"], res["tied"]) == (8, 0, 2)
    assert res["p_value"] == pytest.approx(2.0 / 2**8)
    res = sign_test([1.0, 0.1, 1.0, 0.1], [0.5] * 4)
    assert res["p_value"] == 1.0  # 2 of 4 either way: P(X <= 2) doubled, capped at 1


def test_bootstrap_interval_brackets_the_ratio_and_is_seeded() -> None:
    rng = np.random.default_rng(11)
    base = rng.normal(0.0, 1.0, 40)
    errs = 0.5 * base + rng.normal(0.0, 0.1, 40)
    a, b = bootstrap_ratio(errs, base), bootstrap_ratio(errs, base)
    assert a == b and a["low"] < a["ratio"] < a["high"] < 1.0
    assert verdict(40, a).startswith("better than constant rate")
    assert verdict(MIN_INTERVALS_TO_RANK - 1, a).startswith(WITHIN_NOISE)


def _adaptive_state_file(tmp_path: Path) -> tuple[Path, str, SurveyAssimilator]:
    twin = _assimilator()
    for k, s in enumerate([Station(1000.0, 0.50, 1.00, 0), Station(1030.0, 0.51, 1.00, 60),
                           Station(1060.0, 0.53, 1.01, 120), Station(1090.0, 0.54, 1.01, 180)]):
        twin.on_survey(s)
        assert k == 0 or (twin.last_report is not None and twin.last_report.status == "updated")
    key = assembly_hash(defaults())
    path = tmp_path / "state.yaml"
    write_state(path, twin.state, key)
    return path, key, twin


def test_adaptive_state_round_trips(tmp_path: Path) -> None:
    path, key, twin = _adaptive_state_file(tmp_path)
    back = load_state(path, key)
    assert back.bank is not None and twin.state.bank is not None
    assert back.bank.selected == twin.state.bank.selected
    assert np.array_equal(back.bank.covariances, twin.state.bank.covariances)
    assert back.average_log_score == twin.state.average_log_score and back.rejected == twin.state.rejected
    cfg = CalibrationConfig(estimator="adaptive")
    assert back.bias_noise_deg_per_30m_per_sqrt_m(cfg) == twin.bias_noise_deg_per_30m_per_sqrt_m


@pytest.mark.parametrize(("edit", "words"), [
    (lambda d: d["estimator"]["filters"][3]["covariance"][0].__setitem__(0, float("nan")),
     "estimator.filters[3].covariance[0][0]"),
    (lambda d: d["estimator"]["filters"][5]["covariance"][2].__setitem__(2, -1e-9),
     "estimator.filters[5].covariance[2][2]"),
    (lambda d: d["estimator"]["filters"][0]["covariance"][0].__setitem__(1, 0.3),
     "estimator.filters[0].covariance' is not symmetric"),
    (lambda d: d["estimator"]["filters"][1].__setitem__("log_likelihood", float("inf")),
     "estimator.filters[1].log_likelihood"),
    (lambda d: d["estimator"].__setitem__("selected", 99), "estimator.selected"),
    (lambda d: d["estimator"]["bias_noise_grid_deg_per_30m_per_sqrt_m"].__setitem__(0, -0.1),
     "estimator.bias_noise_grid_deg_per_30m_per_sqrt_m"),
    (lambda d: d.__setitem__("average_log_score", [0.0, float("nan")]), "average_log_score[1]"),
])
def test_tampered_adaptive_state_is_refused_by_name(tmp_path: Path, edit: Any, words: str) -> None:
    path, key, _ = _adaptive_state_file(tmp_path)
    doc = yaml.safe_load(path.read_text())
    edit(doc)
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(CalibrationStateError, match=re.escape(words)):
        load_state(path, key)


def test_published_station_is_the_mixture_of_the_twin_and_constant_rate() -> None:
    twin = _assimilator()
    for s in (Station(1000.0, 0.50, 1.00, 0), Station(1030.0, 0.52, 1.00, 60),
              Station(1060.0, 0.55, 1.02, 120)):
        twin.on_survey(s)
    station = twin.project(twin.rows[-1], 1150.0).bit
    cr = twin.constant_rate(station.md_m)
    assert cr is not None
    # by hand: the last interval's build (0.03 rad over 30 m) held for 90 m
    assert cr[0] == pytest.approx(0.55 + 0.03 / 30.0 * (station.md_m - 1060.0))
    w = twin.twin_weight
    pub = twin.published(station)
    assert pub.inclination_rad == pytest.approx(w * station.inclination_rad + (1.0 - w) * cr[0])
    spread = (station.inclination_rad - cr[0]) ** 2
    want = w * station.inclination_sigma_rad**2 + (1.0 - w) * cr[1] ** 2 + w * (1.0 - w) * spread
    assert pub.inclination_sigma_rad == pytest.approx(math.sqrt(want))
    assert (pub.md_m, pub.tvd_m) == (station.md_m, station.tvd_m) or math.isnan(station.tvd_m)


def test_summary_coverage_and_z_rms_by_hand() -> None:
    """Four intervals with errors of 0.5, 1, 3 and 1 sigma (inclination; azimuth exact)."""
    from bha_advisor.twin.hindcast import HindcastRecord

    sig = 0.01
    recs = []
    for k, z in enumerate((0.5, 1.0, 3.0, 1.0)):
        preds = (0.5 + z * sig, 0.5, 0.5 + 2.0 * z * sig, 0.5 + z * sig)
        recs.append(HindcastRecord(1000.0 + 30 * k, 1030.0 + 30 * k, 0.5, 1.0, preds, (1.0,) * 4,
                                   (sig,) * 4, (sig,) * 4))
    h = summarize(recs)
    assert h["intervals"] == 4
    # inclination: 3 of 4 inside 2 sigma; azimuth: 4 of 4 (errors 0)
    assert h["coverage_2sigma_by_predictor"]["calibrated"] == pytest.approx(7 / 8)
    assert h["z_rms"]["calibrated"] == pytest.approx(math.sqrt((0.25 + 1 + 9 + 1) / 8))
    assert h["rms_inclination_error_deg"]["published"] == pytest.approx(
        math.sqrt((0.25 + 1 + 9 + 1) / 4) * sig * DEG_PER_RAD)
    pub = h["against_constant_rate"]["published"]
    assert pub["sign_test_inclination"]["closer"] == 4  # half the constant-rate error each time
    assert pub["rms_ratio_inclination"]["ratio"] == pytest.approx(0.5)
    assert pub["verdict"].startswith(WITHIN_NOISE)
