"""From surveys and a mapped log to the input samples of the advisor (the bag: :mod:`.importer`).

**Time base.** A time-indexed log keeps its own stamps. A depth-indexed log (the usual
drilling log) has none, so a clock is derived from the rate of penetration: t(md) is the
sum of d(md) / ROP over the log rows, from the map's ``start_utc`` at the first row; a ROP
below ``min_rop_m_per_h`` (default 1 m/h) or missing holds the last valid value (the first
rows use the floor). The stamps are a reconstruction, not the rig clock.

**Rows.** With the map's ``sort_rows: true`` the rows of a depth-indexed log are first
sorted by md (stable), for files that concatenate several logs. One WeightOnBit per row
with a finite WOB, bit depth = the row's md; a negative WOB (a zeroing offset of the
hookload sensor) is clipped to 0; rows without md, with a depth below the deepest one so
far (depth-indexed) or a time not after the last one (time-indexed) are skipped. Every
skip, clip and sort is counted in the report.

**Surveys.** Each station is published when the bit has drilled ``sensor_to_bit_m`` past
it (the MWD sensor reaches the station), stations above the log at the start; the last
station above the log is the tie-in, earlier ones are left out; stations below the md
range are left out.

**Steering.** From a steering table (:mod:`.steering_table`: md, ratio, toolface), from
the log when a ``steer_force`` or ``steer_ratio`` field is mapped (with ``toolface`` if
mapped), or else none: the log has no RSS settings and a zero force is published every
``steer_period_s``, which the report says. A ratio becomes the model's force by
:mod:`bha_advisor.model.rss_command` (r × the params' ``actuator.force_max_n``). A table's
setting holds from the time the bit first reaches its md (the log's depth -> time, as for the
surveys) until the next row's; it is published at that time and repeated every
``steer_period_s``, so the command is never stale. Above the first row, and from a row whose
setting is not recorded, a zero force with no toolface is published, as for a log without
settings.

**Continuous inclination.** When a ``continuous_inclination`` field is mapped (with
``continuous_azimuth`` if the log has it), each row's reading becomes a
ContinuousInclinationSample at the row's time, at the sensor's depth (the row's md minus
``continuous_sensor_to_bit_m``), after the checks of :mod:`.continuous` (range, density,
held values, spikes; each left-out reading counted by reason).

At equal stamps the order is WOB, steering, survey, continuous inclination (1, 2 and 3 ns
offsets).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from bha_advisor.errors import InvalidInputError
from bha_advisor.importers.common import FloatArray, SurveyList, check_stamps
from bha_advisor.importers.continuous import check_against_surveys, clean_continuous, describe
from bha_advisor.importers.mapping import MISSING_NS, LogChannels, LogMap
from bha_advisor.importers.steering_table import SteeringTable
from bha_advisor.model.rss_command import command_force_n, full_command_force_n
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.twin.limits import MAX_MD_M
from bha_advisor.twin.samples_continuous import ContinuousInclinationSample
from bha_advisor.units import DLS_COURSE_30M_M, NS_PER_S, RAD_PER_DEG

Sample = WobSample | SteeringSample | SurveySample | ContinuousInclinationSample
MIN_MD_M = -100.0  # m: above the rig floor by more than this is not a bit depth
MAX_STEERING_MESSAGES = 5_000_000  # zero steering placeholders (about a minute of writing): beyond, refuse
STEER_STAMP_OFFSET_NS = 1  # steering after a WOB of the same stamp
SURVEY_STAMP_OFFSET_NS = 2  # survey after both
CONTINUOUS_STAMP_OFFSET_NS = 3  # continuous inclination after the three
NO_CONTINUOUS = "none in the log"


@dataclass(frozen=True)
class ImportReport:
    """What an import produced and what it left out (counted, by reason)."""

    md_from_m: float
    md_to_m: float
    wob_messages: int
    survey_messages: int
    steering_messages: int
    duration_s: float
    time_base: str
    steering: str
    used: Mapping[str, str] = field(default_factory=dict)
    skipped: Mapping[str, int] = field(default_factory=dict)
    continuous_messages: int = 0
    continuous: str = NO_CONTINUOUS  # how the continuous inclination was read (NO_CONTINUOUS)

    def lines(self) -> list[str]:
        """Human-readable summary lines."""
        readings = (f", {self.continuous_messages} continuous inclination ({self.continuous})"
                    if self.continuous != NO_CONTINUOUS else "")
        out = [f"MD {self.md_from_m:.1f}-{self.md_to_m:.1f} m: {self.wob_messages} WOB, "
               f"{self.survey_messages} surveys, {self.steering_messages} steering ({self.steering})"
               + readings,
               f"time base: {self.time_base}, {self.duration_s / 3600:.2f} h",
               "columns: " + ", ".join(f"{k} = {v}" for k, v in self.used.items())]
        if self.skipped:
            out.append("skipped or flagged (counted): "
                       + ", ".join(f"{v} {k}" for k, v in sorted(self.skipped.items())))
        return out


def _count(skipped: dict[str, int], key: str, n: int) -> None:
    if n:
        skipped[key] = skipped.get(key, 0) + n


SAMPLE_CHUNK = 65_536  # samples made at a time while iterating (Python objects only for these)


@dataclass(frozen=True)
class SampleColumns:
    """The samples of a bag as columns: WOB, steering, survey and continuous inclination
    streams, and their stamp order.

    Iterating yields the samples (:class:`WobSample`, :class:`SteeringSample`,
    :class:`SurveySample`, :class:`ContinuousInclinationSample`) in stamp order, made a chunk
    at a time, so a long log costs its
    columns (about 50 bytes a row), not a Python object per sample.
    """

    stamp_ns: npt.NDArray[np.int64]  # the WOB, steering, survey and continuous stamps, in that order
    wob_n: FloatArray
    wob_md_m: FloatArray
    steer_force_n: FloatArray
    steer_toolface_rad: FloatArray
    survey: FloatArray  # (n, 3): md (m), inclination (rad), azimuth (rad)
    order: npt.NDArray[np.int64]  # into stamp_ns, stable by stamp
    continuous: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))  # (n, 3): sensor md, inc, azi

    def __len__(self) -> int:
        return len(self.order)

    def __iter__(self) -> Iterator[Sample]:
        n_wob = len(self.wob_n)
        n_steer = len(self.steer_force_n)
        n_survey = len(self.survey)
        for lo in range(0, len(self.order), SAMPLE_CHUNK):
            chunk = self.order[lo:lo + SAMPLE_CHUNK]
            for j, st in zip(chunk.tolist(), self.stamp_ns[chunk].tolist(), strict=True):
                if j < n_wob:
                    yield WobSample(st, float(self.wob_n[j]), float(self.wob_md_m[j]))
                elif j < n_wob + n_steer:
                    k = j - n_wob
                    yield SteeringSample(st, float(self.steer_force_n[k]), float(self.steer_toolface_rad[k]))
                elif j < n_wob + n_steer + n_survey:
                    m, inc, azi = self.survey[j - n_wob - n_steer].tolist()
                    yield SurveySample(st, m, inc, azi)
                else:
                    m, inc, azi = self.continuous[j - n_wob - n_steer - n_survey].tolist()
                    yield ContinuousInclinationSample(st, m, inc, azi)


def _rop_clock(md: FloatArray, rop_m_per_s: FloatArray, floor_m_per_s: float) -> tuple[
        npt.NDArray[np.bool_], FloatArray]:
    """Which rows of a depth-ordered run the ROP clock keeps, and their time (s from the first).

    A row shallower than the deepest before it is dropped; the ROP of a row is its own if
    finite and at least the floor, else the last such ROP of a kept row before it (the floor
    before any). t is the running sum of d(md) / ROP.
    """
    keep = md >= np.maximum.accumulate(md)
    m = md[keep]
    r = rop_m_per_s[keep]
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(r) & (r >= floor_m_per_s)
    last = np.maximum.accumulate(np.where(valid, np.arange(len(r)), -1))
    rop = np.where(last >= 0, r[np.maximum(last, 0)], floor_m_per_s)
    step = np.diff(m, prepend=m[:1]) / rop
    return keep, np.cumsum(step)


def _steer_grid_ns(times_s: FloatArray, t0_ns: int, period_s: float) -> npt.NDArray[np.int64]:
    """Stamps every ``period_s`` over the time base (steering placeholders or a held setting)."""
    n_steer = int(times_s[-1] // period_s) + 1
    if n_steer > MAX_STEERING_MESSAGES:
        raise InvalidInputError("steer_period_s", period_s,
                                f"at most {MAX_STEERING_MESSAGES} steering messages",
                                f"the time base spans {times_s[-1] / 3600:.0f} h; raise steer_period_s "
                                "or check the ROP column")
    offsets_ns = np.rint(np.arange(n_steer) * period_s * NS_PER_S).astype(np.int64)
    stamps: npt.NDArray[np.int64] = t0_ns + offsets_ns + STEER_STAMP_OFFSET_NS
    return stamps


def _table_steering(table: SteeringTable, row_md: FloatArray, times_s: FloatArray, t0_ns: int,
                    period_s: float, force_max_n: float, skipped: dict[str, int]) -> tuple[
        npt.NDArray[np.int64], FloatArray, FloatArray, str]:
    """The steering samples of a table: each setting at the time the bit first reaches its md,
    and the setting in effect at the bit's depth every ``period_s`` (see the module docstring)."""
    deepest = np.maximum.accumulate(row_md)
    table_md = np.array([r.md_m for r in table.rows])
    reached = (table_md > row_md[0]) & (table_md <= deepest[-1])
    _count(skipped, "steering row below the log (not reached)", int((table_md > deepest[-1]).sum()))
    switch_s = times_s[np.searchsorted(deepest, table_md[reached], side="left")]
    grid_ns = _steer_grid_ns(times_s, t0_ns, period_s)
    switch_ns = t0_ns + np.rint(switch_s * NS_PER_S).astype(np.int64) + STEER_STAMP_OFFSET_NS
    stamps = np.sort(np.concatenate([grid_ns, switch_ns]), kind="stable")
    at_s = (stamps - STEER_STAMP_OFFSET_NS - t0_ns) / NS_PER_S
    bit_md = deepest[np.maximum(np.searchsorted(times_s, at_s, side="right") - 1, 0)]
    which = np.searchsorted(table_md, bit_md, side="right") - 1
    force = np.zeros(len(stamps))
    toolface = np.full(len(stamps), math.nan)
    for k, row in enumerate(table.rows):
        if row.command is not None:
            sel = which == k
            force[sel] = command_force_n(row.command, force_max_n)
            toolface[sel] = row.command.toolface_rad
    n_set = sum(r.command is not None for r in table.rows)
    text = (f"steering table {table.source}: {len(table.rows)} rows ({n_set} settings, "
            f"{len(table.rows) - n_set} not recorded: 0 N), each held from its md and repeated every "
            f"{period_s:g} s; ratio x actuator.force_max_n {force_max_n:g} N")
    return stamps, force, toolface, text


def build_samples(surveys: SurveyList, log: LogChannels, lmap: LogMap, *, md_from_m: float = -math.inf,
                  md_to_m: float = math.inf, force_max_n: float | None = None,
                  steering: SteeringTable | None = None) -> tuple[SampleColumns, ImportReport]:
    """The time-ordered samples of a bag (see the module docstring) and the report.

    Raises:
        InvalidInputError: no log row in the md range, a steering ratio or table without a
            force limit, a steering table beside a mapped steering column,
            a time base whose stamps a ROS Time cannot hold (naming the map's ``start_utc`` or
            the log's time column).
    """
    skipped = dict(log.skipped)
    for reason, count in surveys.skipped.items():
        _count(skipped, f"survey: {reason}", count)
    md = log.md_m
    n = len(md)
    keep = np.isfinite(md)
    _count(skipped, "row without md", int((~keep).sum()))
    if log.time_ns is not None:
        has_t = log.time_ns != MISSING_NS
        _count(skipped, "row without time", int((keep & ~has_t).sum()))
        keep &= has_t
    with np.errstate(invalid="ignore"):
        sane = (md >= MIN_MD_M) & (md <= MAX_MD_M)
    _count(skipped, f"md out of [{MIN_MD_M:g}, {MAX_MD_M:g}] m", int((keep & ~sane).sum()))
    keep &= sane
    keep &= (md >= md_from_m) & (md < md_to_m)
    idx = np.flatnonzero(keep)
    if len(idx) == 0:
        raise InvalidInputError("md range", (md_from_m, md_to_m), f"overlapping the log {log.source}",
                                f"{n} rows")
    if log.time_ns is None and lmap.sort_rows:
        depths = md[idx]
        _count(skipped, "row out of depth order, sorted (sort_rows; not skipped)",
               int((depths < np.maximum.accumulate(depths)).sum()))
        idx = idx[np.argsort(depths, kind="stable")]  # equal depths keep the file order
    if log.time_ns is None:
        assert log.rop_m_per_s is not None
        kept, times_s = _rop_clock(md[idx], log.rop_m_per_s[idx], lmap.min_rop_m_per_s)
        _count(skipped, "non-monotonic depth (row shallower than a previous one; see sort_rows)",
               int((~kept).sum()))
        rows = idx[kept]
        t0_ns = lmap.start_ns
        time_base = (f"ROP clock from {lmap.source} start_utc (sum of d(md)/ROP, ROP floor "
                     f"{lmap.min_rop_m_per_s * 3600:g} m/h)")
        check_stamps(t0_ns, t0_ns + float(times_s[-1]) * NS_PER_S + CONTINUOUS_STAMP_OFFSET_NS,
                     f"{log.source} ROP clock",
                     f"from start_utc {lmap.start_utc!r} of {lmap.source}, min_rop_m_per_h "
                     f"{lmap.min_rop_m_per_s * 3600:g}: set an earlier start_utc or check the md and ROP")
        stamps = t0_ns + np.rint(times_s * NS_PER_S).astype(np.int64)
    else:
        tn = log.time_ns[idx]
        prev_max = np.maximum.accumulate(np.concatenate([[MISSING_NS], tn[:-1]]))
        kept = tn > prev_max
        _count(skipped, "non-monotonic time (row not after the previous one)", int((~kept).sum()))
        rows = idx[kept]
        stamps = tn[kept]
        check_stamps(float(stamps[0]), float(stamps[-1]) + CONTINUOUS_STAMP_OFFSET_NS,
                     f"{log.source} column '{log.used.get('time', 'time')}'", "the log's own time")
        t0_ns = int(stamps[0])
        times_s = (stamps - t0_ns) / NS_PER_S
        time_base = f"the log's own time ({log.used.get('time', 'time')})"
    wob = log.wob_n[rows]
    has_wob = np.isfinite(wob)
    _count(skipped, "row without WOB", int((~has_wob).sum()))
    negative = wob[has_wob] < 0.0
    _count(skipped, "negative WOB clipped to 0", int(negative.sum()))
    wob_n = np.where(negative, 0.0, wob[has_wob])
    wob_stamps = stamps[has_wob]
    wob_md = md[rows][has_wob]
    steer_col = log.steer_force_n
    if log.steer_ratio is not None:
        if force_max_n is None:
            raise InvalidInputError("steer_ratio", "a ratio column", "a params file (--params) with "
                                    "actuator.force_max_n to convert it to a force")
        steer_col = log.steer_ratio * full_command_force_n(force_max_n)
    if steering is not None:
        if steer_col is not None:
            raise InvalidInputError("--steering", steering.source, "a steering table or a mapped steering "
                                    f"column ({log.used.get('steer_force') or log.used.get('steer_ratio')}), "
                                    "not both")
        if force_max_n is None:
            raise InvalidInputError("--steering", steering.source, "a params file (--params) with "
                                    "actuator.force_max_n to convert its ratios to a force")
        steer_stamps, steer_force, steer_tf, steering_text = _table_steering(
            steering, md[rows], times_s, t0_ns, lmap.steer_period_s, force_max_n, skipped)
    elif steer_col is not None:
        force = steer_col[rows]
        has_force = np.isfinite(force)
        _count(skipped, "row without steering", int((~has_force).sum()))
        steer_stamps = stamps[has_force] + STEER_STAMP_OFFSET_NS
        steer_force = force[has_force]
        tf = log.toolface_rad
        steer_tf = tf[rows][has_force] if tf is not None else np.full(len(steer_force), math.nan)
        steering_text = f"from the log ({log.used.get('steer_force') or log.used.get('steer_ratio')})"
    else:
        steer_stamps = _steer_grid_ns(times_s, t0_ns, lmap.steer_period_s)
        n_steer = len(steer_stamps)
        steer_force = np.zeros(n_steer)
        steer_tf = np.full(n_steer, math.nan)
        steering_text = f"none in the log: 0 N every {lmap.steer_period_s:g} s"
    row_md = md[rows]
    first_md = float(row_md[0])
    deepest = np.maximum.accumulate(row_md)  # a time log's bit goes up and down on trips
    offset = lmap.sensor_to_bit_m
    above = [st for st in surveys.stations if st.md_m + offset <= first_md]
    tie_in_md = above[-1].md_m if above else -math.inf
    chosen = [st for st in surveys.stations if tie_in_md <= st.md_m <= md_to_m]
    survey = np.array([(st.md_m, st.inclination_rad, st.azimuth_rad) for st in chosen],
                      dtype=np.float64).reshape(-1, 3)
    sensor_md = survey[:, 0] + offset
    at = np.minimum(np.searchsorted(deepest, sensor_md, side="left"), len(times_s) - 1)
    ts = np.where(sensor_md <= first_md, 0.0, times_s[at])
    survey_stamps = t0_ns + np.rint(ts * NS_PER_S).astype(np.int64) + SURVEY_STAMP_OFFSET_NS
    continuous = np.zeros((0, 3))
    continuous_stamps = np.zeros(0, dtype=np.int64)
    continuous_how = NO_CONTINUOUS
    if log.continuous_inclination_rad is not None or log.continuous_azimuth_rad is not None:
        inc = (log.continuous_inclination_rad[rows] if log.continuous_inclination_rad is not None
               else np.full(len(rows), math.nan))
        azi = log.continuous_azimuth_rad[rows] if log.continuous_azimuth_rad is not None else None
        readings = clean_continuous(row_md, stamps + CONTINUOUS_STAMP_OFFSET_NS, inc, azi,
                                    sensor_to_bit_m=lmap.continuous_offset_m,
                                    min_spacing_m=lmap.continuous_min_spacing_m,
                                    spike_rad=lmap.continuous_spike_rad)
        readings = check_against_surveys(
            readings, survey, survey_stamps, gate_rad=lmap.continuous_spike_rad,
            max_dls_rad_per_m=lmap.continuous_max_dls_deg_per_30m * RAD_PER_DEG / DLS_COURSE_30M_M)
        for reason, count in readings.skipped.items():
            _count(skipped, reason, count)
        continuous = np.column_stack([readings.md_m, readings.inclination_rad, readings.azimuth_rad])
        continuous_stamps = readings.stamp_ns
        azimuth = f", {log.used['continuous_azimuth']}" if "continuous_azimuth" in log.used else ""
        continuous_how = (f"from the log ({log.used.get('continuous_inclination', 'no inclination')}{azimuth}"
                          + "; " + describe(lmap.continuous_spike_rad, lmap.continuous_min_spacing_m,
                                            lmap.continuous_offset_m, lmap.continuous_max_dls_deg_per_30m)
                          + ")")
    all_stamps = np.concatenate([wob_stamps, steer_stamps, survey_stamps, continuous_stamps])
    del wob_stamps, steer_stamps, survey_stamps, stamps, continuous_stamps
    columns = SampleColumns(all_stamps, wob_n, wob_md, steer_force, steer_tf, survey,
                            np.argsort(all_stamps, kind="stable"), continuous)
    used = dict(log.used)
    if steering is not None:
        used["steering"] = f"{steering.source} ({', '.join(f'{k} = {v}' for k, v in steering.used.items())})"
    used["surveys"] = (f"{surveys.source} ({len(surveys.stations)} stations, "
                       f"azimuth {surveys.azimuth_reference})")
    return columns, ImportReport(first_md, float(row_md[-1]), len(wob_n), len(survey), len(steer_force),
                                 float(times_s[-1]), time_base, steering_text, used, skipped, len(continuous),
                                 continuous_how)
