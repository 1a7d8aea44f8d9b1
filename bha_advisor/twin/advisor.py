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

import enum
import itertools
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Generic, TypeVar

from bha_advisor.errors import InvalidInputError, SingularModelError
from bha_advisor.model.dimensional import Prediction, StationaryModel, SteeringAdvice, tendency_of
from bha_advisor.model.validity import ValidityFlag
from bha_advisor.twin.assimilation import Projection, SurveyAssimilator, TwinConfig
from bha_advisor.twin.calibration import CalibrationState, Station
from bha_advisor.twin.limits import (
    IMPLAUSIBLE_DEPTH,
    MAX_PLAUSIBLE_ROP_M_PER_H,
    max_drilled_m,
    survey_problem,
    wob_problem,
)
from bha_advisor.twin.projection import NAN_STATION, ProjectedStation, Row
from bha_advisor.twin.settings import AdvisorSettings
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M, DLS_COURSE_100FT_M, NS_PER_S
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


class AdvisoryFlag(enum.IntFlag):
    """Validity bits of an advisory: the model's (bits 0-6) plus the inputs' (16+).

    The values equal the FLAG_* constants of bha_advisor_msgs/Advisory.
    """

    NONE = 0
    WOB_AT_OR_BELOW_G1 = int(ValidityFlag.WOB_AT_OR_BELOW_G1)
    LARGE_BIT_ANGLE = int(ValidityFlag.LARGE_BIT_ANGLE)
    SHORT_BIT_TO_STABILIZER = int(ValidityFlag.SHORT_BIT_TO_STABILIZER)
    BUCKLING = int(ValidityFlag.BUCKLING)
    OUT_OF_FIELD_RANGE = int(ValidityFlag.OUT_OF_FIELD_RANGE)
    FORCE_BEYOND_LIMIT = int(ValidityFlag.FORCE_BEYOND_LIMIT)
    TARGET_UNREACHABLE = int(ValidityFlag.TARGET_UNREACHABLE)
    INPUT_REJECTED = 1 << 16
    INPUT_MISSING = 1 << 17
    INPUT_STALE = 1 << 18
    STAMP_OUT_OF_ORDER = 1 << 19
    SURVEY_MD_BACKWARDS = 1 << 20
    INPUT_RATE_HIGH = 1 << 21
    NO_PREDICTION = 1 << 22
    CALIBRATION_OUTLIER = 1 << 24
    CALIBRATION_APPROXIMATE = 1 << 25


# Conditions under which the model does not apply: the advisory is an ERROR.
_ERROR_FLAGS = AdvisoryFlag.NO_PREDICTION | AdvisoryFlag.WOB_AT_OR_BELOW_G1 | AdvisoryFlag.BUCKLING


class Status(enum.IntEnum):
    """Advisory level, the same numbers as diagnostic_msgs/DiagnosticStatus."""

    OK = 0
    WARN = 1
    ERROR = 2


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


@dataclass
class _RateTracker:
    """Input rate from the median stamp interval of the last samples within one second.

    The median is robust to the gaps a bounded queue leaves when it drops samples under a
    burst: runs of consecutive samples still show their true spacing. Samples older than
    RATE_WINDOW_NS before the newest do not count, so the rate falls back as soon as the
    burst is over. Identical stamps give an infinite rate.
    """

    stamps: deque[int] = field(default_factory=lambda: deque(maxlen=RATE_SAMPLES))
    rate: float = 0.0

    def add(self, stamp_ns: int) -> None:
        self.stamps.append(stamp_ns)
        self.refresh()

    def refresh(self) -> None:
        """The rate as of the newest stamp held (what :meth:`add` of it computes)."""
        stamp_ns = self.stamps[-1]
        recent = [t for t in self.stamps if stamp_ns - t <= RATE_WINDOW_NS]
        if len(recent) <= RATE_MIN_INTERVALS:
            self.rate = 0.0
            return
        intervals = sorted(b - a for a, b in itertools.pairwise(recent))
        mid = intervals[len(intervals) // 2]
        self.rate = math.inf if mid <= 0 else NS_PER_S / mid

    def rate_hz(self) -> float:
        return self.rate


@dataclass
class _Input(Generic[S]):
    """The state of one input: last accepted sample, rejection and rate."""

    name: str
    sample: S | None = None
    rejection: str = ""
    rejection_flag: AdvisoryFlag = AdvisoryFlag.NONE
    rate: _RateTracker = field(default_factory=_RateTracker)
    received: int = 0
    rejected: int = 0
    stamp_rejections: int = 0  # consecutive rejections for the stamp (order or lead)
    resyncs: int = 0
    resync_note: str = ""  # why "now" was resynchronised on this input (shown while recent)
    resync_at_ns: int = 0
    depth_rejections: int = 0  # consecutive rejections for an implausible depth (jump or backwards)
    depth_note: str = ""  # why this sample's depth became the reference (shown in the next advisory)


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
        self._wob: _Input[WobSample] = _Input("wob")
        self._steer: _Input[SteeringSample] = _Input("steering")
        self._survey: _Input[SurveySample] = _Input("survey")
        self._prev_survey: SurveySample | None = None
        self._hole_m = -math.inf  # the deepest accepted bit depth (m)
        self._hole_stamp_ns = 0  # the stamp of the last accepted WOB sample with a bit depth
        self._now_ns: int | None = None
        self._measured_rate = NAN
        self._predicted_at_survey = NAN
        self._last: Advisory | None = None
        # Live only: the node sets this to the wall clock (ns since the epoch); the pure
        # advisor never reads a clock itself, so a replay stays deterministic.
        self.wall_clock_ns: Callable[[], int] | None = None

    # -- configuration ------------------------------------------------------------------------

    def reconfigure(self, model: StationaryModel, settings: AdvisorSettings) -> Advisory:
        """Swap the model and settings, keeping every input; returns the new advisory."""
        self.model = model
        self.settings = settings
        self.twin.reconfigure(self._twin_config(model, settings))
        return self._advise()

    @staticmethod
    def _twin_config(model: StationaryModel, settings: AdvisorSettings) -> TwinConfig:
        return replace(settings.twin, online=settings.calibration_mode == "online",
                       chord_offset_m=0.5 * model.length_m)

    def reset_calibration(self) -> Advisory:
        """Forget what the twin learnt (back to the prior); returns the new advisory."""
        self.twin.reset()
        return self._advise()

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
        if not STAMP_MIN_NS <= stamp_ns <= STAMP_MAX_NS:
            return (f"{inp.name}.header.stamp={stamp_ns} ns is outside builtin_interfaces/Time "
                    f"(sec in [0, {INT32_MAX}])", AdvisoryFlag.INPUT_REJECTED)
        lead_ns = int(st.max_stamp_lead_s * NS_PER_S)
        if self._now_ns is not None and stamp_ns - self._now_ns > lead_ns:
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
        inp.rate = _RateTracker()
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
            if math.isfinite(s.bit_depth_m):
                self._hole_m = s.bit_depth_m if note else max(self._hole_m, s.bit_depth_m)
                self._hole_stamp_ns = s.stamp_ns
        elif jump:  # a jump is always the rejection's reason
            inp.depth_rejections += 1
        return self._advise()

    def _depth_jump(self, inp: _Input[S], name: str, md_m: float, stamp_ns: int, ref_md_m: float,
                    ref_stamp_ns: int, ref_what: str) -> tuple[str, str]:
        """(why ``md_m`` is further ahead of its reference than the bit can drill, or "";
        the note when it is taken as the new reference instead, or "")."""
        if not math.isfinite(ref_md_m) or stamp_ns < ref_stamp_ns:  # older: the stamp rules judge it
            return "", ""
        elapsed_s = (stamp_ns - ref_stamp_ns) / NS_PER_S
        allowed = max_drilled_m(elapsed_s)
        ahead = md_m - ref_md_m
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

    def on_steering(self, s: SteeringSample) -> Advisory:
        """Take one steering command; returns the advisory after it."""
        problem = ""
        if not math.isfinite(s.force_n):
            problem = f"force_n={_fmt(s.force_n)} is not finite"
        elif math.isinf(s.toolface_rad):
            problem = f"toolface_rad={_fmt(s.toolface_rad)} is not finite (NaN when not given)"
        if self._admit(self._steer, s.stamp_ns, problem, stamp_problem=s.stamp_problem):
            self._steer.sample = s
        return self._advise()

    def on_survey(self, s: SurveySample) -> Advisory:
        """Take one survey station; returns the advisory after it."""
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
        before = self._last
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
            self._predicted_at_survey = (before.prediction.build_rate_deg_per_30m
                                         if before is not None and before.prediction else NAN)
            inp.sample = s
            if self.twin.config.online:
                self.twin.on_survey(Station(s.md_m, s.inclination_rad, s.azimuth_rad, s.stamp_ns))
        elif depth:
            inp.depth_rejections += 1
        return self._advise()

    # -- the advisory -------------------------------------------------------------------------

    def _age_s(self, sample: WobSample | SteeringSample | SurveySample | None) -> float:
        if sample is None or self._now_ns is None:
            return NAN
        return (self._now_ns - sample.stamp_ns) / NS_PER_S

    def _chord_inclination(self, survey: SurveySample, wob: WobSample, p: Prediction,
                           curvature_per_m: float | None = None) -> float:
        if math.isfinite(wob.bit_depth_m) and wob.bit_depth_m >= survey.md_m:
            dist = wob.bit_depth_m - survey.md_m
        else:
            dist = self.settings.sensor_to_bit_m
        k = p.curvature_per_m if curvature_per_m is None else curvature_per_m
        theta = survey.inclination_rad + k * (dist - 0.5 * self.model.length_m)
        return min(max(theta, 0.0), math.pi)

    def _terms(self, p: Prediction, wob_n: float, force_b: float,
               theta_m: float) -> tuple[float, float, float]:
        """(Kw, kw0, ks): the weight curvature at theta_m and its split Kw = kw0 + ks sin(theta)."""
        model = self.model
        k_w = p.curvature_per_m - p.curvature_per_newton_force * force_b
        kw0 = 0.0
        if model.gamma0 != 0.0 or model.gamma2 != 0.0:
            kw0 = model.predict(wob_n, 0.0, 0.0).curvature_per_m
        sin_t = math.sin(theta_m)
        if sin_t > SIN_EXACT_SPLIT:
            ks = (k_w - kw0) / sin_t
        else:
            ks = model.predict(wob_n, 0.0, 0.5 * math.pi).curvature_per_m - kw0
        return k_w, kw0, ks

    def _calibrated_curvature(self, p: Prediction, force_b: float) -> float:
        """The calibrated build curvature (1/m): exactly p's at the prior."""
        g_f, g_w, b_b, _ = self.twin.x
        k_f = p.curvature_per_newton_force
        k_w = p.curvature_per_m - k_f * force_b
        return p.curvature_per_m + (g_w - 1.0) * k_w + (g_f - 1.0) * k_f * force_b + b_b

    def _calibrated(self, p: Prediction, force_b: float, theta_m: float) -> Prediction:
        """The prediction with the calibrated build curvature (exactly p at the prior)."""
        g_f = self.twin.x[0]
        k_b = self._calibrated_curvature(p, force_b)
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
                            tendency=tendency_of(rate30, self.model.hold_band_deg_per_30m),
                            curvature_per_newton_force=g_f * p.curvature_per_newton_force)
        return out

    def _twin_view(self, physics: Prediction, wob: WobSample, survey: SurveySample, force_b: float,
                   force_r: float, theta_m: float) -> tuple[TwinView, Prediction, float, list[str]]:
        """The twin's part of an advisory: calibrated rates, projection, target and 3D advice."""
        st = self.settings
        twin = self.twin
        online = twin.config.online
        k_w, kw0, ks = self._terms(physics, wob.wob_n, force_b, theta_m)
        k_f = physics.curvature_per_newton_force
        row = Row(self._now_ns or 0, wob.bit_depth_m, kw0, ks, k_f * force_b, k_f * force_r)
        twin.add_row(row)
        prediction = self._calibrated(physics, force_b, theta_m) if online else physics
        g_f, _, _, b_r = twin.x
        k_b = prediction.curvature_per_m
        k_r = g_f * k_f * force_r + b_r
        bit_md = wob.bit_depth_m if math.isfinite(wob.bit_depth_m) else survey.md_m + st.sensor_to_bit_m
        proj: Projection = twin.project(row, bit_md)
        extra = max(bit_md - twin.state.md_m, 0.0) if math.isfinite(twin.state.md_m) else 0.0
        var_b = twin.quad((k_f * force_b, k_w, 1.0, 0.0), extra)
        to30 = DEG_PER_RAD * DLS_COURSE_30M_M
        bit = proj.bit
        theta_bit = bit.inclination_rad if math.isfinite(bit.inclination_rad) else theta_m
        sin_bit = math.sin(theta_bit)
        turn = k_r / sin_bit * to30 if sin_bit > MIN_SIN_INCLINATION else NAN
        reasons: list[str] = []
        # The target as build and right curvature.
        if st.target_mode == "attitude":
            remaining = st.target_md_m - (bit.md_m if math.isfinite(bit.md_m) else bit_md)
            if not math.isfinite(bit.md_m) or remaining < MIN_TARGET_DISTANCE_M:
                reasons.append(f"target md_m={st.target_md_m:.6g} is not ahead of the bit (md "
                               f"{bit_md:.6g} m): no attitude target, holding the current direction")
                kb_t, kr_t = 0.0, 0.0
            else:
                kb_t = (st.target_inclination_rad - bit.inclination_rad) / remaining
                mean = 0.5 * (st.target_inclination_rad + bit.inclination_rad)
                kr_t = math.sin(mean) * wrap_angle(st.target_azimuth_rad - bit.azimuth_rad) / remaining
            target_build = kb_t * to30
            target_turn = kr_t / max(sin_bit, MIN_SIN_INCLINATION) * to30
        else:
            target_build = st.target_build_rate_deg_per_30m
            target_turn = st.target_turn_rate_deg_per_30m
            kb_t = target_build / to30
            kr_t = target_turn / to30 * sin_bit
        # The 3D inverse with the calibrated model: Phi_b, Phi_r, clamped on the magnitude.
        k_fc = g_f * k_f if online else k_f
        k_wc = k_b - k_fc * force_b
        fmax = self.model.force_max_n
        if k_fc != 0.0:
            f_b = (kb_t - k_wc) / k_fc
            f_r = (kr_t - (b_r if online else 0.0)) / k_fc
        else:
            f_b = f_r = math.inf
        mag = math.hypot(f_b, f_r)
        clamped = not mag <= fmax
        if clamped and math.isfinite(mag):
            f_b, f_r = f_b * fmax / mag, f_r * fmax / mag
        elif clamped:
            f_b, f_r = fmax, 0.0
        ach_b = (k_wc + k_fc * f_b) * to30
        ach_r = ((b_r if online else 0.0) + k_fc * f_r) * to30
        if clamped and f_r != 0.0:
            reasons.append(f"target build {target_build:+.4g}, turn {target_turn:+.4g} deg/30 m beyond the "
                           f"actuator at {fmax:.6g} N: closest achievable build {ach_b:+.4g}, right "
                           f"{ach_r:+.4g} deg/30 m at toolface {math.degrees(math.atan2(f_r, f_b)):.1f} deg")
        values, sigmas = twin.reported
        view = TwinView(
            calibration_mode="online" if online else "off",
            physics_build_rate_deg_per_30m=physics.build_rate_deg_per_30m,
            build_rate_sigma_deg_per_30m=math.sqrt(max(var_b, 0.0)) * to30,
            right_rate_deg_per_30m=k_r * to30, turn_rate_deg_per_30m=turn,
            total_dls_deg_per_30m=math.hypot(k_b, k_r) * to30,
            effective_toolface_rad=math.atan2(k_r, k_b),
            bit=bit if math.isfinite(bit.md_m) else NAN_STATION, ahead=proj.ahead,
            parameters=values, sigmas=sigmas, updates=twin.state.updates, outliers=twin.state.outliers,
            target_build_rate_deg_per_30m=target_build, target_turn_rate_deg_per_30m=target_turn,
            recommended_force_magnitude_n=math.hypot(f_b, f_r),
            recommended_toolface_rad=math.atan2(f_r, f_b), recommended_clamped=clamped,
            achieved_build_rate_deg_per_30m=ach_b, achieved_right_rate_deg_per_30m=ach_r)
        return view, prediction, target_build, reasons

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
            if inp.rejection:
                flags |= inp.rejection_flag
                reasons.append(inp.rejection)
            elif inp.depth_note:  # the advisory after a run of rejected depths
                flags |= AdvisoryFlag.INPUT_REJECTED
                reasons.append(inp.depth_note)
            if inp.resync_note and inp.sample is not None and (  # recent by the input's own stamps
                    inp.sample.stamp_ns - inp.resync_at_ns <= limit * NS_PER_S):
                flags |= AdvisoryFlag.STAMP_OUT_OF_ORDER  # a WARN while the resync is recent
                reasons.append(inp.resync_note)
            rate = inp.rate.rate_hz()
            if rate > st.max_input_rate_hz:
                flags |= AdvisoryFlag.INPUT_RATE_HIGH
                reasons.append(f"{inp.name} input rate {rate:.0f} Hz (by stamps) exceeds "
                               f"{st.max_input_rate_hz:.0f} Hz")
            if inp.sample is None:
                flags |= AdvisoryFlag.INPUT_MISSING
                extra = ", 0 N assumed" if inp is self._steer else ": no prediction"
                reasons.append(f"{inp.name} never received{extra}")
            elif age > limit:
                flags |= AdvisoryFlag.INPUT_STALE
                reasons.append(f"{inp.name} stale: stamp {age:.3f} s older than the newest input "
                               f"(limit {limit:g} s)")
        prediction: Prediction | None = None
        physics: Prediction | None = None
        advice: SteeringAdvice | None = None
        twin: TwinView | None = None
        target_build = st.target_build_rate_deg_per_30m
        twin_reasons: list[str] = []
        theta_m = NAN
        if wob is None or survey is None:
            flags |= AdvisoryFlag.NO_PREDICTION
        else:
            force = steer.force_n if steer else 0.0
            toolface = steer.toolface_rad if steer else NAN
            force_b, force_r = ((force, 0.0) if math.isnan(toolface)
                                else (force * math.cos(toolface), force * math.sin(toolface)))
            try:
                physics = model.predict(wob.wob_n, force_b, survey.inclination_rad)
                theta_m = survey.inclination_rad
                if st.project_survey_to_bit:
                    k_first = (self._calibrated_curvature(physics, force_b) if self.twin.config.online
                               else None)
                    theta_m = self._chord_inclination(survey, wob, physics, k_first)
                    physics = model.predict(wob.wob_n, force_b, theta_m)
                if self.twin.config.online:
                    twin, prediction, target_build, twin_reasons = self._twin_view(
                        physics, wob, survey, force_b, force_r, theta_m)
                else:  # calibration off: the physics-only advisory, as before the twin
                    prediction, twin_reasons = physics, []
                advice = model.steer_from(prediction, target_build)
            except InvalidInputError as exc:  # inputs are screened above; a last line of defence
                prediction = advice = physics = None
                twin = None
                # A singular system (no first stabilizer, free upper end, WOB <= G1) is the
                # model's limit at a good input, not a rejected sample.
                flags |= AdvisoryFlag.NO_PREDICTION
                if not isinstance(exc, SingularModelError):
                    flags |= AdvisoryFlag.INPUT_REJECTED
                reasons.append(str(exc))
        if prediction is not None and advice is not None:
            flags |= AdvisoryFlag(int(prediction.flags) | int(advice.flags & ValidityFlag.TARGET_UNREACHABLE))
            reasons.extend(prediction.reasons)
            if advice.clamped:
                reasons.append(advice.reasons[-1])
            if twin is not None:
                reasons.extend(twin_reasons)
                if twin.recommended_clamped and twin_reasons:
                    flags |= AdvisoryFlag.TARGET_UNREACHABLE
        rep = self.twin.last_report
        if rep is not None and rep.reason and self.twin.config.online:
            if rep.status == "outlier":
                flags |= AdvisoryFlag.CALIBRATION_OUTLIER
            if rep.approximate:
                flags |= AdvisoryFlag.CALIBRATION_APPROXIMATE
            reasons.append(rep.reason)
        status = Status.ERROR if flags & _ERROR_FLAGS else (Status.WARN if flags else Status.OK)
        adv = Advisory(
            stamp_ns=self._now_ns or 0, status=status, flags=flags, reasons=tuple(reasons),
            formulation=model.formulation, upper=model.upper,
            target_build_rate_deg_per_30m=target_build,
            actuator_force_max_n=model.force_max_n, inputs=inputs, prediction=prediction, steering=advice,
            chord_inclination_rad=theta_m, measured_build_rate_deg_per_30m=self._measured_rate,
            predicted_build_rate_at_survey_deg_per_30m=self._predicted_at_survey,
            physics=physics, twin=twin,
        )
        self._last = adv
        return adv

    # -- batch support (bha_advisor/twin/batch.py) ----------------------------------------------

    def fast_forward(self, wob: WobSample | None, steering: SteeringSample | None,
                     stamps: tuple[list[int], list[int]], now_ns: int,
                     hole: tuple[float, int] | None = None) -> Advisory:
        """Take a whole run of clean WOB and steering samples at once (the batch advisor's).

        ``wob``/``steering`` are the run's last sample of each input (None: none in the run),
        ``stamps`` every stamp of the run per input (WOB, steering) in order, ``now_ns`` the
        newest, ``hole`` the deepest bit depth and the stamp of the run's last WOB sample with
        a bit depth (None: no bit depth in the run). The caller guarantees what makes the run
        clean (see twin/batch.py): every sample valid and accepted (in order, within the stamp
        lead, no stamp problem, no implausible depth), each
        input's rate after each of its samples within ``max_input_rate_hz``, and no survey.
        With the calibration off an advisory changes nothing but :attr:`last`; online each
        adds a regressor row, so the caller has added those of the run's rows but the last to
        the twin (``SurveyAssimilator.commit_rows``), and the advisory returned adds the last.
        The state is then exactly what :meth:`on_wob`/:meth:`on_steering` one
        by one would leave; returns the advisory of that state (the run's last), which becomes
        :attr:`last`. The per-message methods are not changed by it.
        """
        for inp, sample, st in ((self._wob, wob, stamps[0]), (self._steer, steering, stamps[1])):
            if not st:
                continue
            inp.received += len(st)
            inp.stamp_rejections = 0
            inp.rejection = ""
            inp.rejection_flag = AdvisoryFlag.NONE
            inp.depth_rejections = 0
            inp.depth_note = ""
            inp.rate.stamps.extend(st[-RATE_SAMPLES:])
            inp.rate.refresh()
            inp.sample = sample
        if hole is not None:
            self._hole_m, self._hole_stamp_ns = max(self._hole_m, hole[0]), hole[1]
        if self._now_ns is None or now_ns > self._now_ns:
            self._now_ns = now_ns
        return self._advise()

    def run_state(self) -> RunState:
        """What the batch advisor needs to know of the state before a run (read only)."""
        inputs = (self._wob, self._steer, self._survey)
        return RunState(
            now_ns=self._now_ns, wob=self._wob.sample, steering=self._steer.sample,
            survey=self._survey.sample, rejected=any(i.rejection or i.depth_note for i in inputs),
            resync=tuple((i.resync_note, i.resync_at_ns) for i in inputs),
            rate_stamps=(list(self._wob.rate.stamps), list(self._steer.rate.stamps)),
            rates_hz=tuple(i.rate.rate_hz() for i in inputs),
            measured_build_rate_deg_per_30m=self._measured_rate,
            predicted_build_rate_at_survey_deg_per_30m=self._predicted_at_survey,
            online=self.twin.config.online, wall_clock=self.wall_clock_ns is not None,
            hole_m=self._hole_m)


@dataclass(frozen=True)
class RunState:
    """A read-only view of an :class:`Advisor`'s state, for the batch advisor (twin/batch.py).

    ``resync`` and ``rates_hz`` are per input (WOB, steering, survey); ``rate_stamps`` the
    stamps the rate trackers of WOB and steering hold; ``rejected`` also when an input's last
    depth became a new reference (its note is in the next advisory).
    """

    now_ns: int | None
    wob: WobSample | None
    steering: SteeringSample | None
    survey: SurveySample | None
    rejected: bool
    resync: tuple[tuple[str, int], ...]
    rate_stamps: tuple[list[int], list[int]]
    rates_hz: tuple[float, ...]
    measured_build_rate_deg_per_30m: float
    predicted_build_rate_at_survey_deg_per_30m: float
    online: bool
    wall_clock: bool
    hole_m: float = -math.inf  # the deepest accepted bit depth (m)
