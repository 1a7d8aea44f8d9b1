"""A deterministic synthetic well: the stationary model drills forward with known parameters.

The true hole follows the model exactly: at each step the inclination changes by K ds, with K
the stationary curvature for the true (applied) WOB and steering force at the current chord
inclination. The published inputs carry sensor noise and a few dropouts; surveys every
``survey_interval_m`` carry survey noise. Because the truth is known, advisories can be
scored exactly against it (``truth`` in the result).

A *mismatch* makes the truth differ from the advisor's physics the way docs/model.md §7's
calibrated model says a real well does: Kb = g_w Kw + g_Phi KPhi Phi_b + b_b and
Kr = g_Phi KPhi Phi_r + b_r, with the azimuth following d(alpha)/ds = Kr / sin(theta).
With ``survey_noise_deg`` set, the station noise follows the filter's model: that sigma on
the inclination, and that sigma over sin(theta) on the azimuth (cross-axial noise). The
defaults (no mismatch) drill exactly the well they always drilled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bha_advisor.errors import InvalidInputError
from bha_advisor.model.dimensional import StationaryModel
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.twin.calibration import full_force_curvature_per_m
from bha_advisor.twin.calibration_names import PARAMETER_NAMES
from bha_advisor.units import (
    DEG_PER_RAD,
    DLS_COURSE_30M_M,
    NS_PER_S,
    RAD_PER_DEG,
    curvature_to_dls_deg_per_30m,
)
from bha_advisor.well.geometry import MIN_SIN_INCLINATION

START_STAMP_S = 1_800_000_000  # s: 2027-01-15, a fixed epoch for reproducible stamps


@dataclass(frozen=True)
class SimulationSpec:
    """What the synthetic well drills (SI; degrees only in names that say so)."""

    seed: int = 7
    start_md_m: float = 1000.0
    length_m: float = 600.0
    start_inclination_deg: float = 30.0
    azimuth_rad: float = 1.0
    rop_m_per_h: float = 60.0
    sample_period_s: float = 10.0
    survey_interval_m: float = 30.0
    wob_noise_n: float = 2e3
    force_noise_n: float = 100.0
    survey_inc_noise_deg: float = 0.005
    survey_azi_noise_deg: float = 0.05
    # (fraction of the length, WOB N, steering force N): the force changes sign mid-way.
    schedule: tuple[tuple[float, float, float], ...] = (
        (0.0, 130e3, 5e3), (0.2, 160e3, 5e3), (0.35, 150e3, 0.0), (0.5, 140e3, -5e3), (0.8, 170e3, -5e3))
    dropouts_s: tuple[tuple[float, float], ...] = ((3000.0, 3300.0), (21000.0, 21180.0))  # no inputs
    # The truth mismatch (docs/model.md §7): what the advisor's physics does not know.
    steering_gain: float = 1.0
    gravity_gain: float = 1.0
    build_bias_deg_per_30m: float = 0.0
    walk_bias_deg_per_30m: float = 0.0
    survey_noise_deg: float | None = None  # None: survey_inc_noise_deg / survey_azi_noise_deg as given
    toolface_rad: float = math.nan  # steering toolface of every command (NaN: planar)
    # Both biases random-walk by this per sqrt(m) drilled (a formation that keeps changing, or
    # unrecorded steering), from their values above; 0: constant biases.
    bias_walk_deg_per_30m_per_sqrt_m: float = 0.0

    def mismatch(self) -> dict[str, float | None]:
        """The mismatch, as recorded in the truth JSON."""
        return {**{name: getattr(self, name) for name in PARAMETER_NAMES},
                "survey_noise_deg": self.survey_noise_deg,
                "toolface_rad": self.toolface_rad,
                "bias_walk_deg_per_30m_per_sqrt_m": self.bias_walk_deg_per_30m_per_sqrt_m}


@dataclass
class Simulation:
    """The published samples (in stamp order) and the truth at every sample."""

    samples: list[WobSample | SteeringSample | SurveySample] = field(default_factory=list)
    truth: list[dict[str, float]] = field(default_factory=list)


def truth_rated_dls_deg_per_30m(model: StationaryModel, spec: SimulationSpec = SimulationSpec()) -> float:
    """The rating (deg/30 m at 100 % steering ratio, ``actuator.rated_dls_deg_per_30m``) of the
    tool the synthetic well drills with: its true steering gain times the model's curvature at
    full force (:func:`~bha_advisor.twin.calibration.full_force_curvature_per_m`), so that the
    rating's implied steering gain is the truth's."""
    return curvature_to_dls_deg_per_30m(spec.steering_gain * full_force_curvature_per_m(model))


def _applied(spec: SimulationSpec, frac: float) -> tuple[float, float]:
    wob, force = spec.schedule[0][1], spec.schedule[0][2]
    for start, w, f in spec.schedule:
        if frac >= start:
            wob, force = w, f
    return wob, force


def simulate(model: StationaryModel, spec: SimulationSpec = SimulationSpec()) -> Simulation:
    """Drill the synthetic well. Deterministic for a given model and spec.

    Raises:
        InvalidInputError: a negative seed (numpy's generator takes seeds >= 0).
    """
    if spec.seed < 0:
        raise InvalidInputError("seed", spec.seed, "an integer >= 0")
    walk = spec.bias_walk_deg_per_30m_per_sqrt_m
    if not (math.isfinite(walk) and walk >= 0.0):
        raise InvalidInputError("bias_walk_deg_per_30m_per_sqrt_m", walk, ">= 0 and finite")
    walk_rng = np.random.default_rng([spec.seed, 1])  # its own stream: the noise draws stay the same
    rng = np.random.default_rng(spec.seed)
    sim = Simulation()
    dt = spec.sample_period_s
    ds = spec.rop_m_per_h / 3600.0 * dt  # m drilled per sample
    steps = round(spec.length_m / ds)
    md = spec.start_md_m
    inc = spec.start_inclination_deg * RAD_PER_DEG
    azi = spec.azimuth_rad
    next_survey = spec.start_md_m
    ell = model.length_m
    g_f, g_w = spec.steering_gain, spec.gravity_gain
    b_b = spec.build_bias_deg_per_30m / (DEG_PER_RAD * DLS_COURSE_30M_M)
    b_r = spec.walk_bias_deg_per_30m / (DEG_PER_RAD * DLS_COURSE_30M_M)
    tf = spec.toolface_rad
    cos_tf, sin_tf = (1.0, 0.0) if math.isnan(tf) else (math.cos(tf), math.sin(tf))

    step_walk = walk / (DEG_PER_RAD * DLS_COURSE_30M_M) * math.sqrt(ds)  # 1/m per sample

    def curvature(wob: float, force: float, theta: float) -> tuple[float, float]:
        p = model.predict(wob, force * cos_tf, theta)
        k_f = p.curvature_per_newton_force
        k_w = p.curvature_per_m - k_f * force * cos_tf
        # Exactly the physics when there is no mismatch (the terms added are zeros).
        k_b = p.curvature_per_m + (g_w - 1.0) * k_w + (g_f - 1.0) * k_f * force * cos_tf + b_b
        return k_b, g_f * k_f * force * sin_tf + b_r

    for k in range(steps + 1):
        t_s = k * dt
        stamp = START_STAMP_S * NS_PER_S + round(t_s * NS_PER_S)
        wob, force = _applied(spec, (md - spec.start_md_m) / spec.length_m)
        # Chord inclination: the arc's midpoint, ell/2 behind the bit.
        k_true, _ = curvature(wob, force, inc)
        theta_m = inc - 0.5 * k_true * ell
        k_true, k_right = curvature(wob, force, theta_m)
        if md >= next_survey - 1e-9:
            if spec.survey_noise_deg is None:
                inc_noise, azi_noise = spec.survey_inc_noise_deg, spec.survey_azi_noise_deg
            else:
                inc_noise = spec.survey_noise_deg
                azi_noise = spec.survey_noise_deg / max(math.sin(inc), MIN_SIN_INCLINATION)
            sim.samples.append(SurveySample(
                stamp + 2_000_000, md,
                min(max(inc + rng.normal(0.0, inc_noise) * RAD_PER_DEG, 0.0), math.pi),
                (azi + rng.normal(0.0, azi_noise) * RAD_PER_DEG) % (2.0 * math.pi)))
            next_survey += spec.survey_interval_m
        dropped = any(a <= t_s < b for a, b in spec.dropouts_s)
        if not dropped:
            sim.samples.append(WobSample(stamp, max(wob + rng.normal(0.0, spec.wob_noise_n), 0.0), md))
            sim.samples.append(SteeringSample(stamp + 1_000_000, force + rng.normal(0.0, spec.force_noise_n),
                                              tf))
        sim.truth.append({"stamp_ns": stamp, "md_m": md, "inclination_deg": inc * DEG_PER_RAD,
                          "azimuth_deg": azi * DEG_PER_RAD,
                          "wob_n": wob, "force_n": force, "curvature_per_m": k_true,
                          "right_curvature_per_m": k_right,
                          "build_rate_deg_per_30m": curvature_to_dls_deg_per_30m(k_true), "dropout": dropped})
        if walk > 0.0:
            sim.truth[-1]["build_bias_deg_per_30m"] = curvature_to_dls_deg_per_30m(b_b)
            sim.truth[-1]["walk_bias_deg_per_30m"] = curvature_to_dls_deg_per_30m(b_r)
            b_b += step_walk * float(walk_rng.normal())
            b_r += step_walk * float(walk_rng.normal())
        inc = min(max(inc + k_true * ds, 0.0), math.pi)  # a walking truth may reach the vertical
        azi += k_right / max(math.sin(theta_m), MIN_SIN_INCLINATION) * ds
        md += ds
    sim.samples.sort(key=lambda s: s.stamp_ns)
    return sim
