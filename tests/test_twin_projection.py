"""The twin's projection and 3D recommendation against a known truth (docs/model.md §8-10).

Noise-free synthetic wells with a mismatch the twin was told (its prior is the truth), so the
projection must reproduce the true hole: tolerances are the integration and chord-model
differences, stated per assertion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bha_advisor.jobs.replay import feed
from bha_advisor.params.table import build_from_params
from bha_advisor.twin.advisor import Advisor, AdvisoryFlag, SteeringSample, SurveySample, WobSample
from bha_advisor.twin.simulate import SimulationSpec, simulate
from bha_advisor.units import DEG_PER_RAD, RAD_PER_DEG
from bha_advisor.well.geometry import min_curvature_step
from bha_advisor.well.survey import minimum_curvature

TRUTH = {
    "steering_gain": 1.8,
    "gravity_gain": 1.5,
    "build_bias_deg_per_30m": 0.5,
    "walk_bias_deg_per_30m": -0.4,
}
QUIET = {"wob_noise_n": 0.0, "force_noise_n": 0.0, "survey_noise_deg": 0.0, "dropouts_s": ()}


def told(**extra: object) -> dict[str, object]:
    """Parameters of a twin whose prior is the truth and that does not move from it (the fixed
    estimator with zero process noise: the adaptive one learns its bias noise)."""
    p: dict[str, object] = {
        "calibration.mode": "online",
        "calibration.estimator": "fixed",
        "calibration.process_gain_per_sqrt_m": 0.0,
        "calibration.process_bias_deg_per_30m_per_sqrt_m": 0.0,
    }
    for k, v in TRUTH.items():
        p[f"calibration.prior_{k}"] = v
        p[f"calibration.sigma_{k}"] = 1e-6
    p.update(extra)
    return p


def test_projection_to_the_bit_and_ahead_follows_the_true_hole() -> None:
    model, settings = build_from_params(told())
    sim = simulate(model, SimulationSpec(length_m=400.0, **QUIET, **TRUTH))  # type: ignore[arg-type]
    by_md = [(t["md_m"], t["inclination_deg"], t["azimuth_deg"]) for t in sim.truth]
    a = Advisor(model, settings)
    checked = 0
    for smp in sim.samples:
        if isinstance(smp, WobSample):
            adv = a.on_wob(smp)
        elif isinstance(smp, SurveySample):
            adv = a.on_survey(smp)
        else:
            adv = a.on_steering(smp)
        t = adv.twin
        if t is None or not math.isfinite(t.bit.md_m) or adv.inputs.survey is None:
            continue
        # The bit station: the true attitude at that md (0.003 deg: chord vs bit inclination).
        md, inc, azi = min(by_md, key=lambda r: abs(r[0] - t.bit.md_m))
        if abs(md - t.bit.md_m) < 1e-6:
            assert t.bit.inclination_rad * DEG_PER_RAD == pytest.approx(inc, abs=3e-3), md
            assert t.bit.azimuth_rad * DEG_PER_RAD == pytest.approx(azi, abs=3e-3), md
            checked += 1
    assert checked > 1000
    # Ahead: 30 m beyond a bit in a steady stretch, against the truth drilled later.
    adv = a.last
    assert adv is not None and adv.twin is not None
    assert adv.twin.ahead.md_m == pytest.approx(adv.twin.bit.md_m + 30.0)


def test_ahead_projection_matches_a_later_truth() -> None:
    """Stop the twin 30 m before the end of a steady stretch; its 30 m projection is the truth."""
    model, settings = build_from_params(told())
    spec = SimulationSpec(length_m=400.0, schedule=((0.0, 150e3, 5e3),), **QUIET, **TRUTH)  # type: ignore[arg-type]
    sim = simulate(model, spec)
    end_md = sim.truth[-1]["md_m"]
    a = Advisor(model, settings)
    for smp in sim.samples:
        if isinstance(smp, WobSample) and smp.bit_depth_m > end_md - 30.0:
            break
        {WobSample: a.on_wob, SteeringSample: a.on_steering, SurveySample: a.on_survey}[type(smp)](smp)  # type: ignore[operator]
    adv = a.last
    assert adv is not None and adv.twin is not None
    ahead = adv.twin.ahead
    md, inc, azi = min(
        ((t["md_m"], t["inclination_deg"], t["azimuth_deg"]) for t in sim.truth),
        key=lambda r: abs(r[0] - ahead.md_m),
    )
    assert abs(md - ahead.md_m) < 0.2
    assert ahead.inclination_rad * DEG_PER_RAD == pytest.approx(inc, abs=5e-3)
    assert ahead.azimuth_rad * DEG_PER_RAD == pytest.approx(azi, abs=5e-3)
    # sigma: the told parameters are certain, only the start station's noise remains.
    assert ahead.inclination_sigma_rad == pytest.approx(0.1 * RAD_PER_DEG, rel=1e-3)


def test_positions_are_minimum_curvature_of_the_stations() -> None:
    model, settings = build_from_params(told())
    sim = simulate(model, SimulationSpec(length_m=200.0, **QUIET, **TRUTH))  # type: ignore[arg-type]
    a = Advisor(model, settings)
    feed(a, sim.samples, lambda _a: None)
    surveys = [s for s in sim.samples if isinstance(s, SurveySample)]
    path = minimum_curvature(
        np.array([s.md_m for s in surveys]),
        np.array([s.inclination_rad for s in surveys]),
        np.array([s.azimuth_rad for s in surveys]),
    )
    adv = a.last
    assert adv is not None and adv.twin is not None
    last = surveys[-1]
    want = min_curvature_step(
        float(path.tvd_m[-1]),
        float(path.north_m[-1]),
        float(path.east_m[-1]),
        last.md_m,
        last.inclination_rad,
        last.azimuth_rad,
        adv.twin.bit.md_m,
        adv.twin.bit.inclination_rad,
        adv.twin.bit.azimuth_rad,
    )
    got = (adv.twin.bit.tvd_m, adv.twin.bit.north_m, adv.twin.bit.east_m)
    assert got == pytest.approx(want, abs=1e-9)


def _primed(**extra: object) -> Advisor:
    model, settings = build_from_params(told(**extra))
    a = Advisor(model, settings)
    a.on_wob(WobSample(1, 150e3, 1000.0))
    a.on_steering(SteeringSample(2, 0.0))
    a.on_survey(SurveySample(3, 1000.0, 0.6, 1.0))
    return a


def test_rate_target_with_turn_gives_force_and_toolface_that_land_it() -> None:
    a = _primed()
    centre = a.last.prediction.build_rate_deg_per_30m  # type: ignore[union-attr]  # calibrated, at 0 N
    walk = TRUTH["walk_bias_deg_per_30m"]
    # A target inside the actuator's reach: 0.1 deg/30 m more build, 30 % of the walk countered.
    target_build, target_right = centre + 0.1, 0.7 * walk
    target_turn = target_right / math.sin(0.6)
    model, settings = build_from_params(
        told(
            **{
                "advisor.target_build_rate_deg_per_30m": target_build,
                "target.turn_rate_deg_per_30m": target_turn,
            }
        )
    )
    t = a.reconfigure(model, settings).twin
    assert t is not None and not t.recommended_clamped
    force, tf = t.recommended_force_magnitude_n, t.recommended_toolface_rad
    assert 0.0 < force < 7.5e3 and 0.0 < tf < math.pi / 2  # more build, and to the right
    # Commanding it gives the target build and turn with the calibrated model.
    adv = a.on_steering(SteeringSample(4, force, tf))
    assert adv.prediction is not None and adv.twin is not None
    assert adv.prediction.build_rate_deg_per_30m == pytest.approx(target_build, abs=1e-9)
    assert adv.twin.right_rate_deg_per_30m == pytest.approx(target_right, abs=1e-9)


def test_unreachable_target_says_so_with_the_closest_achievable() -> None:
    a = _primed(**{"advisor.target_build_rate_deg_per_30m": 0.0, "target.turn_rate_deg_per_30m": 25.0})
    adv = a.last
    assert adv is not None and adv.twin is not None and adv.twin.recommended_clamped
    assert adv.flags & AdvisoryFlag.TARGET_UNREACHABLE
    assert adv.twin.recommended_force_magnitude_n == pytest.approx(7.5e3)
    assert any("closest achievable build" in r for r in adv.reasons), adv.reasons


def test_attitude_target_converts_to_rates_from_the_bit() -> None:
    a = _primed(
        **{
            "target.mode": "attitude",
            "target.md_m": 1100.0,
            "target.inclination_deg": 40.0,
            "target.azimuth_deg": 60.0,
        }
    )
    t = a.last.twin  # type: ignore[union-attr]
    assert t is not None
    remaining = 1100.0 - t.bit.md_m
    assert t.target_build_rate_deg_per_30m == pytest.approx(
        (40.0 * RAD_PER_DEG - t.bit.inclination_rad) / remaining * DEG_PER_RAD * 30.0, rel=1e-9
    )
    behind = _primed(**{"target.mode": "attitude", "target.md_m": 900.0, "target.inclination_deg": 40.0})
    assert any("is not ahead of the bit" in r for r in behind.last.reasons)  # type: ignore[union-attr]
