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
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np

from bha_advisor.model.validity import ValidityFlag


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
