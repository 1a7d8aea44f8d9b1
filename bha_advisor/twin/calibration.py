"""Calibration of the twin against surveys: a linear Kalman filter over four named parameters.

docs/model.md §7. The calibrated model is

    Kb = g_w Kw + g_Phi KPhi Phi_b + b_b        (build curvature, 1/m)
    Kr =          g_Phi KPhi Phi_r + b_r        (right curvature, 1/m)

with the state x = (steering_gain g_Phi, gravity_gain g_w, build bias b_b, walk bias b_r).
Inside, the biases are curvatures (1/m); they are reported in deg/30 m (the names of
:data:`PARAMETER_NAMES` say so). Both observations of a survey interval are linear in x, so
the filter is exact for the linear model:

- between updates the parameters random-walk: P grows by Q per metre drilled;
- one update per new survey: z = (measured build, measured right curvature) of the interval,
  H = depth-weighted means of the regressors (KPhi Phi_b, Kw, 1, 0) and (KPhi Phi_r, 0, 0, 1)
  of the samples the *bit* drilled in the interval (:func:`interval_regressors`);
- measurement sigma sqrt(2) sigma_theta / dmd for the build, sqrt(2) sigma_x / dmd for the
  right curvature, with sigma_x the cross-axial direction noise (the station azimuth sigma
  is sigma_x / sin(theta), and the right curvature is sin(theta) d(alpha)/ds);
- each component is gated: an innovation beyond ``gate_sigma`` times its predicted sigma is
  an outlier and not used. The components are applied one after the other (R is diagonal),
  in the Joseph form, which keeps P symmetric positive definite.

Pure numpy; every function takes arrays and returns new frozen states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from bha_advisor.errors import InvalidInputError
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M, RAD_PER_DEG
from bha_advisor.well.geometry import interval_rates

PARAMETER_NAMES = ("steering_gain", "gravity_gain", "build_bias_deg_per_30m", "walk_bias_deg_per_30m")
N_PARAMETERS = 4
RATE_PER_CURVATURE = DEG_PER_RAD * DLS_COURSE_30M_M  # (deg/30 m) per (1/m)
# Reported value = internal value * scale: the gains are dimensionless, the biases 1/m inside.
REPORT_SCALE = np.array([1.0, 1.0, RATE_PER_CURVATURE, RATE_PER_CURVATURE])
MIN_INTERVAL_M = 1.0  # m: a survey interval shorter than this gives no update (named)
SMALL_INCLINATION_RAD = 5.0 * RAD_PER_DEG  # below: the right curvature from the dogleg split
REOPEN_AFTER_OUTLIERS = 2  # a row gated out this many surveys in a row re-opens its bias
MIN_DEPTH_COVERAGE = 0.5  # fraction of an interval the bit-depth samples must cover, else stamps


@dataclass(frozen=True)
class CalibrationConfig:
    """Priors, process noise, survey noise and the gate of the filter (reported units).

    The defaults are physical, not fitted to any well: gains of 1 +/- 1 (the model is off by
    an unknown factor of order one, docs/model.md §5), biases 0 +/- 2 deg/30 m (formation tendency
    and walk of a few deg/30 m at most), gains that drift 5 % and biases 0.2 deg/30 m per
    100 m (wear, formations), MWD survey
    noise of 0.1 deg (ISCWSA MWD order of magnitude).
    """

    prior_steering_gain: float = 1.0
    prior_gravity_gain: float = 1.0
    prior_build_bias_deg_per_30m: float = 0.0
    prior_walk_bias_deg_per_30m: float = 0.0
    sigma_steering_gain: float = 1.0
    sigma_gravity_gain: float = 1.0
    sigma_build_bias_deg_per_30m: float = 2.0
    sigma_walk_bias_deg_per_30m: float = 2.0
    process_gain_per_sqrt_m: float = 0.005
    process_bias_deg_per_30m_per_sqrt_m: float = 0.02
    survey_inclination_sigma_deg: float = 0.1
    survey_azimuth_sigma_deg: float = 0.1
    gate_sigma: float = 4.0

    def __post_init__(self) -> None:
        for name in (
            "prior_steering_gain",
            "prior_gravity_gain",
            "prior_build_bias_deg_per_30m",
            "prior_walk_bias_deg_per_30m",
        ):
            if not math.isfinite(getattr(self, name)):
                raise InvalidInputError(name, getattr(self, name), "a finite number")
        for name in (
            "sigma_steering_gain",
            "sigma_gravity_gain",
            "sigma_build_bias_deg_per_30m",
            "sigma_walk_bias_deg_per_30m",
            "survey_inclination_sigma_deg",
            "survey_azimuth_sigma_deg",
            "gate_sigma",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise InvalidInputError(name, v, "> 0 and finite")
        for name in ("process_gain_per_sqrt_m", "process_bias_deg_per_30m_per_sqrt_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise InvalidInputError(name, v, ">= 0 and finite")

    def prior_mean(self) -> np.ndarray:
        """The prior state (internal units: biases in 1/m)."""
        reported = np.array(
            [
                self.prior_steering_gain,
                self.prior_gravity_gain,
                self.prior_build_bias_deg_per_30m,
                self.prior_walk_bias_deg_per_30m,
            ]
        )
        out: np.ndarray = reported / REPORT_SCALE
        return out

    def prior_covariance(self) -> np.ndarray:
        """The prior covariance (internal units)."""
        s = (
            np.array(
                [
                    self.sigma_steering_gain,
                    self.sigma_gravity_gain,
                    self.sigma_build_bias_deg_per_30m,
                    self.sigma_walk_bias_deg_per_30m,
                ]
            )
            / REPORT_SCALE
        )
        return np.diag(s * s)

    def process_per_m(self) -> np.ndarray:
        """The random-walk covariance added per metre drilled (internal units)."""
        g = self.process_gain_per_sqrt_m
        b = self.process_bias_deg_per_30m_per_sqrt_m / RATE_PER_CURVATURE
        return np.diag([g * g, g * g, b * b, b * b])

    @property
    def inclination_sigma_rad(self) -> float:
        return self.survey_inclination_sigma_deg * RAD_PER_DEG

    @property
    def cross_axial_sigma_rad(self) -> float:
        return self.survey_azimuth_sigma_deg * RAD_PER_DEG


@dataclass(frozen=True)
class Station:
    """A survey station the filter has used: md (m), inclination, azimuth (rad), stamp (ns)."""

    md_m: float
    inclination_rad: float
    azimuth_rad: float
    stamp_ns: int


@dataclass(frozen=True)
class CalibrationState:
    """The filter's state: mean and covariance (internal units), last station and counts.

    ``md_m`` is the md the covariance refers to (the last update, or the first station).
    """

    mean: np.ndarray
    covariance: np.ndarray
    md_m: float = math.nan
    last_station: Station | None = None
    updates: int = 0
    outliers: int = 0
    approximate: int = 0
    skipped: int = 0
    history: tuple[tuple[float, tuple[float, ...], tuple[float, ...]], ...] = field(default=())
    streak: tuple[int, int] = (0, 0)  # consecutive gated-out surveys of the build and right rows

    def values(self) -> np.ndarray:
        """Parameter values in reported units (gains, deg/30 m)."""
        out: np.ndarray = self.mean * REPORT_SCALE
        return out

    def sigmas(self) -> np.ndarray:
        """1 sigma of each parameter in reported units."""
        out: np.ndarray = np.sqrt(np.clip(np.diag(self.covariance), 0.0, None)) * REPORT_SCALE
        return out

    def parameters(self) -> dict[str, dict[str, float]]:
        """{name: {"value": v, "sigma": s}} in reported units (the summary.json block)."""
        v, s = self.values(), self.sigmas()
        return {n: {"value": float(v[k]), "sigma": float(s[k])} for k, n in enumerate(PARAMETER_NAMES)}

    def covariance_at(self, md_m: float, config: CalibrationConfig) -> np.ndarray:
        """The covariance grown by the random walk from ``self.md_m`` to ``md_m``."""
        d = md_m - self.md_m
        if not math.isfinite(d) or d <= 0.0:
            return self.covariance
        out: np.ndarray = self.covariance + config.process_per_m() * d
        return out


def prior_state(config: CalibrationConfig) -> CalibrationState:
    """The state before any survey: the pure physics with broad sigmas."""
    return CalibrationState(config.prior_mean(), config.prior_covariance())


@dataclass(frozen=True)
class IntervalRegressors:
    """The depth-weighted regressors of one survey interval (1/m), and how they were found.

    ``weight_m`` is the md (or, when approximate, the share of the stamp interval in md)
    covered by samples; ``approximate`` when the samples had no bit depth and the interval
    between the survey stamps was used instead.
    """

    k_force_build: float
    k_weight: float
    k_force_right: float
    weight_m: float
    samples: int
    approximate: bool


def depth_weights(
    bit_depth_m: np.ndarray, md1_m: float, md2_m: float, floor_m: float = -math.inf
) -> np.ndarray:
    """The md each sample drilled inside [md1, md2] (m), vectorised.

    Sample i is in force while the bit makes new hole from the deepest depth reached up to
    it, D_i = max(floor, d_0..d_i), to D_{i+1}: reaming and pulling back drill nothing new.
    NaN depths count as no progress, and samples before the first known depth drilled
    nothing known. The last sample's span is open (not yet known): 0.
    """
    d = np.where(np.isfinite(bit_depth_m), bit_depth_m, -math.inf)
    deepest = np.maximum.accumulate(np.maximum(d, floor_m))
    if deepest.size == 0:
        return deepest
    lo = np.where(np.isfinite(deepest[:-1]), np.maximum(deepest[:-1], md1_m), math.inf)  # no depth yet: 0
    hi = np.minimum(deepest[1:], md2_m)
    w = np.clip(hi - lo, 0.0, None)
    return np.concatenate([w, np.zeros(1)])


def interval_regressors(
    bit_depth_m: np.ndarray,
    stamp_ns: np.ndarray,
    k_force_build: np.ndarray,
    k_weight: np.ndarray,
    k_force_right: np.ndarray,
    md1_m: float,
    md2_m: float,
    stamp1_ns: int,
    stamp2_ns: int,
    floor_m: float = -math.inf,
) -> IntervalRegressors | None:
    """Depth-weighted means of the regressors over the bit's interval [md1, md2].

    Falls back to the samples between the two survey stamps, weighted by the time each was in
    force, when the bit depths cover less than :data:`MIN_DEPTH_COVERAGE` of the interval
    (no bit depth); that result is flagged approximate. None when no sample is in either.
    """
    dmd = md2_m - md1_m
    w = depth_weights(bit_depth_m, md1_m, md2_m, floor_m)
    total = float(w.sum())
    approximate = False
    if total < MIN_DEPTH_COVERAGE * dmd:
        t = stamp_ns.astype(np.float64)
        lo = np.maximum(t[:-1], float(stamp1_ns))
        hi = np.minimum(t[1:], float(stamp2_ns))
        wt = np.clip(hi - lo, 0.0, None)
        w = np.concatenate([wt, np.zeros(1)]) if t.size else t
        total = float(w.sum())
        approximate = True
        if total <= 0.0:
            return None
        scale = dmd / total  # reported as md covered, assuming a steady rate of penetration
    else:
        scale = 1.0
    used = int(np.count_nonzero(w))
    return IntervalRegressors(
        k_force_build=float(np.dot(w, k_force_build) / total),
        k_weight=float(np.dot(w, k_weight) / total),
        k_force_right=float(np.dot(w, k_force_right) / total),
        weight_m=total * scale,
        samples=used,
        approximate=approximate,
    )


@dataclass(frozen=True)
class UpdateReport:
    """What one survey did to the filter. ``status``: "updated", "outlier", "skipped"."""

    md_from_m: float
    md_to_m: float
    status: str
    reason: str
    measured_build_per_m: float = math.nan
    measured_right_per_m: float = math.nan
    innovation_sigmas: tuple[float, float] = (math.nan, math.nan)
    approximate: bool = False


def measurement(prev: Station, new: Station, config: CalibrationConfig) -> tuple[np.ndarray, np.ndarray]:
    """z = (measured build, measured right curvature) (1/m) and their sigmas (1/m)."""
    dmd = new.md_m - prev.md_m
    b, r = interval_rates(
        prev.md_m,
        prev.inclination_rad,
        prev.azimuth_rad,
        new.md_m,
        new.inclination_rad,
        new.azimuth_rad,
        SMALL_INCLINATION_RAD,
    )
    sig = math.sqrt(2.0) / dmd
    return np.array([b, r]), np.array(
        [sig * config.inclination_sigma_rad, sig * config.cross_axial_sigma_rad]
    )


def design(reg: IntervalRegressors) -> np.ndarray:
    """H: the two observation rows over (g_Phi, g_w, b_b, b_r)."""
    return np.array([[reg.k_force_build, reg.k_weight, 1.0, 0.0], [reg.k_force_right, 0.0, 0.0, 1.0]])


def update(
    state: CalibrationState, new: Station, reg: IntervalRegressors | None, config: CalibrationConfig
) -> tuple[CalibrationState, UpdateReport]:
    """One survey: grow P by the random walk, then the gated, sequential Kalman update.

    The first station only anchors the filter. An interval shorter than
    :data:`MIN_INTERVAL_M`, or with no samples, is skipped and named in the report.
    """
    prev = state.last_station
    if prev is None:
        return (
            replace(state, last_station=new, md_m=new.md_m),
            UpdateReport(math.nan, new.md_m, "skipped", "first survey station: anchors the calibration"),
        )
    dmd = new.md_m - prev.md_m
    if dmd <= 0.0:  # a saved state meets an earlier station: another run of the well, or a replay
        return (
            replace(state, last_station=new, md_m=new.md_m, skipped=state.skipped + 1),
            UpdateReport(
                math.nan,
                new.md_m,
                "skipped",
                f"survey md {new.md_m:.1f} m is not beyond the state's last station {prev.md_m:.1f} m: "
                "the calibration is re-anchored here (parameters kept)",
            ),
        )
    if dmd < MIN_INTERVAL_M:
        return (
            replace(state, skipped=state.skipped + 1),
            UpdateReport(
                prev.md_m,
                new.md_m,
                "skipped",
                f"survey interval {dmd:.3g} m < {MIN_INTERVAL_M:g} m: no calibration update "
                "(the station is kept for the next interval)",
            ),
        )
    if reg is None:
        return (
            replace(state, last_station=new, skipped=state.skipped + 1),
            UpdateReport(
                prev.md_m,
                new.md_m,
                "skipped",
                f"no samples drilled between md {prev.md_m:.1f} and {new.md_m:.1f} m "
                "(neither by bit depth nor by stamps): no calibration update",
            ),
        )
    z, sig = measurement(prev, new, config)
    h = design(reg)
    x = state.mean.copy()
    p = state.covariance_at(new.md_m, config).copy()
    k_gate = config.gate_sigma
    nis = [math.nan, math.nan]
    rejected: list[str] = []
    reopened: list[str] = []
    streak = list(state.streak)
    prior_cov = config.prior_covariance()
    for j in range(2):
        hj = h[j]
        s = float(hj @ p @ hj) + sig[j] ** 2
        nu = float(z[j] - hj @ x)
        nis[j] = nu / math.sqrt(s)
        row = "build" if j == 0 else "right"
        if abs(nis[j]) > k_gate:
            if streak[j] + 1 < REOPEN_AFTER_OUTLIERS:
                streak[j] += 1
                rejected.append(f"{row} innovation {nis[j]:+.2f} sigma")
                continue
            # The same row gated out again: the behaviour changed (a formation, the assembly,
            # an unrecorded steering change). Re-open its bias to the prior sigma, then use it.
            b = 2 + j
            p[b, :] = 0.0
            p[:, b] = 0.0
            p[b, b] = prior_cov[b, b]
            s = float(hj @ p @ hj) + sig[j] ** 2
            reopened.append(
                f"{row} innovation {nis[j]:+.2f} sigma, gated out {streak[j] + 1} surveys in a row"
            )
        streak[j] = 0
        gain = p @ hj / s
        x = x + gain * nu
        ikh = np.eye(N_PARAMETERS) - np.outer(gain, hj)
        p = ikh @ p @ ikh.T + np.outer(gain, gain) * sig[j] ** 2
    history = (
        *state.history,
        (
            new.md_m,
            tuple(float(v) for v in x * REPORT_SCALE),
            tuple(float(v) for v in np.sqrt(np.clip(np.diag(p), 0.0, None)) * REPORT_SCALE),
        ),
    )
    outlier = bool(rejected)
    out = replace(
        state,
        mean=x,
        covariance=p,
        md_m=new.md_m,
        last_station=new,
        updates=state.updates + (0 if len(rejected) == 2 else 1),
        outliers=state.outliers + (1 if outlier else 0),
        approximate=state.approximate + (1 if reg.approximate else 0),
        history=history,
        streak=(streak[0], streak[1]),
    )
    reason = ""
    if outlier:
        reason = (
            f"survey at md {new.md_m:.1f} m: "
            + ", ".join(rejected)
            + f" beyond the {k_gate:g} sigma gate: outlier, not used"
        )
    elif reopened:
        reason = (
            f"survey at md {new.md_m:.1f} m: "
            + ", ".join(reopened)
            + ": taken as a change of behaviour, the bias re-opened to its prior sigma and updated"
        )
    elif reg.approximate:
        reason = (
            f"survey at md {new.md_m:.1f} m: no bit depth; the samples between the survey stamps "
            "were used (approximate update)"
        )
    return out, UpdateReport(
        prev.md_m,
        new.md_m,
        "outlier" if outlier else "updated",
        reason,
        float(z[0]),
        float(z[1]),
        (nis[0], nis[1]),
        reg.approximate,
    )


def calibrated_curvatures(
    x: np.ndarray, k_force_build: float, k_weight: float, k_force_right: float
) -> tuple[float, float]:
    """(Kb, Kr) of the calibrated model for one set of regressors (1/m)."""
    return (float(x[1] * k_weight + x[0] * k_force_build + x[2]), float(x[0] * k_force_right + x[3]))
