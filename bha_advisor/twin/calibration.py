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

Two estimators share the state and the observation (``CalibrationConfig.estimator``, adaptive by
default, as in the parameter table):

- ``fixed``: fixed process noise; each component is gated: an innovation beyond
  ``gate_sigma`` times its predicted sigma is an outlier and not used. The components are
  applied one after the other (R is diagonal), in the Joseph form.
- ``adaptive`` (docs/model.md §7, "the twin on a real well"): the biases are a local level
  whose process noise q_b is estimated online. A bank of filters, one per q_b on the log grid
  :data:`BIAS_NOISE_GRID_DEG_PER_30M_PER_SQRT_M`, each with its log-likelihood of every
  innovation so far: the grid maximum likelihood with the log-normal hyperprior
  (``bias_noise_prior_*``) picks q_hat, and that filter's mean and covariance are the state.
  (Running one filter per q from the first survey is exactly re-filtering all past
  innovations at that q.) The gains keep the fixed ``process_gain_per_sqrt_m``. The survey
  observes the *mean* of the curvature over the interval of length L while the parameters
  walk, both rows jointly: S = H (P + Q L/3) H^T + R, C = (P + Q L/2) H^T, K = C S^-1,
  x+ = x + K nu, P+ = P + Q L - K S K^T, with R = diag(sigma_t1^2 + sigma_t2^2,
  sigma_x1^2 + sigma_x2^2) / L^2. No innovation gate (blunders are the survey quality
  control's, :mod:`bha_advisor.twin.survey_qc`). The gravity gain is kept inside
  [:data:`GRAVITY_GAIN_MIN`, :data:`GRAVITY_GAIN_MAX`] (a projection of the mean along its
  covariance: the correlated build bias takes up the rest).

Pure numpy; every function takes arrays and returns new frozen states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from bha_advisor.errors import InvalidInputError
from bha_advisor.model.dimensional import StationaryModel
from bha_advisor.twin.calibration_names import N_PARAMETERS as N_PARAMETERS  # re-exported
from bha_advisor.twin.calibration_names import PARAMETER_NAMES as PARAMETER_NAMES  # re-exported
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M, RAD_PER_DEG
from bha_advisor.well.geometry import interval_rates

RATE_PER_CURVATURE = DEG_PER_RAD * DLS_COURSE_30M_M  # (deg/30 m) per (1/m)
# Reported value = internal value * scale: the gains are dimensionless, the biases 1/m inside.
REPORT_SCALE = np.array([1.0, 1.0, RATE_PER_CURVATURE, RATE_PER_CURVATURE])
MIN_INTERVAL_M = 1.0  # m: a survey interval shorter than this gives no update (named)
SMALL_INCLINATION_RAD = 5.0 * RAD_PER_DEG  # below: the right curvature from the dogleg split
REOPEN_AFTER_OUTLIERS = 2  # a row gated out this many surveys in a row re-opens its bias
MIN_DEPTH_COVERAGE = 0.5  # fraction of an interval the bit-depth samples must cover, else stamps
ESTIMATORS = ("fixed", "adaptive")
# The adaptive estimator's grid of bias process noise (deg/30 m per sqrt(m)): 0.005 to 1, 16 points.
BIAS_NOISE_GRID_DEG_PER_30M_PER_SQRT_M = tuple(float(v) for v in np.geomspace(0.005, 1.0, 16))
GRAVITY_GAIN_MIN = 0.0  # no assembly has a negative weight curvature (288 variants: 0.01-1.9x nominal)
GRAVITY_GAIN_MAX = 2.5
LOG_SCORE_CAP = 700.0  # |log-score difference| beyond this is a weight of 0 or 1 (exp overflows)
PSD_FLOOR = 0.0  # eigenvalues of an updated covariance are clipped at this (round-off only)
# The WOB (N) at which the model's curvature at full force scales the steering gain's prior (it
# falls by about 2x from 20 to 200 kN; the prior's sigma is its mean, so 2x is inside 1 sigma).
PRIOR_NOMINAL_WOB_N = 100e3
HORIZONTAL_RAD = 0.5 * math.pi  # the inclination the full-force curvature is taken at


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
    estimator: str = "adaptive"
    # The adaptive estimator's hyperprior on q_b: log-normal, centred here, sd in decades. The
    # centre was tuned on the Volve F-9 A 12 1/4 in section alone (tools/tune_estimator.py:
    # lowest published RMS of 0.03, 0.07, 0.14, 0.3) and tested unchanged on the 8 1/2 in.
    bias_noise_prior_deg_per_30m_per_sqrt_m: float = 0.3
    bias_noise_prior_decades: float = 0.5

    def __post_init__(self) -> None:
        if self.estimator not in ESTIMATORS:
            raise InvalidInputError("estimator", self.estimator, f"one of {', '.join(ESTIMATORS)}")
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
            "bias_noise_prior_deg_per_30m_per_sqrt_m",
            "bias_noise_prior_decades",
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

    def process_per_m(self, bias_deg_per_30m_per_sqrt_m: float | None = None) -> np.ndarray:
        """The random-walk covariance added per metre drilled (internal units), with the bias
        noise given (deg/30 m per sqrt(m); None: ``process_bias_deg_per_30m_per_sqrt_m``)."""
        g = self.process_gain_per_sqrt_m
        q = self.process_bias_deg_per_30m_per_sqrt_m if bias_deg_per_30m_per_sqrt_m is None \
            else bias_deg_per_30m_per_sqrt_m
        b = q / RATE_PER_CURVATURE
        return np.diag([g * g, g * g, b * b, b * b])

    def log_hyperprior(self, q_deg_per_30m_per_sqrt_m: np.ndarray) -> np.ndarray:
        """The log-normal hyperprior of the bias noise (log density in decades, up to a constant)."""
        z = (np.log10(q_deg_per_30m_per_sqrt_m) - math.log10(self.bias_noise_prior_deg_per_30m_per_sqrt_m)) \
            / self.bias_noise_prior_decades
        out: np.ndarray = -0.5 * z * z
        return out

    @property
    def inclination_sigma_rad(self) -> float:
        return self.survey_inclination_sigma_deg * RAD_PER_DEG

    @property
    def cross_axial_sigma_rad(self) -> float:
        return self.survey_azimuth_sigma_deg * RAD_PER_DEG


def full_force_curvature_per_m(model: StationaryModel) -> float:
    """The model's curvature at full force (``force_max_n``) for the assembly at
    :data:`PRIOR_NOMINAL_WOB_N`, horizontal (1/m): what a tool's rated curvature at 100 % is
    divided by for the steering gain it implies, and what a tool that drills the physics exactly
    (steering gain 1) is rated at."""
    p = model.predict(PRIOR_NOMINAL_WOB_N, 0.0, HORIZONTAL_RAD)
    return float(p.curvature_per_newton_force * model.force_max_n)


def rated_steering_prior(config: CalibrationConfig, rated_steering_gain: float) -> CalibrationConfig:
    """The configuration the adaptive estimator starts from: the steering gain's prior from the
    tool's rating, g_Phi ~ N(g0, g0^2), g0 = the rated curvature at full command over the model's
    at full force (``rated_steering_gain``). Unchanged for the fixed estimator, or when g0 is not
    a finite positive number (no rating to scale by)."""
    g0 = rated_steering_gain
    if config.estimator != "adaptive" or not (math.isfinite(g0) and g0 > 0.0):
        return config
    return replace(config, prior_steering_gain=g0, sigma_steering_gain=g0)


@dataclass(frozen=True)
class Station:
    """A survey station the filter has used: md (m), inclination, azimuth (rad), stamp (ns)."""

    md_m: float
    inclination_rad: float
    azimuth_rad: float
    stamp_ns: int


@dataclass(frozen=True)
class FilterBank:
    """The adaptive estimator's filters, one per bias process noise q (reported units).

    ``means`` (K, 4) and ``covariances`` (K, 4, 4) are internal units; ``log_likelihood`` the
    sum of each filter's innovation log densities; ``selected`` the filter the state is.
    """

    q_deg_per_30m_per_sqrt_m: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    log_likelihood: np.ndarray
    selected: int

    @property
    def q_hat_deg_per_30m_per_sqrt_m(self) -> float:
        return float(self.q_deg_per_30m_per_sqrt_m[self.selected])


@dataclass(frozen=True)
class CalibrationState:
    """The filter's state: mean and covariance (internal units), last station and counts.

    ``md_m`` is the md the covariance refers to (the last update, or the first station).
    ``bank`` is the adaptive estimator's (None for the fixed one). ``rejected`` counts the
    stations the survey quality control refused. ``average_log_score`` holds the forgotten
    log-likelihood sums of the twin and of constant rate that weight the published average.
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
    bank: FilterBank | None = None
    rejected: int = 0
    average_log_score: tuple[float, float] = (0.0, 0.0)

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

    def bias_noise_deg_per_30m_per_sqrt_m(self, config: CalibrationConfig) -> float:
        """The bias process noise in use: q_hat (adaptive) or the configured one (fixed)."""
        if self.bank is not None and config.estimator == "adaptive":
            return self.bank.q_hat_deg_per_30m_per_sqrt_m
        return config.process_bias_deg_per_30m_per_sqrt_m

    def process_per_m(self, config: CalibrationConfig) -> np.ndarray:
        """Q per metre drilled in use (internal units): with q_hat when adaptive."""
        return config.process_per_m(self.bias_noise_deg_per_30m_per_sqrt_m(config))

    def twin_weight(self) -> float:
        """The weight of the twin in the published average (constant rate has 1 minus it)."""
        a, b = self.average_log_score
        return 1.0 / (1.0 + math.exp(max(min(b - a, LOG_SCORE_CAP), -LOG_SCORE_CAP)))

    def covariance_at(self, md_m: float, config: CalibrationConfig) -> np.ndarray:
        """The covariance grown by the random walk from ``self.md_m`` to ``md_m``."""
        d = md_m - self.md_m
        if not math.isfinite(d) or d <= 0.0:
            return self.covariance
        out: np.ndarray = self.covariance + self.process_per_m(config) * d
        return out


def prior_state(config: CalibrationConfig) -> CalibrationState:
    """The state before any survey: the pure physics with broad sigmas."""
    mean, cov = config.prior_mean(), config.prior_covariance()
    if config.estimator == "fixed":
        return CalibrationState(mean, cov)
    return CalibrationState(mean, cov, bank=new_bank(mean, cov, config))


def new_bank(mean: np.ndarray, covariance: np.ndarray, config: CalibrationConfig) -> FilterBank:
    """A bank of filters at one mean and covariance, before any innovation (q_hat: the
    hyperprior's mode on the grid)."""
    q = np.array(BIAS_NOISE_GRID_DEG_PER_30M_PER_SQRT_M)
    k = q.size
    ll = np.zeros(k)
    return FilterBank(q, np.tile(mean, (k, 1)), np.tile(covariance, (k, 1, 1)), ll,
                      int(np.argmax(config.log_hyperprior(q))))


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
    (no bit depth); that result is flagged approximate. Samples without a prediction (a
    non-finite regressor) are left out. None when no predicted sample is in either.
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
    # A sample with no prediction (no WOB yet, out of the model's range) is no regressor.
    finite = np.isfinite(k_force_build) & np.isfinite(k_weight) & np.isfinite(k_force_right)
    if not finite.all():
        w = np.where(finite, w, 0.0)
        predicted = float(w.sum())
        if predicted <= 0.0:
            return None
        scale *= predicted / total
        total = predicted
        k_force_build, k_weight, k_force_right = (np.where(finite, k, 0.0)
                                                  for k in (k_force_build, k_weight, k_force_right))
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
    """What one survey did to the filter. ``status``: "updated", "outlier" (gated out),
    "skipped", or "rejected" (refused by the survey quality control before the filter)."""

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
    if config.estimator == "adaptive":
        return _update_adaptive(state, prev, new, reg, z, sig, h, config)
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


def interval_mean_update(
    x: np.ndarray, p: np.ndarray, q_per_m: np.ndarray, length_m: float, h: np.ndarray, z: np.ndarray,
    r: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """One interval-mean update, both rows jointly (docs/model.md §7).

    x, p: the state and covariance at the interval's start; the parameters walk by
    ``q_per_m`` per metre along ``length_m``; the survey measures the rows h applied to their
    mean over the interval, z, with noise covariance r. Returns (x+, P+ at the interval's end,
    the innovation, S, its log density).
    """
    s = h @ (p + q_per_m * (length_m / 3.0)) @ h.T + r
    c = (p + q_per_m * (length_m / 2.0)) @ h.T
    nu = z - h @ x
    s_inv = np.linalg.inv(s)
    gain = c @ s_inv
    x_new = x + gain @ nu
    p_new = p + q_per_m * length_m - gain @ s @ gain.T
    p_new = 0.5 * (p_new + p_new.T)
    w, v = np.linalg.eigh(p_new)
    if w.min() < PSD_FLOOR:
        p_new = (v * np.clip(w, PSD_FLOOR, None)) @ v.T
    sign, logdet = np.linalg.slogdet(s)
    ll = -0.5 * (float(nu @ s_inv @ nu) + logdet + nu.size * math.log(2.0 * math.pi)) if sign > 0 \
        else -math.inf
    return x_new, p_new, nu, s, ll


def clip_gravity_gain(x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, bool]:
    """x with g_w moved inside [GRAVITY_GAIN_MIN, GRAVITY_GAIN_MAX] along P's column of g_w
    (the other parameters follow by their correlation); and whether it was moved."""
    g = float(x[1])
    target = min(max(g, GRAVITY_GAIN_MIN), GRAVITY_GAIN_MAX)
    if target == g or not p[1, 1] > 0.0:
        return x, False
    out: np.ndarray = x + p[:, 1] * ((target - g) / p[1, 1])
    out[1] = target
    return out, True


def _update_adaptive(
    state: CalibrationState, prev: Station, new: Station, reg: IntervalRegressors, z: np.ndarray,
    sig: np.ndarray, h: np.ndarray, config: CalibrationConfig,
) -> tuple[CalibrationState, UpdateReport]:
    """The adaptive estimator's update: every filter of the bank, then q_hat by the grid MAP."""
    bank = state.bank if state.bank is not None else new_bank(state.mean, state.covariance, config)
    length = new.md_m - prev.md_m
    r = np.diag(sig * sig)  # sig = sqrt(sigma_1^2 + sigma_2^2) / L per row (measurement())
    grow = max(prev.md_m - state.md_m, 0.0) if math.isfinite(state.md_m) else 0.0
    k = bank.q_deg_per_30m_per_sqrt_m.size
    means = np.empty_like(bank.means)
    covs = np.empty_like(bank.covariances)
    ll = bank.log_likelihood.copy()
    nis = (math.nan, math.nan)
    clipped = False
    for j in range(k):
        q = config.process_per_m(float(bank.q_deg_per_30m_per_sqrt_m[j]))
        p0 = bank.covariances[j] + q * grow
        x1, p1, nu, s, lj = interval_mean_update(bank.means[j], p0, q, length, h, z, r)
        x1, moved = clip_gravity_gain(x1, p1)
        means[j], covs[j] = x1, p1
        ll[j] += lj if math.isfinite(lj) else -LOG_SCORE_CAP
        if j == bank.selected:
            nis = (float(nu[0] / math.sqrt(s[0, 0])), float(nu[1] / math.sqrt(s[1, 1])))
            clipped = moved
    sel = int(np.argmax(ll + config.log_hyperprior(bank.q_deg_per_30m_per_sqrt_m)))
    new_bank_ = FilterBank(bank.q_deg_per_30m_per_sqrt_m, means, covs, ll, sel)
    x, p = means[sel], covs[sel]
    history = (
        *state.history,
        (new.md_m, tuple(float(v) for v in x * REPORT_SCALE),
         tuple(float(v) for v in np.sqrt(np.clip(np.diag(p), 0.0, None)) * REPORT_SCALE)),
    )
    out = replace(state, mean=x, covariance=p, md_m=new.md_m, last_station=new, updates=state.updates + 1,
                  approximate=state.approximate + (1 if reg.approximate else 0), history=history,
                  bank=new_bank_)
    reasons = []
    if clipped:
        reasons.append(f"survey at md {new.md_m:.1f} m: the gravity gain was held inside "
                       f"[{GRAVITY_GAIN_MIN:g}, {GRAVITY_GAIN_MAX:g}] (the build bias took up the rest)")
    if reg.approximate:
        reasons.append(f"survey at md {new.md_m:.1f} m: no bit depth; the samples between the survey stamps "
                       "were used (approximate update)")
    return out, UpdateReport(prev.md_m, new.md_m, "updated", "; ".join(reasons), float(z[0]), float(z[1]),
                             nis, reg.approximate)


def calibrated_curvatures(
    x: np.ndarray, k_force_build: float, k_weight: float, k_force_right: float
) -> tuple[float, float]:
    """(Kb, Kr) of the calibrated model for one set of regressors (1/m)."""
    return (float(x[1] * k_weight + x[0] * k_force_build + x[2]), float(x[0] * k_force_right + x[3]))
