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

**Steering.** From the log when a ``steer_force`` or ``steer_ratio`` (× the params'
``actuator.force_max_n``) field is mapped, with ``toolface`` if mapped; otherwise the log
has no RSS settings and a zero force is published every ``steer_period_s``, which the
report says.

At equal stamps the order is WOB, steering, survey (1 ns and 2 ns offsets).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from bha_advisor.errors import InvalidInputError
from bha_advisor.io.importers.common import SurveyList
from bha_advisor.io.importers.mapping import MISSING_NS, LogChannels, LogMap
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.units import NS_PER_S

Sample = WobSample | SteeringSample | SurveySample
MIN_MD_M = -100.0  # m: above the rig floor by more than this is not a bit depth
MAX_MD_M = 50_000.0  # m: deeper than any well (the deepest are about 12 km), so the ROP clock stays bounded
MAX_STEERING_MESSAGES = 5_000_000  # zero steering placeholders (about a minute of writing): beyond, refuse
STEER_STAMP_OFFSET_NS = 1  # steering after a WOB of the same stamp
SURVEY_STAMP_OFFSET_NS = 2  # survey after both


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

    def lines(self) -> list[str]:
        """Human-readable summary lines."""
        out = [f"MD {self.md_from_m:.1f}-{self.md_to_m:.1f} m: {self.wob_messages} WOB, "
               f"{self.survey_messages} surveys, {self.steering_messages} steering ({self.steering})",
               f"time base: {self.time_base}, {self.duration_s / 3600:.2f} h",
               "columns: " + ", ".join(f"{k} = {v}" for k, v in self.used.items())]
        if self.skipped:
            out.append("skipped or flagged (counted): "
                       + ", ".join(f"{v} {k}" for k, v in sorted(self.skipped.items())))
        return out


def _count(skipped: dict[str, int], key: str, n: int) -> None:
    if n:
        skipped[key] = skipped.get(key, 0) + n


def build_samples(surveys: SurveyList, log: LogChannels, lmap: LogMap, *, md_from_m: float = -math.inf,
                  md_to_m: float = math.inf, force_max_n: float | None = None
                  ) -> tuple[list[Sample], ImportReport]:
    """The time-ordered samples of a bag (see the module docstring) and the report.

    Raises:
        InvalidInputError: no log row in the md range, a steering ratio without a force limit.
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
    idx = [int(k) for k in np.flatnonzero(keep)]
    if len(idx) == 0:
        raise InvalidInputError("md range", (md_from_m, md_to_m), f"overlapping the log {log.source}",
                                f"{n} rows")
    rows: list[int] = []
    times_s: list[float] = []
    if log.time_ns is None and lmap.sort_rows:
        depths = md[idx]
        _count(skipped, "row out of depth order, sorted (sort_rows; not skipped)",
               int((depths < np.maximum.accumulate(depths)).sum()))
        idx = [idx[o] for o in np.argsort(depths, kind="stable")]  # equal depths keep the file order
    if log.time_ns is None:
        assert log.rop_m_per_s is not None
        rop_col = log.rop_m_per_s
        t = 0.0
        rop = lmap.min_rop_m_per_s
        prev_md = float(md[idx[0]])
        back = 0
        for k in idx:
            m = float(md[k])
            if m < prev_md:
                back += 1
                continue
            r = float(rop_col[k])
            if math.isfinite(r) and r >= lmap.min_rop_m_per_s:
                rop = r
            t += (m - prev_md) / rop
            prev_md = m
            rows.append(k)
            times_s.append(t)
        _count(skipped, "non-monotonic depth (row shallower than a previous one; see sort_rows)", back)
        t0_ns = lmap.start_ns
        time_base = (f"ROP clock from {lmap.source} start_utc (sum of d(md)/ROP, ROP floor "
                     f"{lmap.min_rop_m_per_s * 3600:g} m/h)")
        stamps = [t0_ns + round(s * NS_PER_S) for s in times_s]
    else:
        tn = log.time_ns
        prev = None
        back = 0
        stamps = []
        for k in idx:
            stamp = int(tn[k])
            if prev is not None and stamp <= prev:
                back += 1
                continue
            prev = stamp
            rows.append(k)
            stamps.append(stamp)
        _count(skipped, "non-monotonic time (row not after the previous one)", back)
        t0_ns = stamps[0]
        times_s = [(x - t0_ns) / NS_PER_S for x in stamps]
        time_base = f"the log's own time ({log.used.get('time', 'time')})"
    samples: list[Sample] = []
    clipped = 0
    no_wob = 0
    for k, st in zip(rows, stamps, strict=True):
        w = float(log.wob_n[k])
        if not math.isfinite(w):
            no_wob += 1
            continue
        if w < 0.0:
            clipped += 1
        samples.append(WobSample(st, max(w, 0.0), float(md[k])))
    _count(skipped, "row without WOB", no_wob)
    _count(skipped, "negative WOB clipped to 0", clipped)
    n_wob = len(samples)
    steer_col = log.steer_force_n
    if log.steer_ratio is not None:
        if force_max_n is None:
            raise InvalidInputError("steer_ratio", "a ratio column", "a params file (--params) with "
                                    "actuator.force_max_n to convert it to a force")
        steer_col = log.steer_ratio * force_max_n
    if steer_col is not None:
        tf = log.toolface_rad
        no_steer = 0
        for k, st in zip(rows, stamps, strict=True):
            f = float(steer_col[k])
            if not math.isfinite(f):
                no_steer += 1
                continue
            samples.append(SteeringSample(st + STEER_STAMP_OFFSET_NS, f,
                                          float(tf[k]) if tf is not None else math.nan))
        _count(skipped, "row without steering", no_steer)
        steering = f"from the log ({log.used.get('steer_force') or log.used.get('steer_ratio')})"
    else:
        n_steer = int(times_s[-1] // lmap.steer_period_s) + 1
        if n_steer > MAX_STEERING_MESSAGES:
            raise InvalidInputError("steer_period_s", lmap.steer_period_s,
                                    f"at most {MAX_STEERING_MESSAGES} zero steering messages",
                                    f"the time base spans {times_s[-1] / 3600:.0f} h; raise steer_period_s "
                                    "or check the ROP column")
        samples += [SteeringSample(t0_ns + round(j * lmap.steer_period_s * NS_PER_S) + STEER_STAMP_OFFSET_NS,
                                   0.0) for j in range(n_steer)]
        steering = f"none in the log: 0 N every {lmap.steer_period_s:g} s"
    n_steer_msgs = len(samples) - n_wob
    row_md = [float(md[k]) for k in rows]
    first_md = row_md[0]

    deepest = np.maximum.accumulate(np.asarray(row_md))  # a time log's bit goes up and down on trips

    def time_at(depth: float) -> float:
        j = int(np.searchsorted(deepest, depth, side="left"))  # the first row at or below depth
        return times_s[min(j, len(times_s) - 1)]

    offset = lmap.sensor_to_bit_m
    above = [st for st in surveys.stations if st.md_m + offset <= first_md]
    tie_in_md = above[-1].md_m if above else -math.inf
    n_survey = 0
    for station in surveys.stations:
        if station.md_m > md_to_m:
            break
        if station.md_m < tie_in_md:
            continue
        ts = 0.0 if station.md_m + offset <= first_md else time_at(station.md_m + offset)
        samples.append(SurveySample(t0_ns + round(ts * NS_PER_S) + SURVEY_STAMP_OFFSET_NS, station.md_m,
                                    station.inclination_rad, station.azimuth_rad))
        n_survey += 1
    samples.sort(key=lambda x: x.stamp_ns)
    used = dict(log.used)
    used["surveys"] = (f"{surveys.source} ({len(surveys.stations)} stations, "
                       f"azimuth {surveys.azimuth_reference})")
    return samples, ImportReport(first_md, row_md[-1], n_wob, n_survey, n_steer_msgs, times_s[-1],
                                 time_base, steering, used, skipped)
