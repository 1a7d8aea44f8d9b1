"""The advisory's flags, their severity, and the status they give (docs/limits.md).

One home for what each flag means to the driller: :data:`ALARMS` gives every flag of
:class:`AdvisoryFlag` its :class:`Severity`, its meaning and the action it asks for;
:data:`SEVERITY` is the severity alone (the views colour flags by it). The three severities:

* ERROR: no advice is possible (no prediction, the model does not apply);
* WARN: act: the advice is limited, the tool is not responding, the hole leaves the plan, or
  the data are bad;
* INFO: the advice stands, but the model is outside the range it was verified on, or the
  calibration is approximate.

The status of an advisory is its worst raised flag's (:func:`status_of`): ERROR, WARN, or OK
when only INFO flags (or none) are raised.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np

from bha_advisor.model import stationary as ops
from bha_advisor.model.dimensional import StationaryModel
from bha_advisor.model.validity import EULER_BUCKLING_FACTOR, FIELD_RANGES, MAX_SMALL_BETA_RAD, ValidityFlag

NAN = math.nan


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
    STEERING_NO_RESPONSE = 1 << 26
    OFF_PLAN = 1 << 27
    SURVEY_REJECTED = 1 << 28


class Status(enum.IntEnum):
    """Advisory level, the same numbers as diagnostic_msgs/DiagnosticStatus."""

    OK = 0
    WARN = 1
    ERROR = 2


class Severity(enum.IntEnum):
    """How grave a flag is, in increasing order."""

    INFO = 1  # the advice stands; the model is outside its verified range or approximate
    WARN = 2  # act: the advice is limited, the tool or the data need attention
    ERROR = 3  # no advice possible


STATUS_OF_SEVERITY: Mapping[Severity, Status] = MappingProxyType(
    {Severity.INFO: Status.OK, Severity.WARN: Status.WARN, Severity.ERROR: Status.ERROR})


class Alarm(NamedTuple):
    """What one flag says: its severity, its meaning and the action it asks for."""

    severity: Severity
    meaning: str
    action: str


ALARMS: Mapping[AdvisoryFlag, Alarm] = MappingProxyType({
    AdvisoryFlag.NO_PREDICTION: Alarm(
        Severity.ERROR, "no prediction: WOB or survey never received, or the stationary system is singular",
        "restore the WOB and survey feeds; check the assembly in the params file"),
    AdvisoryFlag.WOB_AT_OR_BELOW_G1: Alarm(
        Severity.ERROR, "weight on bit at or below the bit's friction threshold G1: the bit is not cutting "
        "(off bottom or light WOB) and the model does not apply",
        "no advice until the bit is on bottom with WOB above G1"),
    AdvisoryFlag.BUCKLING: Alarm(
        Severity.ERROR, "weight on bit at or beyond the Euler buckling load of the bit-to-stabilizer span",
        "reduce WOB; no advice from the model at this WOB"),
    AdvisoryFlag.SHORT_BIT_TO_STABILIZER: Alarm(
        Severity.ERROR, "the first stabilizer is so close to the bit that the two act as one tool "
        "(k1 below its minimum)",
        "check the assembly's lengths in the params file; the model gives no advice for it"),
    AdvisoryFlag.LARGE_BIT_ANGLE: Alarm(
        Severity.WARN, "the bit tilt is beyond the small-angle model: the prediction is rough",
        "treat the advised setting as a first guess; check it against the next survey"),
    AdvisoryFlag.FORCE_BEYOND_LIMIT: Alarm(
        Severity.WARN, "the recorded actuator force is beyond the tool's rated force",
        "check the steering command and the tool's rating in the params file"),
    AdvisoryFlag.TARGET_UNREACHABLE: Alarm(
        Severity.WARN, "the target is beyond what the tool can build or turn: the advice is the best "
        "reachable setting",
        "steer at the advised (clamped) setting and revise the target or the plan"),
    AdvisoryFlag.INPUT_REJECTED: Alarm(
        Severity.WARN, "an input sample was refused (not finite, out of range, implausible depth); the last "
        "good value is in use",
        "check the named input at the rig"),
    AdvisoryFlag.INPUT_MISSING: Alarm(
        Severity.WARN, "an input has never been received (steering: 0 N assumed)",
        "connect the named input"),
    AdvisoryFlag.INPUT_STALE: Alarm(
        Severity.WARN, "an input is older than its staleness limit",
        "check the named input's feed"),
    AdvisoryFlag.STAMP_OUT_OF_ORDER: Alarm(
        Severity.WARN, "an input's stamp is out of order or too far ahead (or its stamps were just "
        "resynchronised)",
        "check the clocks of the rig's data feeds"),
    AdvisoryFlag.SURVEY_MD_BACKWARDS: Alarm(
        Severity.WARN, "a survey station's md does not increase on the last one; the station is refused",
        "check the survey list for a repeated or mistyped station"),
    AdvisoryFlag.INPUT_RATE_HIGH: Alarm(
        Severity.WARN, "an input arrives faster than the advisor's rate limit",
        "check the feed's configuration (a loop or a burst)"),
    AdvisoryFlag.CALIBRATION_OUTLIER: Alarm(
        Severity.WARN, "the newest survey disagrees with the twin's projection beyond its gate; it was not "
        "learnt from",
        "check the survey; if it is good, the hole is not responding as modelled"),
    AdvisoryFlag.SURVEY_REJECTED: Alarm(
        Severity.WARN, "survey quality control refused a station (named in the reasons); the twin did not "
        "learn from it",
        "check the survey list for a repeated, projected or mistyped station"),
    AdvisoryFlag.STEERING_NO_RESPONSE: Alarm(
        Severity.WARN, "the tool is not responding: the surveys disagree with the commanded steering",
        "check the tool (downlinks, pads, ratio) before steering on the advice"),
    AdvisoryFlag.OFF_PLAN: Alarm(
        Severity.WARN, "the projection at the bit leaves the well plan by more than its limit in sigma",
        "steer the advised arc back to the plan"),
    AdvisoryFlag.OUT_OF_FIELD_RANGE: Alarm(
        Severity.INFO, "a governing number is outside the field ranges the model was verified on "
        "(Table 5 of the thesis)",
        "none needed: trust the calibrated twin (it learns from the surveys) over the physics alone"),
    AdvisoryFlag.CALIBRATION_APPROXIMATE: Alarm(
        Severity.INFO, "the calibration update was approximate: the samples had no bit depth, those "
        "between the survey stamps were used",
        "none needed: the next surveys refine it"),
})

SEVERITY: Mapping[AdvisoryFlag, Severity] = MappingProxyType({f: a.severity for f, a in ALARMS.items()})


def _mask(severity: Severity) -> int:
    out = 0
    for flag, sev in SEVERITY.items():
        if sev == severity:
            out |= int(flag)
    return out


ERROR_MASK = _mask(Severity.ERROR)  # the flags that make an advisory an ERROR
WARN_MASK = _mask(Severity.WARN)  # the flags that make it a WARN (with no ERROR flag)
# Bits with no entry in ALARMS count as WARN: a flag nobody classified never hides as OK.
_UNCLASSIFIED_MASK = ~(ERROR_MASK | WARN_MASK | _mask(Severity.INFO))


def status_of(flags: int) -> Status:
    """The status of an advisory with these flags: its worst raised flag's severity."""
    if flags & ERROR_MASK:
        return Status.ERROR
    if flags & (WARN_MASK | _UNCLASSIFIED_MASK):
        return Status.WARN
    return Status.OK


def status_column(flags: Any) -> Any:
    """:func:`status_of` for a column of flags (an integer array): the status levels (uint8)."""
    f = np.asarray(flags, dtype=np.int64)
    return np.where((f & ERROR_MASK) != 0, int(Status.ERROR),
                    np.where((f & (WARN_MASK | _UNCLASSIFIED_MASK)) != 0, int(Status.WARN),
                             int(Status.OK))).astype(np.uint8)


def worst_severity(flags: int) -> Severity | None:
    """The worst severity among the raised flags (None: no flag raised)."""
    worst: Severity | None = None
    for flag, sev in SEVERITY.items():
        if flags & flag and (worst is None or sev > worst):
            worst = sev
    return worst


# -- the alarm block of a replay's summary -----------------------------------------------------

WARN_FRACTION_TARGET = 0.20  # at most this share of the advisories WARN
SWITCHES_PER_10M_TARGET = 1.0  # no flag switching on or off more than this often per 10 m, on average
SWITCH_COURSE_M = 10.0  # m: the course length switches are counted over


def alarm_block(flags: Any, status: Any, md_m: Any) -> dict[str, Any]:
    """The alarm figures of a sequence of advisories (in publication order).

    ``flags``/``status`` are the advisories' masks and status levels, ``md_m`` the md of each
    (the bit depth, else the survey md; NaN unknown). Gives the share of advisories per status
    and per flag, the share of the hole drilled (the deepest md's advance) under each status,
    and per flag its switches (on or off, from off before the first advisory) per
    :data:`SWITCH_COURSE_M` of the md range the advisories span, with the targets.
    """
    f = np.asarray(flags, dtype=np.int64)
    s = np.asarray(status, dtype=np.int64)
    md = np.asarray(md_m, dtype=np.float64)
    n = int(f.shape[0])
    known = md[np.isfinite(md)]
    span_m = float(known.max() - known.min()) if known.size else 0.0
    per_status = {st.name: (float(np.count_nonzero(s == int(st))) / n if n else 0.0) for st in Status}
    # the hole drilled between two advisories was drilled under the first one
    hole = np.fmax.accumulate(md) if n else md
    step = np.zeros(n)
    if n > 1:
        step[1:] = np.nan_to_num(np.diff(hole), nan=0.0)
    drilled = float(step.sum())
    under = np.roll(s, 1)
    per_drilled = {st.name: (float(step[under == int(st)].sum()) / drilled if drilled > 0.0 else 0.0)
                   for st in Status}
    per_flag: dict[str, dict[str, Any]] = {}
    for flag in AdvisoryFlag:
        if not flag.value or flag.name is None:
            continue
        on = (f & int(flag)) != 0
        raised = int(np.count_nonzero(on))
        switches = int(np.count_nonzero(on[1:] != on[:-1])) + int(bool(n and on[0]))
        if not raised:
            continue
        per_flag[flag.name] = {
            "severity": SEVERITY[flag].name if flag in SEVERITY else "WARN",
            "fraction": raised / n,
            "switches": switches,
            "switches_per_10m": switches / span_m * SWITCH_COURSE_M if span_m > 0.0 else math.inf,
        }
    worst = max((v["switches_per_10m"] for v in per_flag.values()), default=0.0)
    return {
        "advisories": n,
        "md_span_m": span_m,
        "status_fraction": per_status,
        "drilled_m": drilled,
        "status_fraction_of_drilled": per_drilled,
        "flags": per_flag,
        "targets": {
            "warn_fraction_max": WARN_FRACTION_TARGET,
            "switches_per_10m_max": SWITCHES_PER_10M_TARGET,
            "warn_fraction_met": per_status["WARN"] <= WARN_FRACTION_TARGET,
            "switches_met": worst <= SWITCHES_PER_10M_TARGET,
        },
    }


# -- hysteresis: a flag raised by a value near its limit does not switch on every sample --------

HOLD_BAND_FRACTION = 0.05  # of the limit: a raised flag is held while its value is this close inside
CLEAR_RUN_M = 1.0  # m drilled: ... and clears once the value has stayed further inside over this md


def _beyond_high(value: Any, limit: Any) -> Any:
    """How far ``value`` is beyond a high limit, as a share of the limit (> 0: beyond)."""
    return ops.divide(value - limit, ops.absolute(limit), NAN)


def _beyond_low(value: Any, limit: Any) -> Any:
    """How far ``value`` is below a low limit, as a share of the limit (> 0: beyond)."""
    return ops.divide(limit - value, ops.absolute(limit), NAN)


def _beyond_range(value: Any, low: float, high: float) -> Any:
    """How far ``value`` is outside [low, high], as a share of the limit it crosses (a zero low
    limit is never crossed from above)."""
    up = _beyond_high(value, high)
    if low == 0.0:
        return up
    return _larger(up, _beyond_low(value, low))


def _larger(a: Any, b: Any) -> Any:
    """The larger of two shares, NaN if either is (floats or arrays)."""
    if ops.is_array(a) or ops.is_array(b):
        return np.maximum(a, b)
    return a if a != a or a >= b else b


def point_excess(model: StationaryModel, pi: Any, pi_c: Any, tilt: Any, force_n: Any,
                 phi: Any) -> dict[AdvisoryFlag, Any]:
    """Per flag of :data:`HELD_FLAGS`, how far the operating point is beyond that flag's limit,
    as a share of the limit (> 0: beyond; floats or arrays).

    The limits are the model's validity tests (:data:`bha_advisor.model.dimensional.POINT_CHECKS`):
    W <= G1, |beta| > MAX_SMALL_BETA_RAD, Pi_c >= pi^2 Upsilon, |F| > the tool's force, and the
    field ranges of the operating point's numbers (Pi, Pi_c, Psi, |Phi|).
    """
    field: Any = None
    for name, value in (("pi", pi), ("pi_c", pi_c), ("psi", ops.divide(pi_c, model.upsilon, NAN)),
                        ("abs_phi", ops.absolute(phi))):
        rng = FIELD_RANGES[name]
        e = _beyond_range(value, rng.low, rng.high)
        field = e if field is None else _larger(field, e)
    return {
        AdvisoryFlag.WOB_AT_OR_BELOW_G1: _beyond_low(pi, model.gamma1),
        AdvisoryFlag.LARGE_BIT_ANGLE: _beyond_high(tilt, MAX_SMALL_BETA_RAD),
        AdvisoryFlag.BUCKLING: _beyond_high(pi_c, EULER_BUCKLING_FACTOR * model.upsilon),
        AdvisoryFlag.FORCE_BEYOND_LIMIT: _beyond_high(ops.absolute(force_n), model.force_max_n),
        AdvisoryFlag.OUT_OF_FIELD_RANGE: field,
    }


HELD_FLAGS = (AdvisoryFlag.WOB_AT_OR_BELOW_G1, AdvisoryFlag.LARGE_BIT_ANGLE, AdvisoryFlag.BUCKLING,
              AdvisoryFlag.FORCE_BEYOND_LIMIT, AdvisoryFlag.OUT_OF_FIELD_RANGE)
HELD_MASK = int(sum(int(f) for f in HELD_FLAGS))
HELD_WORDS: Mapping[AdvisoryFlag, str] = MappingProxyType({
    AdvisoryFlag.WOB_AT_OR_BELOW_G1: "weight on bit at or below G1",
    AdvisoryFlag.LARGE_BIT_ANGLE: "bit tilt beyond the small-angle model",
    AdvisoryFlag.BUCKLING: "weight on bit at the buckling load",
    AdvisoryFlag.FORCE_BEYOND_LIMIT: "steering force beyond the tool's rating",
    AdvisoryFlag.OUT_OF_FIELD_RANGE: "outside the verified field range",
})


def held_reasons(held: int) -> list[str]:
    """The reasons of the flags held by the hysteresis (their value is back inside the limit)."""
    band = f"{HOLD_BAND_FRACTION * 100:g} %"
    return [f"{HELD_WORDS[f]}: held (back inside the limit by less than {band}, or for less than "
            f"{CLEAR_RUN_M:g} m drilled)" for f in HELD_FLAGS if held & int(f)]


# The shares beyond each held flag's limit (:func:`point_excess`), or a function giving them.
Excess = Mapping[AdvisoryFlag, Any] | Callable[[], Mapping[AdvisoryFlag, Any] | None] | None


class AlarmHold:
    """The hysteresis of :data:`HELD_FLAGS`, one state per advisor (the node's and the replay's).

    A flag is raised as soon as the model raises it. Once raised, it stays raised (held) while
    its value is within :data:`HOLD_BAND_FRACTION` of the limit on the inside, and clears when
    its value has stayed further inside than that over :data:`CLEAR_RUN_M` of hole drilled
    (the deepest bit depth so far). Without a bit depth the band alone holds it; a row with no
    value (no prediction) clears it at once. :meth:`step` takes one advisory,
    :meth:`columns` a column of them in order: the same state machine.
    """

    __slots__ = ("hole_m", "on", "run_from_m")

    def __init__(self) -> None:
        self.on = 0  # the flags held or raised at the last row
        self.run_from_m = dict.fromkeys(HELD_FLAGS, NAN)  # drilled md where the clearing run began
        self.hole_m = NAN  # the deepest md so far

    def step(self, flags: int, excess: Excess, md_m: float) -> int:
        """The flags held (to be added to ``flags``) at one advisory with the bit at ``md_m``
        (NaN: unknown); ``excess`` is :func:`point_excess` or a function giving it, called only
        when a flag is to be judged (None: no prediction)."""
        if md_m == md_m and not md_m <= self.hole_m:  # a NaN md leaves the hole as it is
            self.hole_m = md_m
        raw = flags & HELD_MASK
        if not self.on & ~raw:  # nothing raised before that the model does not raise now
            for f in HELD_FLAGS:
                self.run_from_m[f] = NAN
            self.on = raw
            return 0
        shares = excess() if callable(excess) else excess
        hole = self.hole_m
        held = 0
        for f in HELD_FLAGS:
            bit = int(f)
            if raw & bit or not self.on & bit:
                self.run_from_m[f] = NAN
                continue
            e = NAN if shares is None else float(shares[f])
            if e > -HOLD_BAND_FRACTION:  # within the band: held, the run starts again
                self.run_from_m[f] = NAN
                held |= bit
                continue
            if e != e:  # no value: nothing to hold
                self.run_from_m[f] = NAN
                continue
            start = self.run_from_m[f]
            if start != start:
                start = self.run_from_m[f] = hole
            if hole - start < CLEAR_RUN_M:  # NaN (no bit depth): clears
                held |= bit
            else:
                self.run_from_m[f] = NAN
        self.on = raw | held
        return held

    def columns(self, flags: Any, excess: Excess, md_m: Any) -> Any:
        """:meth:`step` over a column of advisories in order: the held flags of each (int64)."""
        f = np.asarray(flags, dtype=np.int64)
        n = f.shape[0]
        md = np.asarray(md_m, dtype=np.float64)
        hole = np.fmax.accumulate(np.concatenate([[self.hole_m], md]))[1:]
        held = np.zeros(n, np.int64)
        if n == 0:
            return held
        idx = np.arange(n)
        shares: Mapping[AdvisoryFlag, Any] | None = None
        for fl in HELD_FLAGS:
            bit = int(fl)
            raw = (f & bit) != 0
            on0 = bool(self.on & bit)
            if not on0 and not raw.any():
                continue
            if shares is None:
                shares = excess() if callable(excess) else excess
            e = (np.full(n, NAN) if shares is None
                 else np.broadcast_to(np.asarray(shares[fl], np.float64), (n,)))
            near = ~raw & (e > -HOLD_BAND_FRACTION)
            void = ~raw & np.isnan(e)
            inside = ~raw & ~near & ~void
            # the start of the run of "inside" rows each row belongs to, and its drilled md
            start = np.maximum.accumulate(np.where(~inside, idx, -1)) + 1
            start_md = hole[np.minimum(start, n - 1)]
            carry = self.run_from_m[fl]
            if on0 and carry == carry:
                start_md = np.where(start == 0, carry, start_md)
            clear = void | (inside & ~((hole - start_md) < CLEAR_RUN_M))
            last_raise = np.maximum.accumulate(np.where(raw, idx, -1 if on0 else -3))
            last_clear = np.maximum.accumulate(np.where(clear, idx, -2))
            on = last_raise > last_clear
            held |= np.where(on & ~raw, bit, 0)
            if on[-1] and inside[-1]:
                self.run_from_m[fl] = float(start_md[-1])
            else:
                self.run_from_m[fl] = NAN
            self.on = (self.on & ~bit) | (bit if on[-1] else 0)
        self.hole_m = float(hole[-1])
        return held


def block_excess(model: StationaryModel, n: int, rows: Any, valid: Any, pi: Any, pi_c: Any, tilt: Any,
                 force_n: Any, phi: Any) -> dict[AdvisoryFlag, Any]:
    """:func:`point_excess` of the operating points at ``rows`` of a column of ``n`` advisories
    (NaN at the other rows, and where not ``valid``: no prediction)."""
    out: dict[AdvisoryFlag, Any] = {}
    for flag, e in point_excess(model, pi, pi_c, tilt, force_n, phi).items():
        col = np.full(n, NAN)
        col[rows] = np.where(valid, e, NAN)
        out[flag] = col
    return out


def severity_table() -> str:
    """The Markdown table of every flag's severity, meaning and action, in the order of gravity
    (docs/limits.md holds it; tests/test_alarms.py checks the two agree)."""
    lines = ["| flag | severity | status | meaning | action |", "|---|---|---|---|---|"]
    order = sorted(ALARMS.items(), key=lambda kv: (-int(kv[1].severity), int(kv[0])))
    for flag, a in order:
        lines.append(f"| `{flag.name}` | {a.severity.name} | {STATUS_OF_SEVERITY[a.severity].name} | "
                     f"{a.meaning} | {a.action} |")
    return "\n".join(lines)
