"""The continuous inclination sample: one MWD reading while drilling (not a survey station).

MWD continuous inclination (and azimuth) arrives every 0.2-1 m of hole, much denser and
noisier than the surveys, and is read by a sensor some metres behind the bit: ``md_m`` is
the sensor's depth at the reading, never the bit's.

:class:`ContinuousConfig` is how the twin takes the readings (``continuous.*`` parameters);
:func:`judge_reading` is the one home of the rules a reading must pass before the twin uses
it (pure, no state changed): a valid stamp after the last kept reading, finite values in
range, at least ``min_spacing_m`` of sensor depth beyond the last kept reading (the rate
limit: a 1 kHz stream costs one comparison per reading and nothing is held), not further ahead
than the bit can drill since the last kept reading or survey (the advisor's depth rule of
:mod:`bha_advisor.twin.limits`), and not a spike (an inclination further from its reference,
the last kept reading or the last survey, than ``spike_deg`` plus
:data:`MAX_CONTINUOUS_DLS_DEG_PER_30M` times the distance). :data:`CONTINUOUS_RESYNC_AFTER`
readings in a row far behind the last kept one make the newest the new reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bha_advisor.errors import InvalidInputError
from bha_advisor.twin.limits import (
    DEPTH_JUMP_SLACK_M,
    IMPLAUSIBLE_DEPTH,
    MAX_MD_M,
    MAX_PLAUSIBLE_ROP_M_PER_H,
    max_drilled_m,
)
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M, NS_PER_S, RAD_PER_DEG
from bha_advisor.well.geometry import wrap_angle

# deg/30 m: no hole curves faster between a reference and a reading (about twice the rating of
# the strongest point-the-bit tools); with spike_deg it is a reading's allowance from its reference.
MAX_CONTINUOUS_DLS_DEG_PER_30M = 10.0
CONTINUOUS_MODES = ("assimilate", "off")
# Readings in a row this far behind the last kept one after which the newest is the new
# reference (a wrong reference cannot stop the readings for the rest of the well).
CONTINUOUS_RESYNC_AFTER = 10
TWO_PI = 2.0 * math.pi

# The verdicts of a reading (the keys of the twin's counts, in summary.json).
USED = "kept"
LEFT_STAMP = "left out: stamp invalid"
LEFT_ORDER = "left out: stamp not after the last kept reading (out of order)"
LEFT_VALUE = "left out: md or inclination not a number in range"
LEFT_DENSE = "dropped: within continuous.min_spacing_m of the last kept reading, or behind it (rate limit)"
LEFT_BEHIND = "not used: behind the last survey station"
LEFT_SPIKE = "left out: spike"
LEFT_JUMP = "left out: md further ahead than the bit can drill (implausible depth jump)"
LEFT_BACK = "left out: md more than the slack behind the last kept reading"
RESYNC = "kept as the new depth reference"
LEFT_OFF = "not used: continuous.mode off or calibration off"
AZIMUTH_DROPPED = "azimuth not used (not a number in [0, 360) deg, or a spike)"


@dataclass(frozen=True, slots=True)
class ContinuousInclinationSample:
    """Inclination (rad) and azimuth (rad, NaN when the reading has none) at the sensor's md (m)."""

    stamp_ns: int
    md_m: float
    inclination_rad: float
    azimuth_rad: float = math.nan
    stamp_problem: str = ""  # set by the conversion: a header stamp out of range (rejected)


@dataclass(frozen=True)
class ContinuousConfig:
    """How the twin assimilates continuous readings (docs/twin.md, "Continuous inclination").

    ``inclination_sigma_deg``/``azimuth_sigma_deg`` are the readings' own noise (inclination,
    cross-axial direction: the azimuth sigma is it over sin(inclination)). MWD continuous
    readings are noisier than surveys (0.2-0.3 deg by tool specifications); the defaults are
    what the Volve F-9 A 12 1/4 in readings showed (normalised innovations of RMS 1.0 at 0.5
    and 3 deg; the azimuth is read while rotating, near the magnetic collars). One observation
    spans at least ``interval_m`` of sensor depth (two readings, the interval-mean rule of the
    surveys).
    """

    mode: str = "assimilate"
    inclination_sigma_deg: float = 0.5
    azimuth_sigma_deg: float = 3.0
    interval_m: float = 10.0
    min_spacing_m: float = 0.1
    spike_deg: float = 5.0

    def __post_init__(self) -> None:
        if self.mode not in CONTINUOUS_MODES:
            raise InvalidInputError("continuous.mode", self.mode, f"one of {', '.join(CONTINUOUS_MODES)}")
        for name in ("inclination_sigma_deg", "azimuth_sigma_deg", "interval_m", "min_spacing_m",
                     "spike_deg"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise InvalidInputError(f"continuous.{name}", v, "> 0 and finite")

    @property
    def inclination_sigma_rad(self) -> float:
        return self.inclination_sigma_deg * RAD_PER_DEG

    @property
    def cross_axial_sigma_rad(self) -> float:
        return self.azimuth_sigma_deg * RAD_PER_DEG


@dataclass(frozen=True, slots=True)
class Reading:
    """A reading as the twin keeps it: stamp (ns), sensor md (m), inclination, azimuth (rad; NaN: none)."""

    stamp_ns: int
    md_m: float
    inclination_rad: float
    azimuth_rad: float


@dataclass(frozen=True, slots=True)
class Verdict:
    """What :func:`judge_reading` says of one reading.

    ``outcome`` is one of the verdict texts above; ``reading`` the reading to keep (None when
    left out; its azimuth NaN when that was dropped); ``reason`` the text an advisory carries
    for it ("" for a reading kept whole or not used without fault); ``note_kind``: "rejected"
    (FLAG_INPUT_REJECTED), "rate" (FLAG_INPUT_RATE_HIGH) or "".
    """

    outcome: str
    reading: Reading | None = None
    reason: str = ""
    note_kind: str = ""
    azimuth_dropped: bool = False


def _deg(rad: float) -> str:
    return f"{rad * DEG_PER_RAD:.6g}"


def allowance_rad(spike_deg: float, distance_m: float) -> float:
    """How far (rad) a reading may be from a reference ``distance_m`` away before it is a spike."""
    return (spike_deg + MAX_CONTINUOUS_DLS_DEG_PER_30M * abs(distance_m) / DLS_COURSE_30M_M) * RAD_PER_DEG


def judge_reading(s: ContinuousInclinationSample, cfg: ContinuousConfig, last: Reading | None,
                  survey: tuple[float, float, float, int] | None, behind_run: int = 0) -> Verdict:
    """The verdict on one reading, given the last kept reading, the last survey station (md,
    inclination, azimuth, stamp) and how many readings in a row were left out as behind the
    last kept one; nothing is changed. Never raises on any float or stamp."""
    name = "continuous_inclination"
    if s.stamp_problem:
        return Verdict(LEFT_STAMP, None, f"{s.stamp_problem}: reading left out", "rejected")
    if s.stamp_ns < 0:
        return Verdict(LEFT_STAMP, None, f"{name}.header.stamp={s.stamp_ns} ns is negative: reading left out",
                       "rejected")
    md, inc = s.md_m, s.inclination_rad
    if not (0.0 <= md <= MAX_MD_M):  # NaN fails too
        return Verdict(LEFT_VALUE, None, f"{name}.md_m={md:.6g} m is not a depth in [0, {MAX_MD_M:.6g}] m: "
                       "reading left out", "rejected")
    if not (0.0 <= inc <= math.pi):
        return Verdict(LEFT_VALUE, None,
                       f"{name}.inclination_rad={inc:.6g} is not in [0, pi]: reading left out", "rejected")
    if last is not None and s.stamp_ns <= last.stamp_ns:
        return Verdict(LEFT_ORDER, None, f"{name}.header.stamp={s.stamp_ns} ns is not after the last kept "
                       f"reading's {last.stamp_ns} ns (out of order): reading left out", "rejected")
    depth_ref = (last.md_m, last.stamp_ns, "the last kept reading") if last is not None else (
        None if survey is None else (survey[0], survey[3], "the last survey"))
    if depth_ref is not None:
        ahead = md - depth_ref[0]
        elapsed_s = (s.stamp_ns - depth_ref[1]) / NS_PER_S
        allowed = max_drilled_m(elapsed_s)
        if ahead > allowed:
            return Verdict(LEFT_JUMP, None, (
                f"{name}.md_m={md:.6g} m is {ahead:.6g} m beyond {depth_ref[2]} ({depth_ref[0]:.6g} m), more "
                f"than the {allowed:.6g} m drillable in {elapsed_s:.6g} s at {MAX_PLAUSIBLE_ROP_M_PER_H:g} "
                f"m/h: {IMPLAUSIBLE_DEPTH} jump; reading left out"), "rejected")
    if last is not None and md < last.md_m - DEPTH_JUMP_SLACK_M:
        text = (f"{name}.md_m={md:.6g} m is more than {DEPTH_JUMP_SLACK_M:g} m behind the last kept reading "
                f"({last.md_m:.6g} m)")
        if behind_run + 1 >= CONTINUOUS_RESYNC_AFTER:
            return Verdict(RESYNC, Reading(s.stamp_ns, md, inc, math.nan), (
                f"{text}: taken as the new depth reference after {behind_run + 1} such readings in a row "
                f"(CONTINUOUS_RESYNC_AFTER = {CONTINUOUS_RESYNC_AFTER})"), "rejected")
        return Verdict(LEFT_BACK, None, f"{text}: reading left out", "rejected")
    if last is not None and md < last.md_m + cfg.min_spacing_m:
        return Verdict(LEFT_DENSE, None, f"{name}: readings within continuous.min_spacing_m = "
                       f"{cfg.min_spacing_m:g} m of sensor depth beyond the last kept one (or behind it) are "
                       "dropped (rate limit)", "rate")
    if survey is not None and md < survey[0]:
        return Verdict(LEFT_BEHIND)
    ref = (last.md_m, last.inclination_rad, last.azimuth_rad) if last is not None and (
        survey is None or last.md_m >= survey[0]) else survey
    azi = s.azimuth_rad
    bad_azimuth = not (0.0 <= azi < TWO_PI) and azi == azi
    if bad_azimuth:
        azi = math.nan
    if ref is not None:
        limit = allowance_rad(cfg.spike_deg, md - ref[0])
        if abs(inc - ref[1]) > limit:
            what = "the last kept reading" if last is not None and ref[0] == last.md_m else "the last survey"
            return Verdict(LEFT_SPIKE, None, (
                f"{name}.inclination_rad={inc:.6g} ({_deg(inc)} deg) at md {md:.6g} m is "
                f"{_deg(abs(inc - ref[1]))} deg from {what} ({_deg(ref[1])} deg at {ref[0]:.6g} m), "
                f"beyond {_deg(limit)} deg "
                f"(continuous.spike_deg + {MAX_CONTINUOUS_DLS_DEG_PER_30M:g} deg/30 m over the distance): "
                "spike, not assimilated"), "rejected")
        if azi == azi and ref[2] == ref[2]:
            sin_mean = math.sin(0.5 * (inc + ref[1]))
            if abs(wrap_angle(azi - ref[2])) * sin_mean > limit:
                azi, bad_azimuth = math.nan, True
    dropped = bad_azimuth
    return Verdict(USED, Reading(s.stamp_ns, md, inc, azi), "", "", dropped)
