"""The pure advisory logic (no rclpy): latest inputs with their stamps, in; Advisory, out.

Time comes only from the message stamps, never from the wall clock, so that a replay gives
the same advisories as the live run: "now" is the newest stamp accepted on any input, and
an input is stale when its own stamp is older than "now" by more than its limit.

Bad samples (non-finite, out of range, out of order, survey md going backwards) are
rejected: the last good value of that input stays in use, and every advisory carries
FLAG_INPUT_REJECTED with a reason naming the field and the value until a good sample of
that input arrives.

The value rules are :mod:`bha_advisor.twin.limits` (one home: the WITS bridge applies them
too). Implausible depths are bad samples: a bit depth or a survey md beyond
:data:`~bha_advisor.twin.limits.MAX_MD_M`, or further ahead of its reference than the bit
can drill in the time since (the deepest accepted bit depth and the stamp of the last WOB
sample that had one; the last accepted survey station), at the maximum plausible ROP plus a
slack. A rejected depth never becomes the reference, so one poisoned sample costs one
rejection, not the rest of the well. After :data:`DEPTH_RESYNC_AFTER` consecutive depth
rejections of one input (a plausible but wrong first reference), its depth is taken as the
new reference, said in that advisory's reasons.

Chord inclination theta_m: without projection it is the latest survey inclination. With
``project_survey_to_bit``, the hole is taken as the predicted circular arc ahead of the
survey station: theta(s) = theta_survey + K (s - md_survey). The BHA chord spans the last
ell metres behind the bit, so its inclination is that of the arc's midpoint,
theta_m = theta_survey + K (d - ell/2), with d the survey-to-bit distance (the bit depth of
the latest WOB sample minus the survey md when the bit depth is known, else
``sensor_to_bit_m``). K depends on theta_m, so the prediction runs twice: first at the
survey inclination, then at the projected theta_m (K is O(1e-4)/m, one step is enough).
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any, Generic, NamedTuple, TypeVar

import numpy as np

from bha_advisor.errors import InvalidInputError, SingularModelError
from bha_advisor.model import stationary as ops
from bha_advisor.model.dimensional import Prediction, StationaryModel, SteeringAdvice, tendency_of
from bha_advisor.model.rss_command import SteeringSetting, steering_setting
from bha_advisor.model.validity import ValidityFlag
from bha_advisor.twin.alarms import AdvisoryFlag as AdvisoryFlag  # re-exported: the advisory's flags
from bha_advisor.twin.alarms import AlarmHold, Excess, held_reasons, point_excess, status_of
from bha_advisor.twin.alarms import Status as Status
from bha_advisor.twin.assimilation import Projection, SurveyAssimilator, TwinConfig
from bha_advisor.twin.calibration import CalibrationState, Station
from bha_advisor.twin.limits import (
    DEPTH_JUMP_SLACK_M,
    IMPLAUSIBLE_DEPTH,
    MAX_PLAUSIBLE_ROP_M_PER_H,
    max_drilled_m,
    steering_problem,
    survey_problem,
    wob_problem,
)
from bha_advisor.twin.plan_target import PlanFields, PlanFrame, plan_fields_at, plan_frame
from bha_advisor.twin.projection import NAN_STATION, ProjectedStation, Row, quad
from bha_advisor.twin.response import ResponseMonitor
from bha_advisor.twin.samples_continuous import ContinuousInclinationSample
from bha_advisor.twin.settings import AdvisorSettings
from bha_advisor.units import (
    DEG_PER_RAD,
    DLS_COURSE_30M_M,
    DLS_COURSE_100FT_M,
    NS_PER_S,
)
from bha_advisor.well.geometry import MIN_SIN_INCLINATION, wrap_angle

RATE_SAMPLES = 33  # latest stamps kept per input for its rate
RATE_WINDOW_NS = NS_PER_S  # ns: only stamps this close to the newest count for the rate
RATE_MIN_INTERVALS = 5  # intervals needed within the window before a rate is estimated
INT32_MAX = 2**31 - 1  # builtin_interfaces/Time.sec is an int32
STAMP_MIN_NS = 0  # negative stamps are rejected separately, with their own reason
STAMP_MAX_NS = INT32_MAX * NS_PER_S + NS_PER_S - 1  # the last representable Time
SIN_EXACT_SPLIT = 1e-6  # sin(theta_m) above which Kw/sin(theta) gives the gravity coefficient directly
MIN_TARGET_DISTANCE_M = 1.0  # m: an attitude target closer than this ahead of the bit is not steered to
DEPTH_RESYNC_AFTER = 10  # consecutive depth rejections of one input after which its depth is the reference


# -- the evaluation: one code for one advisory (floats) and for a column of them (arrays) ----------

TO30 = DEG_PER_RAD * DLS_COURSE_30M_M  # rad/m to deg/30 m


def force_components(force_n: Any, toolface_rad: Any) -> tuple[Any, Any]:
    """(build, right) components of the steering force; a NaN toolface is all build."""
    if ops.is_array(toolface_rad):
        planar = np.isnan(toolface_rad)
        return (np.where(planar, force_n, force_n * np.cos(toolface_rad)),
                np.where(planar, 0.0, force_n * np.sin(toolface_rad)))
    if math.isnan(toolface_rad):
        return force_n, 0.0
    return force_n * math.cos(toolface_rad), force_n * math.sin(toolface_rad)


def chord_inclination(model: StationaryModel, settings: AdvisorSettings, survey_md_m: Any,
                      survey_inclination_rad: Any, bit_depth_m: Any, curvature_per_m: Any) -> Any:
    """The BHA chord's inclination on the arc of ``curvature_per_m`` ahead of the survey."""
    ahead = ops.isfinite(bit_depth_m) & (bit_depth_m >= survey_md_m)
    dist = ops.where(ahead, bit_depth_m - survey_md_m, settings.sensor_to_bit_m)
    return ops.clip(survey_inclination_rad + curvature_per_m * (dist - 0.5 * model.length_m), 0.0, math.pi)


def calibrated_curvature(x: tuple[float, ...], curvature_per_m: Any, curvature_per_newton_force: Any,
                         force_b: Any) -> Any:
    """The calibrated build curvature (1/m): exactly the physics' at the prior."""
    g_f, g_w, b_b = x[0], x[1], x[2]
    k_fb = curvature_per_newton_force * force_b
    return curvature_per_m + (g_w - 1.0) * (curvature_per_m - k_fb) + (g_f - 1.0) * k_fb + b_b


def weight_terms(model: StationaryModel, wob_n: Any, k_w: Any, theta_m: Any) -> tuple[Any, Any]:
    """(kw0, ks): the weight curvature Kw = kw0 + ks sin(theta) split at theta_m."""
    kw0: Any = 0.0
    if model.gamma0 != 0.0 or model.gamma2 != 0.0:
        kw0 = model.solve_point(wob_n, 0.0, 0.0).curvature_per_m
    sin_t = ops.sin(theta_m)
    if not ops.is_array(sin_t):
        if sin_t > SIN_EXACT_SPLIT:
            return kw0, (k_w - kw0) / sin_t
        return kw0, model.solve_point(wob_n, 0.0, 1.0).curvature_per_m - kw0
    with np.errstate(divide="ignore", invalid="ignore"):
        exact = (k_w - kw0) / sin_t
    near = sin_t <= SIN_EXACT_SPLIT
    if not near.any():
        return kw0, exact
    return kw0, np.where(near, model.solve_point(wob_n, 0.0, 1.0).curvature_per_m - kw0, exact)


def calibrated_prediction(model: StationaryModel, p: Prediction, k_b: float, g_f: float) -> Prediction:
    """The prediction with the calibrated build curvature (exactly p at the prior)."""
    if k_b == p.curvature_per_m and g_f == 1.0:
        return p
    rate30 = k_b * DEG_PER_RAD * DLS_COURSE_30M_M
    rate100 = k_b * DEG_PER_RAD * DLS_COURSE_100FT_M
    # A field-for-field copy with the calibrated values: dataclasses.replace costs 10 us here.
    out: Prediction = object.__new__(Prediction)
    out.__dict__.update(p.__dict__)
    out.__dict__.update(curvature_per_m=k_b, build_rate_deg_per_30m=rate30,
                        build_rate_deg_per_100ft=rate100,
                        dls_deg_per_30m=abs(rate30), dls_deg_per_100ft=abs(rate100),
                        tendency=tendency_of(rate30, model.hold_band_deg_per_30m),
                        curvature_per_newton_force=g_f * p.curvature_per_newton_force)
    return out


def _wrap_angle(d: Any) -> Any:
    """:func:`bha_advisor.well.geometry.wrap_angle` for floats or arrays."""
    if not ops.is_array(d):
        return wrap_angle(d)
    r = np.fmod(d + math.pi, 2.0 * math.pi)
    return np.where(r <= 0.0, r + 2.0 * math.pi, r) - math.pi


class TwinFields(NamedTuple):
    """The twin's part of advisories (floats or arrays): what :func:`twin_fields` gives."""

    build_rate_sigma_deg_per_30m: Any
    right_rate_deg_per_30m: Any
    turn_rate_deg_per_30m: Any
    total_dls_deg_per_30m: Any
    effective_toolface_rad: Any
    target_build_rate_deg_per_30m: Any
    target_turn_rate_deg_per_30m: Any
    recommended_force_magnitude_n: Any
    recommended_toolface_rad: Any
    clamped: Any
    achieved_build_rate_deg_per_30m: Any
    achieved_right_rate_deg_per_30m: Any
    no_target: Any  # the attitude target is not ahead of the bit (a reason)
    beyond_actuator: Any  # clamped with a right component (a reason)
    tool: SteeringSetting  # the point-the-bit tool's ratio and toolface for the same target
    on_plan: Any  # the target is the arc back to the plan


def twin_fields(st: AdvisorSettings, force_max_n: float, x: tuple[float, ...], p: list[list[float]],
                q: list[float], state_md_m: float, k_b: Any, k_f: Any, force_b: Any, force_r: Any, k_w: Any,
                theta_m: Any, bit_md_m: Any, proj_md_m: Any, proj_inclination_rad: Any,
                proj_azimuth_rad: Any, plan_per_m: tuple[Any, Any] | None = None) -> TwinFields:
    """Calibrated right rate and sigma, the target and the 3D inverse (docs/model.md §7-8).

    ``k_b`` is the calibrated build curvature, ``k_f``/``k_w`` the physics' dK/dF and weight
    curvature, ``bit_md_m`` the bit depth in use, ``proj_*`` the projected station at the bit.
    ``plan_per_m`` is the arc back to the plan (build, right curvature, 1/m): the target where
    it is finite. The tool's setting is the ratio and toolface that add, to the twin's own
    curvature at zero command (build k_b - g_f k_f F_b, right b_r), what reaches the target.
    """
    g_f, b_r = x[0], x[3]
    k_r = g_f * k_f * force_r + b_r
    extra = ops.maximum(bit_md_m - state_md_m, 0.0) if math.isfinite(state_md_m) else 0.0
    var_b = quad(p, q, (k_f * force_b, k_w, 1.0, 0.0), extra)
    theta_bit = ops.where(ops.isfinite(proj_inclination_rad), proj_inclination_rad, theta_m)
    sin_bit = ops.sin(theta_bit)
    steep = sin_bit > MIN_SIN_INCLINATION
    turn = ops.where(steep, ops.divide(k_r, sin_bit, NAN) * TO30, NAN)
    no_target: Any = False
    if st.target_mode == "attitude":
        known = ops.isfinite(proj_md_m)
        remaining = st.target_md_m - ops.where(known, proj_md_m, bit_md_m)
        no_target = ops.logical_not(known) | (remaining < MIN_TARGET_DISTANCE_M)
        far = ops.where(no_target, 1.0, remaining)
        kb_t = ops.where(no_target, 0.0, (st.target_inclination_rad - proj_inclination_rad) / far)
        mean = 0.5 * (st.target_inclination_rad + proj_inclination_rad)
        kr_t = ops.where(no_target, 0.0,
                         ops.sin(mean) * _wrap_angle(st.target_azimuth_rad - proj_azimuth_rad) / far)
        target_build = kb_t * TO30
        target_turn = kr_t / ops.maximum(sin_bit, MIN_SIN_INCLINATION) * TO30
    else:
        target_build = st.target_build_rate_deg_per_30m
        target_turn = st.target_turn_rate_deg_per_30m
        kb_t = target_build / TO30
        kr_t = target_turn / TO30 * sin_bit
    on_plan: Any = False
    if plan_per_m is not None:
        on_plan = ops.isfinite(plan_per_m[0]) & ops.isfinite(plan_per_m[1])
        kb_t = ops.where(on_plan, plan_per_m[0], kb_t)
        kr_t = ops.where(on_plan, plan_per_m[1], kr_t)
        target_build = ops.where(on_plan, plan_per_m[0] * TO30, target_build)
        target_turn = ops.where(on_plan, plan_per_m[1] / ops.maximum(sin_bit, MIN_SIN_INCLINATION) * TO30,
                                target_turn)
        no_target = ops.where(on_plan, False, no_target)
    # The 3D inverse with the calibrated model: Phi_b, Phi_r, clamped on the magnitude.
    k_fc = g_f * k_f
    k_wc = k_b - k_fc * force_b
    f_b = ops.divide(kb_t - k_wc, k_fc, math.inf)
    f_r = ops.divide(kr_t - b_r, k_fc, math.inf)
    mag = ops.hypot(f_b, f_r)
    clamped = ops.logical_not(mag <= force_max_n)
    scale = clamped & ops.isfinite(mag)
    shrink = force_max_n / ops.where(scale, mag, 1.0)
    f_b, f_r = (ops.where(scale, f_b * shrink, ops.where(clamped, force_max_n, f_b)),
                ops.where(scale, f_r * shrink, ops.where(clamped, 0.0, f_r)))
    tool = steering_setting(kb_t, kr_t, k_wc, b_r, st.twin.rated_curvature_per_m)
    return TwinFields(
        ops.sqrt(ops.maximum(var_b, 0.0)) * TO30, k_r * TO30, turn, ops.hypot(k_b, k_r) * TO30,
        ops.atan2(k_r, k_b), target_build, target_turn, ops.hypot(f_b, f_r), tool.toolface_rad, clamped,
        (k_wc + k_fc * f_b) * TO30, (b_r + k_fc * f_r) * TO30, no_target, clamped & (f_r != 0.0), tool,
        on_plan)


def beyond_actuator_reason(tw: TwinFields, force_max_n: float) -> str:
    """Why the 3D inverse clamped its force (the fields of one advisory, floats)."""
    return REASONS["beyond_actuator"].format(
        build=tw.target_build_rate_deg_per_30m, turn=tw.target_turn_rate_deg_per_30m, fmax=force_max_n,
        ach_b=tw.achieved_build_rate_deg_per_30m, ach_r=tw.achieved_right_rate_deg_per_30m,
        toolface_deg=math.degrees(tw.recommended_toolface_rad))


def planar_setting(st: AdvisorSettings, curvature_per_m: Any, curvature_per_newton_force: Any, force_b: Any,
                   target_build_rate_deg_per_30m: Any) -> SteeringSetting:
    """The tool's setting without the twin: the target build rate from the physics' own curvature
    at zero command (k - dK/dF F_b), no right component."""
    own = curvature_per_m - curvature_per_newton_force * force_b
    return steering_setting(target_build_rate_deg_per_30m / TO30, 0.0 * own, own, 0.0 * own,
                            st.twin.rated_curvature_per_m)


def target_source(st: AdvisorSettings, on_plan: bool) -> str:
    """What the advice steers to: "plan", else "attitude" (twin on, attitude mode) or "build_rate"."""
    if on_plan:
        return "plan"
    return "attitude" if st.target_mode == "attitude" and st.calibration_mode == "online" else "build_rate"


def off_plan_reason(plan: PlanFields, md_m: float, limit_sigma: float) -> str:
    """Why FLAG_OFF_PLAN is raised (one advisory's plan fields, floats)."""
    return REASONS["off_plan"].format(md=md_m, dist=math.hypot(plan.high_m, plan.right_m),
                                      high=abs(plan.high_m), hl="high" if plan.high_m >= 0.0 else "low",
                                      right=abs(plan.right_m), rl="right" if plan.right_m >= 0.0 else "left",
                                      sigma=plan.sigma, limit=limit_sigma)


class TwinSteer(NamedTuple):
    """The twin's steering part of one advisory: the tool's setting, the target's source, the
    plan's part (None: no plan) and the flags they raise."""

    tool: SteeringSetting
    source: str
    plan: PlanFields | None
    flags: AdvisoryFlag


@dataclass(frozen=True, slots=True)
class WobSample:
    """Weight on bit (N) at a stamp (ns); bit depth (m) NaN when unknown."""

    stamp_ns: int
    wob_n: float
    bit_depth_m: float = math.nan
    stamp_problem: str = ""  # set by the conversion: a header stamp out of range (rejected)


@dataclass(frozen=True, slots=True)
class SteeringSample:
    """Signed RSS actuator force (N, > 0 builds) at a stamp (ns); toolface NaN if absent."""

    stamp_ns: int
    force_n: float
    toolface_rad: float = math.nan
    stamp_problem: str = ""  # set by the conversion: a header stamp out of range (rejected)


@dataclass(frozen=True, slots=True)
class SurveySample:
    """One survey station: md (m), inclination and azimuth (rad), at a stamp (ns)."""

    stamp_ns: int
    md_m: float
    inclination_rad: float
    azimuth_rad: float
    stamp_problem: str = ""  # set by the conversion: a header stamp out of range (rejected)


NAN = math.nan
S = TypeVar("S", WobSample, SteeringSample, SurveySample)


@dataclass(frozen=True, slots=True)
class InputsUsed:
    """The inputs an advisory was computed from, with stamps (ns) and ages (s).

    Ages are relative to the newest stamp accepted on any input; None for an input never
    received.
    """

    wob: WobSample | None
    steering: SteeringSample | None
    survey: SurveySample | None
    wob_age_s: float = NAN
    force_age_s: float = NAN
    survey_age_s: float = NAN


@dataclass(frozen=True, slots=True)
class TwinView:
    """What the twin adds to an advisory (docs/model.md §7-8). Rates in deg/30 m, angles in rad.

    ``build_rate_sigma_deg_per_30m`` is the 1 sigma of the calibrated build rate; the
    right rate is the right curvature (> 0 turns right), the turn rate d(azimuth)/ds (NaN
    near the vertical). ``parameters``/``sigmas`` are in the order of
    :data:`bha_advisor.twin.calibration.PARAMETER_NAMES`, reported units. The recommendation
    is the force magnitude and toolface that reach the target build and right rates with the
    calibrated model, clamped to the actuator limit.
    """

    calibration_mode: str
    physics_build_rate_deg_per_30m: float
    build_rate_sigma_deg_per_30m: float
    right_rate_deg_per_30m: float
    turn_rate_deg_per_30m: float
    total_dls_deg_per_30m: float
    effective_toolface_rad: float
    bit: ProjectedStation
    ahead: ProjectedStation
    parameters: tuple[float, ...]
    sigmas: tuple[float, ...]
    updates: int
    outliers: int
    target_build_rate_deg_per_30m: float
    target_turn_rate_deg_per_30m: float
    recommended_force_magnitude_n: float
    recommended_toolface_rad: float
    recommended_clamped: bool
    achieved_build_rate_deg_per_30m: float
    achieved_right_rate_deg_per_30m: float
    tvd_datum: str = ""  # what bit.tvd_m and ahead.tvd_m are measured from (AdvisorSettings.tvd_datum)
    published_twin_weight: float = NAN  # the twin's weight in the published average (constant rate: 1 - it)
    bias_noise_deg_per_30m_per_sqrt_m: float = NAN  # q_hat (NaN with the fixed estimator)
    # the continuous reading that closed the last interval assimilated, and the updates so far
    continuous_md_m: float = NAN
    continuous_inclination_rad: float = NAN
    continuous_azimuth_rad: float = NAN
    continuous_updates: int = 0


@dataclass(frozen=True)
class Advisory:
    """One advisory: status, flags and reasons, the prediction and the steering advice.

    ``prediction`` and ``steering`` are None when NO_PREDICTION is set (WOB or survey never
    received). ``measured_build_rate_deg_per_30m`` is the build rate between the last two
    survey stations, ``predicted_build_rate_at_survey_deg_per_30m`` the predicted one in
    force when the newest station arrived (NaN until known): their difference is the drift.
    """

    stamp_ns: int
    status: Status
    flags: AdvisoryFlag
    reasons: tuple[str, ...]
    formulation: str
    upper: str
    target_build_rate_deg_per_30m: float
    actuator_force_max_n: float
    inputs: InputsUsed
    prediction: Prediction | None = None
    steering: SteeringAdvice | None = None
    chord_inclination_rad: float = NAN
    measured_build_rate_deg_per_30m: float = NAN
    predicted_build_rate_at_survey_deg_per_30m: float = NAN
    physics: Prediction | None = None
    twin: TwinView | None = None
    # The point-the-bit tool's setting for the target (rated curvature tool_rated_dls_deg_per_30m),
    # what the target is ("plan", "build_rate", "attitude"), and the plan's part (None: no plan).
    tool: SteeringSetting | None = None
    tool_rated_dls_deg_per_30m: float = NAN
    target_source: str = ""
    plan: PlanFields | None = None

    # What the twin adds, under the names the views and the message use (NaN when off).
    @property
    def calibrated_build_rate_deg_per_30m(self) -> float:
        return self.prediction.build_rate_deg_per_30m if self.twin and self.prediction else NAN

    @property
    def calibrated_build_rate_sigma_deg_per_30m(self) -> float:
        return self.twin.build_rate_sigma_deg_per_30m if self.twin else NAN

    @property
    def physics_build_rate_deg_per_30m(self) -> float:
        return self.physics.build_rate_deg_per_30m if self.physics else NAN

    @property
    def target_turn_rate_deg_per_30m(self) -> float:
        return self.twin.target_turn_rate_deg_per_30m if self.twin else NAN

    @property
    def projected_inclination_at_bit_rad(self) -> float:
        return self.twin.bit.inclination_rad if self.twin else NAN

    @property
    def projected_inclination_at_bit_sigma_rad(self) -> float:
        return self.twin.bit.inclination_sigma_rad if self.twin else NAN

    def content_key(self) -> tuple[object, ...]:
        """What a consumer acts on: flags, reasons, prediction, advice and input values.

        Stamps and ages are left out, so a new input with the same effect is not a change.
        """
        i = self.inputs
        return (self.flags, self.reasons, self.formulation, self.upper, self.target_build_rate_deg_per_30m,
                self.prediction, self.steering, self.chord_inclination_rad,
                self.measured_build_rate_deg_per_30m, self.twin,
                i.wob.wob_n if i.wob else None, i.steering.force_n if i.steering else None,
                (i.survey.md_m, i.survey.inclination_rad, i.survey.azimuth_rad) if i.survey else None)


def _fmt(value: float) -> str:
    return f"{value:.6g}"


class _RateTracker:
    """Input rate from the median stamp interval of the last samples within one second.

    The median is robust to the gaps a bounded queue leaves when it drops samples under a
    burst: runs of consecutive samples still show their true spacing. Samples older than
    RATE_WINDOW_NS before the newest do not count, so the rate falls back as soon as the
    burst is over. Identical stamps give an infinite rate.

    The stamps held are in order (an older stamp is rejected before it gets here). The median
    is only computed when it may be below the interval of ``max_rate_hz``: ``short`` counts the
    intervals held that are that short (or nearly); while no more than half of the fewest
    intervals a rate is estimated from are short, the median is longer, and the rate within
    the limit.
    """

    __slots__ = ("_fresh", "_rate", "short", "short_ns", "stamps")

    def __init__(self, max_rate_hz: float) -> None:
        self.stamps: deque[int] = deque(maxlen=RATE_SAMPLES)
        self.short = 0
        self.short_ns = math.ceil(NS_PER_S / max_rate_hz) + 1 if max_rate_hz > 0.0 else INT32_MAX * NS_PER_S
        self._rate = 0.0
        self._fresh = True

    def retune(self, max_rate_hz: float) -> None:
        """Count the short intervals again for a new limit (the stamps are kept)."""
        fresh = _RateTracker(max_rate_hz)
        for t in self.stamps:
            fresh.add(t)
        self.short, self.short_ns, self._fresh = fresh.short, fresh.short_ns, False

    def add(self, stamp_ns: int) -> None:
        st = self.stamps
        if st:
            if len(st) == RATE_SAMPLES and st[1] - st[0] <= self.short_ns:
                self.short -= 1  # the oldest interval leaves with the oldest stamp
            if stamp_ns - st[-1] <= self.short_ns:
                self.short += 1
        st.append(stamp_ns)
        self._fresh = False

    def high(self, max_rate_hz: float) -> bool:
        """Whether the rate exceeds ``max_rate_hz`` (the limit the tracker was made for)."""
        if 2 * self.short <= RATE_MIN_INTERVALS + 1:
            return False
        return self.rate_hz() > max_rate_hz

    def rate_hz(self) -> float:
        """The rate as of the newest stamp held (Hz; 0 until enough recent stamps)."""
        if self._fresh:
            return self._rate
        self._fresh = True
        stamp_ns = self.stamps[-1]
        recent = [t for t in self.stamps if stamp_ns - t <= RATE_WINDOW_NS]
        if len(recent) <= RATE_MIN_INTERVALS:
            self._rate = 0.0
        else:
            intervals = sorted(b - a for a, b in itertools.pairwise(recent))
            mid = intervals[len(intervals) // 2]
            self._rate = math.inf if mid <= 0 else NS_PER_S / mid
        return self._rate


@dataclass
class _Input(Generic[S]):
    """The state of one input: last accepted sample, rejection and rate."""

    name: str
    sample: S | None = None
    rejection: str = ""
    rejection_flag: AdvisoryFlag = AdvisoryFlag.NONE
    rate: _RateTracker = field(default_factory=lambda: _RateTracker(0.0))
    received: int = 0
    rejected: int = 0
    stamp_rejections: int = 0  # consecutive rejections for the stamp (order or lead)
    resyncs: int = 0
    resync_note: str = ""  # why "now" was resynchronised on this input (shown while recent)
    resync_at_ns: int = 0
    depth_rejections: int = 0  # consecutive rejections for an implausible depth (jump or backwards)
    depth_note: str = ""  # why this sample's depth became the reference (shown in the next advisory)


# The advisory's own reason texts, formatted where they are raised (the model's are
# bha_advisor.model.dimensional.POINT_CHECKS).
REASONS = {
    "missing": "{name} never received{extra}",
    "stale": "{name} stale: stamp {age:.3f} s older than the newest input (limit {limit:g} s)",
    "rate": "{name} input rate {rate:.0f} Hz (by stamps) exceeds {limit:.0f} Hz",
    "no_target": ("target md_m={target:.6g} is not ahead of the bit (md {md:.6g} m): no attitude target, "
                  "holding the current direction"),
    "off_plan": ("projected bit {dist:.2f} m off the plan at md {md:.1f} m ({high:.2f} m {hl}, {right:.2f} m "
                 "{rl}): {sigma:.2f} sigma of its position, beyond advisor.off_plan_sigma = {limit:g}"),
    "beyond_actuator": ("target build {build:+.4g}, turn {turn:+.4g} deg/30 m beyond the actuator at "
                        "{fmax:.6g} N: closest achievable build {ach_b:+.4g}, right {ach_r:+.4g} deg/30 m "
                        "at toolface {toolface_deg:.1f} deg"),
}
MISSING_EXTRA = {"steering": ", 0 N assumed"}  # else ": no prediction"


@dataclass(frozen=True, slots=True)
class InputNote:
    """What an input's state adds to every advisory until it changes (see :func:`input_reasons`).

    ``state`` is the rejection (or the note of a new depth reference) with its flag, ``resync``
    the note of the last resynchronisation and its stamp, ``rate`` the high-rate reason.
    """

    name: str
    state_flag: AdvisoryFlag
    state: str
    resync: str
    resync_at_ns: int
    rate: str


def input_note(inp: _Input[Any], max_rate_hz: float) -> InputNote:
    """The note of one input's present state."""
    if inp.rejection:
        flag, text = inp.rejection_flag, inp.rejection
    elif inp.depth_note:  # the advisory after a run of rejected depths
        flag, text = AdvisoryFlag.INPUT_REJECTED, inp.depth_note
    else:
        flag, text = AdvisoryFlag.NONE, ""
    rate = ""
    if inp.rate.high(max_rate_hz):
        rate = REASONS["rate"].format(name=inp.name, rate=inp.rate.rate_hz(), limit=max_rate_hz)
    return InputNote(inp.name, flag, text, inp.resync_note, inp.resync_at_ns, rate)


def input_reasons(note: InputNote, resync_recent: bool, missing: bool, age_s: float,
                  limit_s: float) -> tuple[AdvisoryFlag, list[str]]:
    """The flags and reasons one input adds to an advisory, in their order.

    ``resync_recent``: the input's sample is within its staleness limit of its last
    resynchronisation (by its own stamps); ``missing``: never received; ``age_s``: the age
    of its sample (stale beyond ``limit_s``).
    """
    flags = note.state_flag
    out = [note.state] if note.state else []
    if resync_recent:
        flags |= AdvisoryFlag.STAMP_OUT_OF_ORDER  # a WARN while the resync is recent
        out.append(note.resync)
    if note.rate:
        flags |= AdvisoryFlag.INPUT_RATE_HIGH
        out.append(note.rate)
    return flags | missing_or_stale(note.name, missing, age_s, limit_s, out), out


def missing_or_stale(name: str, missing: bool, age_s: float, limit_s: float, out: list[str]) -> AdvisoryFlag:
    """The flag of an input never received or stale (NONE: neither); its reason appended to ``out``."""
    if missing:
        out.append(REASONS["missing"].format(name=name, extra=MISSING_EXTRA.get(name, ": no prediction")))
        return AdvisoryFlag.INPUT_MISSING
    if age_s > limit_s:
        out.append(REASONS["stale"].format(name=name, age=age_s, limit=limit_s))
        return AdvisoryFlag.INPUT_STALE
    return AdvisoryFlag.NONE


class Advisor:
    """Keeps the latest inputs and turns them into advisories (pure, deterministic).

    Args:
        model: The compiled stationary model of the assembly and bit.
        settings: Target, projection, staleness and rate limits.
    """

    def __init__(self, model: StationaryModel, settings: AdvisorSettings,
                 calibration: CalibrationState | None = None) -> None:
        self.model = model
        self.settings = settings
        self.twin = SurveyAssimilator(self._twin_config(model, settings), calibration)
        self.response = ResponseMonitor(model, self._rated_curvature(settings))
        hz = settings.max_input_rate_hz
        self._wob: _Input[WobSample] = _Input("wob", rate=_RateTracker(hz))
        self._steer: _Input[SteeringSample] = _Input("steering", rate=_RateTracker(hz))
        self._survey: _Input[SurveySample] = _Input("survey", rate=_RateTracker(hz))
        self._prev_survey: SurveySample | None = None
        self._hole_m = -math.inf  # the deepest accepted bit depth (m)
        self._hole_stamp_ns = 0  # the stamp of the last accepted WOB sample with a bit depth
        self._now_ns: int | None = None
        self._lead_ns = int(settings.max_stamp_lead_s * NS_PER_S)
        self._measured_rate = NAN
        self._predicted_at_survey = NAN
        self._last: Advisory | None = None
        self.alarms = AlarmHold()  # the hysteresis of the flags raised near a limit
        # The twin's accepted stations since its tie-in (md, inclination, azimuth), for the plan.
        self._tied: tuple[list[float], list[float], list[float]] = ([], [], [])
        self._tie_in: tuple[float, float, float] | None = None
        self._plan_frame: PlanFrame | None = None
        # Live only: the node sets this to the wall clock (ns since the epoch); the pure
        # advisor never reads a clock itself, so a replay stays deterministic.
        self.wall_clock_ns: Callable[[], int] | None = None

    # -- configuration ------------------------------------------------------------------------

    def reconfigure(self, model: StationaryModel, settings: AdvisorSettings) -> Advisory:
        """Swap the model and settings, keeping every input; returns the new advisory."""
        self.model = model
        self.settings = settings
        self._lead_ns = int(settings.max_stamp_lead_s * NS_PER_S)
        for inp in self.inputs:
            inp.rate.retune(settings.max_input_rate_hz)
        self.twin.reconfigure(self._twin_config(model, settings))
        self.response.reconfigure(model, self._rated_curvature(settings))
        self._plan_frame = None
        return self._advise()

    @staticmethod
    def _twin_config(model: StationaryModel, settings: AdvisorSettings) -> TwinConfig:
        return replace(settings.twin, online=settings.calibration_mode == "online",
                       chord_offset_m=0.5 * model.length_m)

    @staticmethod
    def _rated_curvature(settings: AdvisorSettings) -> float:
        """The rating the tool-response check judges by: the twin's (calibration online), else none."""
        return settings.twin.rated_curvature_per_m if settings.calibration_mode == "online" else NAN

    def reset_calibration(self) -> Advisory:
        """Forget what the twin learnt (back to the prior); returns the new advisory."""
        self.twin.reset()
        return self._advise()

    @property
    def now_ns(self) -> int | None:
        """The newest stamp accepted on any input (ns; None before the first)."""
        return self._now_ns

    @property
    def survey_rates(self) -> tuple[float, float]:
        """(measured build rate of the last survey interval, the predicted rate in force when
        its station arrived), deg/30 m (NaN until known)."""
        return self._measured_rate, self._predicted_at_survey

    @property
    def inputs(self) -> tuple[_Input[WobSample], _Input[SteeringSample], _Input[SurveySample]]:
        """The state of each input (WOB, steering, survey): read it, do not change it."""
        return self._wob, self._steer, self._survey

    @property
    def counters(self) -> dict[str, tuple[int, int]]:
        """(received, rejected) sample counts per input."""
        return {i.name: (i.received, i.rejected) for i in (self._wob, self._steer, self._survey)}

    @property
    def resyncs(self) -> dict[str, tuple[int, str]]:
        """(resynchronisations, the latest one's note) per input."""
        return {i.name: (i.resyncs, i.resync_note) for i in (self._wob, self._steer, self._survey)}

    @property
    def last(self) -> Advisory | None:
        """The latest advisory produced."""
        return self._last

    # -- inputs -------------------------------------------------------------------------------

    def _stamp_problem(self, inp: _Input[S], stamp_ns: int) -> tuple[str, AdvisoryFlag]:
        """Why a stamp cannot be accepted on this input ("" if it can), and the flag."""
        st = self.settings
        now, last = self._now_ns, inp.sample
        if (STAMP_MIN_NS <= stamp_ns <= STAMP_MAX_NS and self.wall_clock_ns is None  # the common case
                and (now is None or stamp_ns - now <= self._lead_ns)
                and (last is None or stamp_ns >= last.stamp_ns)):
            return "", AdvisoryFlag.NONE
        if not STAMP_MIN_NS <= stamp_ns <= STAMP_MAX_NS:
            return (f"{inp.name}.header.stamp={stamp_ns} ns is outside builtin_interfaces/Time "
                    f"(sec in [0, {INT32_MAX}])", AdvisoryFlag.INPUT_REJECTED)
        if self._now_ns is not None and stamp_ns - self._now_ns > self._lead_ns:
            return (f"{inp.name}.header.stamp={stamp_ns} ns is {(stamp_ns - self._now_ns) / NS_PER_S:.6g} s "
                    f"ahead of the newest input (limit advisor.max_stamp_lead_s = {st.max_stamp_lead_s:g} s)",
                    AdvisoryFlag.STAMP_OUT_OF_ORDER)
        if self.wall_clock_ns is not None and st.max_wall_clock_lead_s > 0.0:
            ahead_s = (stamp_ns - self.wall_clock_ns()) / NS_PER_S
            if ahead_s > st.max_wall_clock_lead_s:
                return (f"{inp.name}.header.stamp={stamp_ns} ns is {ahead_s:.6g} s ahead of the wall clock "
                        f"(limit advisor.max_wall_clock_lead_s = {st.max_wall_clock_lead_s:g} s)",
                        AdvisoryFlag.STAMP_OUT_OF_ORDER)
        if inp.sample is not None and stamp_ns < inp.sample.stamp_ns:
            return (f"{inp.name}.header.stamp={stamp_ns} ns is older than the last accepted "
                    f"{inp.sample.stamp_ns} ns (out of order)", AdvisoryFlag.STAMP_OUT_OF_ORDER)
        return "", AdvisoryFlag.NONE

    def _resync(self, inp: _Input[S], stamp_ns: int, cause: str) -> None:
        """Take this input's stamps as the truth: drop its history and recompute "now"."""
        old_now = self._now_ns
        inp.sample = None
        inp.rate = _RateTracker(self.settings.max_input_rate_hz)
        stamps = [i.sample.stamp_ns for i in (self._wob, self._steer, self._survey)
                  if i is not inp and i.sample is not None]
        # The other inputs keep their values, but a stamp far ahead of this one (the poisoned
        # "now") no longer defines "now": only stamps within the lead limit of this one count.
        lead_ns = int(self.settings.max_stamp_lead_s * NS_PER_S)
        self._now_ns = max([stamp_ns] + [t for t in stamps if t - stamp_ns <= lead_ns])
        inp.resyncs += 1
        inp.resync_at_ns = stamp_ns
        jump = "" if old_now is None else f", 'now' moved by {(self._now_ns - old_now) / NS_PER_S:+.6g} s"
        inp.resync_note = (f"{inp.name}: stamps resynchronised after {inp.stamp_rejections} consecutive "
                           f"{cause} rejections (advisor.stamp_resync_after = "
                           f"{self.settings.stamp_resync_after}){jump}")

    def _admit(self, inp: _Input[S], stamp_ns: int, problem: str,
               flag: AdvisoryFlag = AdvisoryFlag.INPUT_REJECTED, stamp_problem: str = "") -> bool:
        """Common admission: count, stamp checks, record rejection. True if accepted.

        A stamp is rejected when it is outside builtin_interfaces/Time (or the conversion found
        nanosec >= 1e9), more than ``max_stamp_lead_s`` ahead of "now" (or live, of the wall
        clock by ``max_wall_clock_lead_s``), or older than the input's last accepted stamp.
        After ``stamp_resync_after`` consecutive order or lead rejections on one input its
        stamps are taken as the truth ("now" is resynchronised; said in the reasons), so a
        single poisoned stamp cannot freeze the advisor.
        """
        inp.received += 1
        if not problem and stamp_problem:
            problem = stamp_problem
        if not problem and stamp_ns < 0:
            problem = f"{inp.name}.header.stamp={stamp_ns} ns is negative"
        if not problem:
            sp, sflag = self._stamp_problem(inp, stamp_ns)
            if sp and sflag & AdvisoryFlag.STAMP_OUT_OF_ORDER:
                inp.stamp_rejections += 1
                due = inp.stamp_rejections >= self.settings.stamp_resync_after
                if due and not self._beyond_wall(stamp_ns):
                    self._resync(inp, stamp_ns, "out-of-order" if "older" in sp else "stamp-lead")
                    sp = ""
            if sp:
                problem, flag = sp, sflag
        if problem:
            inp.rejected += 1
            inp.rejection = problem + "; sample rejected, last good value kept"
            inp.rejection_flag = flag | AdvisoryFlag.INPUT_REJECTED
            return False
        inp.stamp_rejections = 0
        inp.rejection = ""
        inp.rejection_flag = AdvisoryFlag.NONE
        inp.rate.add(stamp_ns)
        if self._now_ns is None or stamp_ns > self._now_ns:
            self._now_ns = stamp_ns
        return True

    def _beyond_wall(self, stamp_ns: int) -> bool:
        st = self.settings
        if self.wall_clock_ns is None or st.max_wall_clock_lead_s <= 0.0:
            return False
        return (stamp_ns - self.wall_clock_ns()) / NS_PER_S > st.max_wall_clock_lead_s

    def on_wob(self, s: WobSample) -> Advisory:
        """Take one WOB sample; returns the advisory after it."""
        self.take_wob(s)
        return self._advise()

    def on_steering(self, s: SteeringSample) -> Advisory:
        """Take one steering command; returns the advisory after it."""
        self.take_steering(s)
        return self._advise()

    def on_survey(self, s: SurveySample) -> Advisory:
        """Take one survey station; returns the advisory after it."""
        before = self._last
        self.take_survey(s, before.prediction.build_rate_deg_per_30m
                         if before is not None and before.prediction else NAN)
        return self._advise()

    def on_continuous(self, s: ContinuousInclinationSample) -> Advisory | None:
        """Take one continuous inclination reading; the advisory after it, or None when the
        reading changes nothing an advisory shows (the last advisory stands)."""
        return self._advise() if self.take_continuous(s) else None

    def take_continuous(self, s: ContinuousInclinationSample) -> bool:
        """Give one continuous reading to the twin (it judges and assimilates it; "now" is the
        advisory inputs' and does not move); whether an advisory would change."""
        verdict = self.twin.judge_continuous(s)
        visible = self.twin.continuous_visible(verdict)
        self.twin.take_continuous(verdict)
        return visible

    def take_wob(self, s: WobSample) -> None:
        """Admit one WOB sample (or record why not), without an advisory."""
        problem = wob_problem(s.wob_n, s.bit_depth_m)
        jump = note = ""
        if not problem and math.isfinite(s.bit_depth_m):
            jump, note = self._depth_jump(self._wob, "bit_depth_m", s.bit_depth_m, s.stamp_ns, self._hole_m,
                                          self._hole_stamp_ns, "the deepest bit depth so far")
        inp = self._wob
        inp.depth_note = ""
        if self._admit(inp, s.stamp_ns, problem or jump, stamp_problem=s.stamp_problem):
            inp.sample = s
            inp.depth_rejections = 0
            inp.depth_note = note
            self.response.wob(s.wob_n, s.bit_depth_m)
            if math.isfinite(s.bit_depth_m):
                self._hole_m = s.bit_depth_m if note else max(self._hole_m, s.bit_depth_m)
                self._hole_stamp_ns = s.stamp_ns
        elif jump:  # a jump is always the rejection's reason
            inp.depth_rejections += 1

    def _depth_jump(self, inp: _Input[S], name: str, md_m: float, stamp_ns: int, ref_md_m: float,
                    ref_stamp_ns: int, ref_what: str) -> tuple[str, str]:
        """(why ``md_m`` is further ahead of its reference than the bit can drill, or "";
        the note when it is taken as the new reference instead, or "")."""
        ahead = md_m - ref_md_m
        if ahead <= DEPTH_JUMP_SLACK_M:  # within the slack: drillable whatever the time since
            return "", ""
        if not math.isfinite(ref_md_m) or stamp_ns < ref_stamp_ns:  # older: the stamp rules judge it
            return "", ""
        elapsed_s = (stamp_ns - ref_stamp_ns) / NS_PER_S
        allowed = max_drilled_m(elapsed_s)
        if ahead <= allowed:
            return "", ""
        what = (f"{name}={_fmt(md_m)} m is {_fmt(ahead)} m beyond {ref_what} ({_fmt(ref_md_m)} m), more than "
                f"the {_fmt(allowed)} m drillable in {_fmt(elapsed_s)} s at the maximum plausible ROP "
                f"({MAX_PLAUSIBLE_ROP_M_PER_H:g} m/h): {IMPLAUSIBLE_DEPTH} jump")
        return self._depth_verdict(inp, what)

    @staticmethod
    def _depth_verdict(inp: _Input[S], what: str) -> tuple[str, str]:
        """A depth rejection, or after DEPTH_RESYNC_AFTER in a row, the note of a new reference."""
        if inp.depth_rejections + 1 >= DEPTH_RESYNC_AFTER:
            return "", (f"{what.rsplit(': ', 1)[0]}: taken as the new {inp.name} depth reference after "
                        f"{inp.depth_rejections} consecutive depth rejections (DEPTH_RESYNC_AFTER = "
                        f"{DEPTH_RESYNC_AFTER})")
        return what, ""

    def take_steering(self, s: SteeringSample) -> None:
        """Admit one steering command (or record why not), without an advisory."""
        problem = steering_problem(s.force_n, s.toolface_rad)
        if self._admit(self._steer, s.stamp_ns, problem, stamp_problem=s.stamp_problem):
            self._steer.sample = s
            self.response.steering(s.force_n, s.toolface_rad)

    def take_survey(self, s: SurveySample, predicted_build_rate_deg_per_30m: float) -> None:
        """Admit one survey station (or record why not), without an advisory.

        ``predicted_build_rate_deg_per_30m`` is the predicted build rate of the advisory before
        it (NaN: none), kept as the prediction in force when the station arrived.
        """
        problem = survey_problem(s.md_m, s.inclination_rad, s.azimuth_rad)
        flag = AdvisoryFlag.INPUT_REJECTED
        last = self._survey.sample
        inp = self._survey
        inp.depth_note = ""
        depth = note = ""
        if not problem and last is not None:
            if s.md_m <= last.md_m and s.stamp_ns >= last.stamp_ns:
                depth, note = self._depth_verdict(inp, (f"survey.md_m={_fmt(s.md_m)} m does not increase "
                                                        f"(last station md_m={_fmt(last.md_m)} m)"))
                flag = AdvisoryFlag.SURVEY_MD_BACKWARDS
            else:
                depth, note = self._depth_jump(inp, "survey.md_m", s.md_m, s.stamp_ns, last.md_m,
                                               last.stamp_ns, "the last station")
        if self._admit(inp, s.stamp_ns, problem or depth, flag, stamp_problem=s.stamp_problem):
            inp.depth_rejections = 0
            inp.depth_note = note
            if note:  # a new reference: no interval to the old one
                self._prev_survey = None
                self._measured_rate = NAN
            elif last is not None:
                self._prev_survey = last
                self._measured_rate = ((s.inclination_rad - last.inclination_rad) / (s.md_m - last.md_m)
                                       * DEG_PER_RAD * DLS_COURSE_30M_M)
            self._predicted_at_survey = predicted_build_rate_deg_per_30m
            inp.sample = s
            if self.twin.config.online:
                station = Station(s.md_m, s.inclination_rad, s.azimuth_rad, s.stamp_ns)
                rep = self.twin.on_survey(station)
                if rep.status != "rejected":  # the tool's response is judged on the stations the QC kept
                    self.response.survey(s.md_m, s.inclination_rad, s.azimuth_rad)
                self._track_tie_in(station)
        elif depth:
            inp.depth_rejections += 1

    def _track_tie_in(self, station: Station) -> None:
        """Keep the twin's accepted stations from its tie-in on (the plan's frame and position sigma)."""
        twin = self.twin
        if twin.position is None or not twin.stations or twin.stations[-1] is not station:
            return
        if self._tie_in is None:
            self._tie_in = twin.position
        for column, v in zip(self._tied, (station.md_m, station.inclination_rad, station.azimuth_rad),
                             strict=True):
            column.append(v)
        self._plan_frame = None

    def plan_frame(self) -> PlanFrame | None:
        """The plan in the twin's frame (None: no plan, or no station tied in yet)."""
        plan = self.settings.plan
        if plan is None or self._tie_in is None:
            return None
        if self._plan_frame is None:
            cal = self.twin.config.calibration
            self._plan_frame = plan_frame(plan, *self._tied, self._tie_in, cal.inclination_sigma_rad,
                                          cal.cross_axial_sigma_rad)
        return self._plan_frame

    # -- the advisory -------------------------------------------------------------------------

    def _age_s(self, sample: WobSample | SteeringSample | SurveySample | None) -> float:
        if sample is None or self._now_ns is None:
            return NAN
        return (self._now_ns - sample.stamp_ns) / NS_PER_S

    def _twin_view(self, physics: Prediction, wob: WobSample, survey: SurveySample, force_b: float,
                   force_r: float, theta_m: float
                   ) -> tuple[TwinView, Prediction, float, list[str], TwinSteer]:
        """The twin's part of an advisory: calibrated rates, projection, target and 3D advice;
        the tool's setting, the target's source, the plan's part and the flags they raise."""
        st = self.settings
        twin = self.twin
        model = self.model
        x = twin.x
        k_f = physics.curvature_per_newton_force
        k_phys = physics.curvature_per_m
        k_w = k_phys - k_f * force_b
        kw0, ks = weight_terms(model, wob.wob_n, k_w, theta_m)
        row = Row(self._now_ns or 0, wob.bit_depth_m, kw0, ks, k_f * force_b, k_f * force_r)
        twin.add_row(row)
        k_b = calibrated_curvature(x, k_phys, k_f, force_b)
        prediction = calibrated_prediction(model, physics, k_b, x[0])
        bit_md = wob.bit_depth_m if math.isfinite(wob.bit_depth_m) else survey.md_m + st.sensor_to_bit_m
        proj: Projection = twin.project(row, bit_md)
        bit = proj.bit
        p, q = twin.quad_matrices()
        frame = self.plan_frame() if twin.has_bit_path() else None
        plan = None
        if frame is not None:
            plan = plan_fields_at(frame, st.plan_look_ahead_m, twin.stations[-1].md_m, bit.md_m, bit.north_m,
                                  bit.east_m, bit.tvd_m, bit.inclination_rad, bit.azimuth_rad,
                                  bit.inclination_sigma_rad, bit.azimuth_sigma_rad)
        tw = twin_fields(st, model.force_max_n, x, p, q, twin.state.md_m, k_b, k_f, force_b, force_r, k_w,
                         theta_m, bit_md, bit.md_m, bit.inclination_rad, bit.azimuth_rad,
                         None if plan is None else (plan.build_per_m, plan.right_per_m))
        reasons: list[str] = []
        if tw.no_target:
            reasons.append(REASONS["no_target"].format(target=st.target_md_m, md=bit_md))
        if tw.beyond_actuator:
            reasons.append(beyond_actuator_reason(tw, model.force_max_n))
        if plan is not None and plan.sigma > st.off_plan_sigma:
            reasons.append(off_plan_reason(plan, bit.md_m, st.off_plan_sigma))
        values, sigmas = twin.reported
        used = twin.continuous_used
        view = TwinView(
            calibration_mode="online",
            physics_build_rate_deg_per_30m=physics.build_rate_deg_per_30m,
            build_rate_sigma_deg_per_30m=tw.build_rate_sigma_deg_per_30m,
            right_rate_deg_per_30m=tw.right_rate_deg_per_30m, turn_rate_deg_per_30m=tw.turn_rate_deg_per_30m,
            total_dls_deg_per_30m=tw.total_dls_deg_per_30m, effective_toolface_rad=tw.effective_toolface_rad,
            bit=bit if math.isfinite(bit.md_m) else NAN_STATION, ahead=proj.ahead,
            parameters=values, sigmas=sigmas, updates=twin.state.updates, outliers=twin.state.outliers,
            target_build_rate_deg_per_30m=tw.target_build_rate_deg_per_30m,
            target_turn_rate_deg_per_30m=tw.target_turn_rate_deg_per_30m,
            recommended_force_magnitude_n=tw.recommended_force_magnitude_n,
            recommended_toolface_rad=tw.recommended_toolface_rad, recommended_clamped=tw.clamped,
            achieved_build_rate_deg_per_30m=tw.achieved_build_rate_deg_per_30m,
            achieved_right_rate_deg_per_30m=tw.achieved_right_rate_deg_per_30m, tvd_datum=st.tvd_datum,
            published_twin_weight=twin.twin_weight, bias_noise_deg_per_30m_per_sqrt_m=twin.adapted_bias_noise,
            continuous_md_m=used.md_m if used else NAN,
            continuous_inclination_rad=used.inclination_rad if used else NAN,
            continuous_azimuth_rad=used.azimuth_rad if used else NAN,
            continuous_updates=twin.continuous_updates)
        flags = AdvisoryFlag.TARGET_UNREACHABLE if tw.clamped and (tw.no_target or tw.beyond_actuator) else \
            AdvisoryFlag.NONE
        if plan is not None and plan.sigma > st.off_plan_sigma:
            flags |= AdvisoryFlag.OFF_PLAN
        steer = TwinSteer(tw.tool, target_source(st, bool(tw.on_plan)), plan, flags)
        return view, prediction, tw.target_build_rate_deg_per_30m, reasons, steer

    def _advise(self) -> Advisory:
        st = self.settings
        model = self.model
        flags = AdvisoryFlag.NONE
        reasons: list[str] = []
        wob, steer, survey = self._wob.sample, self._steer.sample, self._survey.sample
        inputs = InputsUsed(wob=wob, steering=steer, survey=survey, wob_age_s=self._age_s(wob),
                            force_age_s=self._age_s(steer), survey_age_s=self._age_s(survey))
        for inp, limit, age in ((self._wob, st.wob_stale_s, inputs.wob_age_s),
                                (self._steer, st.force_stale_s, inputs.force_age_s),
                                (self._survey, st.survey_stale_s, inputs.survey_age_s)):
            sample = inp.sample
            quiet = not (inp.rejection or inp.depth_note or inp.resync_note)
            if quiet and not inp.rate.high(st.max_input_rate_hz):  # nothing to say but missing or stale
                flags |= missing_or_stale(inp.name, sample is None, age, limit, reasons)
                continue
            note = input_note(inp, st.max_input_rate_hz)
            if sample is None:
                f, parts = input_reasons(note, False, True, NAN, limit)
            else:
                recent = bool(note.resync) and sample.stamp_ns - note.resync_at_ns <= limit * NS_PER_S
                f, parts = input_reasons(note, recent, False, age, limit)
            flags |= f
            reasons.extend(parts)
        prediction: Prediction | None = None
        physics: Prediction | None = None
        excess: Excess = None
        advice: SteeringAdvice | None = None
        twin: TwinView | None = None
        tool: SteeringSetting | None = None
        plan: PlanFields | None = None
        source = ""
        twin_flags = AdvisoryFlag.NONE
        target_build = st.target_build_rate_deg_per_30m
        twin_reasons: list[str] = []
        theta_m = NAN
        if wob is None or survey is None:
            flags |= AdvisoryFlag.NO_PREDICTION
        else:
            force_b, force_r = force_components(steer.force_n if steer else 0.0,
                                                steer.toolface_rad if steer else NAN)
            online = self.twin.config.online
            try:
                physics = model.predict(wob.wob_n, force_b, survey.inclination_rad)
                theta_m = survey.inclination_rad
                if st.project_survey_to_bit:
                    k_first = physics.curvature_per_m
                    if online:
                        k_first = calibrated_curvature(self.twin.x, k_first,
                                                       physics.curvature_per_newton_force, force_b)
                    theta_m = chord_inclination(model, st, survey.md_m, survey.inclination_rad,
                                                wob.bit_depth_m, k_first)
                    physics = model.predict(wob.wob_n, force_b, theta_m)
                if online:
                    twin, prediction, target_build, twin_reasons, (tool, source, plan, twin_flags) = \
                        self._twin_view(physics, wob, survey, force_b, force_r, theta_m)
                else:  # calibration off: the physics-only advisory
                    prediction, twin_reasons = physics, []
                    tool = planar_setting(st, prediction.curvature_per_m,
                                          prediction.curvature_per_newton_force, force_b, target_build)
                    source = target_source(st, False)
                advice = model.steer_from(prediction, target_build)
            except InvalidInputError as exc:  # inputs are screened above; a last line of defence
                prediction = advice = physics = None
                twin = tool = plan = None
                source = ""
                # A singular system (no first stabilizer, free upper end, WOB <= G1) is the
                # model's limit at a good input, not a rejected sample.
                flags |= AdvisoryFlag.NO_PREDICTION
                if not isinstance(exc, SingularModelError):
                    flags |= AdvisoryFlag.INPUT_REJECTED
                reasons.append(str(exc))
        if prediction is not None and advice is not None:
            flags |= AdvisoryFlag(int(prediction.flags) | int(advice.flags & ValidityFlag.TARGET_UNREACHABLE))
            if physics is not None:
                d = physics.dimensionless
                excess = partial(point_excess, model, d.pi, d.pi_c, physics.bit_tilt_magnitude_rad, force_b,
                                 d.phi)  # evaluated only when a flag is held
            reasons.extend(prediction.reasons)
            if advice.clamped:
                reasons.append(advice.reasons[-1])
            if twin is not None:
                reasons.extend(twin_reasons)
                flags |= twin_flags
        rep = self.twin.last_report
        if rep is not None and rep.reason and self.twin.config.online:
            if rep.status == "outlier":
                flags |= AdvisoryFlag.CALIBRATION_OUTLIER
            if rep.status == "rejected":
                flags |= AdvisoryFlag.SURVEY_REJECTED
            if rep.approximate:
                flags |= AdvisoryFlag.CALIBRATION_APPROXIMATE
            reasons.append(rep.reason)
        if self.response.no_response:
            flags |= AdvisoryFlag.STEERING_NO_RESPONSE
            reasons.append(self.response.reason)
        kind, text = self.twin.continuous_note
        if text:
            flags |= AdvisoryFlag.INPUT_RATE_HIGH if kind == "rate" else AdvisoryFlag.INPUT_REJECTED
            reasons.append(text)
        held = self.alarms.step(flags, excess, wob.bit_depth_m if wob is not None else NAN)
        if held:
            flags |= held
            reasons.extend(held_reasons(held))
        status = status_of(flags)
        adv = Advisory(
            stamp_ns=self._now_ns or 0, status=status, flags=flags, reasons=tuple(reasons),
            formulation=model.formulation, upper=model.upper,
            target_build_rate_deg_per_30m=target_build,
            actuator_force_max_n=model.force_max_n, inputs=inputs, prediction=prediction, steering=advice,
            chord_inclination_rad=theta_m, measured_build_rate_deg_per_30m=self._measured_rate,
            predicted_build_rate_at_survey_deg_per_30m=self._predicted_at_survey,
            physics=physics, twin=twin, tool=tool if prediction is not None else None,
            tool_rated_dls_deg_per_30m=st.twin.rated_curvature_per_m * TO30, target_source=source,
            plan=plan if prediction is not None else None,
        )
        self._last = adv
        return adv
