"""MWD continuous inclination and azimuth from a drilling log: the readings kept, and why others were not.

A log row with a continuous inclination is one reading at the sensor's depth, ``md - s``
(``s`` = the map's ``continuous_sensor_to_bit_m``: the row's md is the bit depth when the
reading was logged), stamped with the row's time. The readings pass these checks in order;
each reading left out, or azimuth left out, is counted under a named reason:

1. an azimuth without an inclination is left out; an inclination outside [0, 180] deg is
   left out; an azimuth that is not finite or beyond two turns (|azimuth| > 720 deg) is left
   out of the reading (NaN: "no azimuth"), the inclination kept; azimuths are wrapped into
   [0, 360) deg;
2. at most one reading per ``continuous_min_spacing_m`` of sensor depth: a reading not
   deeper than every earlier one, or in the same depth bin as the reading before it, is left
   out (a 1 kHz stream, a trip back down);
3. a reading with the same inclination and azimuth as the reading before it (a value held
   by the mud-pulse telemetry between frames) is left out;
4. spikes: a reading whose inclination is more than ``continuous_spike_deg`` from the median
   of its neighbours (up to :data:`SPIKE_NEIGHBOURS` on each side within
   :data:`SPIKE_WINDOW_M` of sensor depth; at least :data:`SPIKE_MIN_NEIGHBOURS`) is left
   out; an azimuth whose direction change ``|d azimuth| * sin(inclination)`` from its
   neighbours' median is more than the same angle is left out of the reading (NaN);
5. against the last survey station published before the reading (what a rig has at that
   time: never a later station): with ``g`` = ``continuous_spike_deg`` and ``K`` =
   ``continuous_max_dls_deg_per_30m`` (the fastest the hole can curve), a reading whose
   inclination differs from the station's by more than ``g + K * |md - md_station|`` is left
   out; one whose direction (the dogleg angle between the two) differs by more than that,
   with the inclination within it, has its azimuth left out (NaN). Readings before the first
   station are not judged.

No reading carries a NaN or infinite md or inclination. The checks are pure numpy on
columns (no Python object per row).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from bha_advisor.importers.common import MAX_AZIMUTH_RAD, FloatArray
from bha_advisor.units import DEG_PER_RAD

SPIKE_NEIGHBOURS = 3  # readings on each side a reading is compared with
SPIKE_WINDOW_M = 10.0  # m of sensor depth: neighbours farther away are not compared
SPIKE_MIN_NEIGHBOURS = 2  # fewer neighbours in the window: the reading is not judged (kept)
TWO_PI = 2.0 * math.pi

R_AZI_ONLY = "continuous: azimuth without inclination"
R_INC_RANGE = "continuous: inclination out of [0, 180] deg"
R_AZI_RANGE = "continuous: azimuth not finite or beyond 720 deg, left out (NaN)"
R_NOT_DEEPER = "continuous: sensor md not deeper than an earlier reading"
R_DENSE = "continuous: more than one reading per continuous_min_spacing_m (the first kept)"
R_REPEAT = "continuous: same values as the reading before (held by the telemetry)"
R_INC_SPIKE = "continuous: inclination spike (more than continuous_spike_deg from its neighbours' median)"
R_INC_SURVEY = ("continuous: inclination farther from the last survey than continuous_max_dls_deg_per_30m "
                "allows over the distance")
R_AZI_SURVEY = ("continuous: direction farther from the last survey than continuous_max_dls_deg_per_30m "
                "allows over the distance, azimuth left out (NaN)")
R_AZI_SPIKE = ("continuous: azimuth spike (direction more than continuous_spike_deg from its "
               "neighbours' median), left out (NaN)")


@dataclass(frozen=True)
class ContinuousReadings:
    """The kept readings as columns, in sensor-depth order, and the counts of what was left out."""

    stamp_ns: npt.NDArray[np.int64]
    md_m: FloatArray
    inclination_rad: FloatArray
    azimuth_rad: FloatArray  # NaN: no azimuth in this reading
    skipped: Mapping[str, int] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.md_m)


def _count(skipped: dict[str, int], key: str, n: int) -> None:
    if n:
        skipped[key] = skipped.get(key, 0) + int(n)


def _wrap(d: FloatArray) -> FloatArray:
    """Angle differences into [-pi, pi)."""
    return np.asarray((d + math.pi) % TWO_PI - math.pi, dtype=np.float64)


def _neighbour_offsets(md: FloatArray, values: FloatArray, wrap: bool) -> tuple[FloatArray, FloatArray]:
    """For each reading: the median of (neighbour - reading) and how many neighbours it used.

    Neighbours are the :data:`SPIKE_NEIGHBOURS` readings on each side with a finite value,
    within :data:`SPIKE_WINDOW_M`; others are NaN and not used.
    """
    n = len(md)
    offsets = [k for k in range(-SPIKE_NEIGHBOURS, SPIKE_NEIGHBOURS + 1) if k]
    diffs = np.full((n, len(offsets)), math.nan)
    idx = np.arange(n)
    for c, k in enumerate(offsets):
        j = idx + k
        ok = (j >= 0) & (j < n)
        jj = j[ok]
        d = values[jj] - values[ok]
        if wrap:
            d = _wrap(d)
        near = np.abs(md[jj] - md[ok]) <= SPIKE_WINDOW_M
        diffs[np.flatnonzero(ok)[near], c] = d[near]
    used = np.isfinite(diffs).sum(axis=1).astype(np.float64)
    med = np.full(n, math.nan)
    enough = used >= SPIKE_MIN_NEIGHBOURS
    if enough.any():
        med[enough] = np.nanmedian(diffs[enough], axis=1)
    return med, used


def clean_continuous(bit_md_m: FloatArray, stamp_ns: npt.NDArray[np.int64], inclination_rad: FloatArray,
                     azimuth_rad: FloatArray | None, *, sensor_to_bit_m: float, min_spacing_m: float,
                     spike_rad: float) -> ContinuousReadings:
    """The readings of the log rows (see the module docstring), one row per element.

    Args:
        bit_md_m: The rows' md (m), finite, of rows already in time order.
        stamp_ns: The rows' stamps (ns).
        inclination_rad, azimuth_rad: The rows' continuous values (rad; NaN where missing;
            azimuth None when the log has no such curve).
        sensor_to_bit_m: Distance (m) of the sensor behind the bit.
        min_spacing_m: Depth bin (m, > 0) holding at most one reading.
        spike_rad: Largest departure (rad, > 0) from the neighbours' median.
    """
    skipped: dict[str, int] = {}
    inc = np.asarray(inclination_rad, dtype=np.float64)
    azi = (np.full(len(inc), math.nan) if azimuth_rad is None
           else np.asarray(azimuth_rad, dtype=np.float64).copy())
    has_inc = ~np.isnan(inc)
    _count(skipped, R_AZI_ONLY, int((~has_inc & ~np.isnan(azi)).sum()))
    with np.errstate(invalid="ignore"):
        inc_ok = has_inc & np.isfinite(inc) & (inc >= 0.0) & (inc <= math.pi)
        azi_bad = ~np.isnan(azi) & ~(np.isfinite(azi) & (np.abs(azi) <= MAX_AZIMUTH_RAD))
    _count(skipped, R_INC_RANGE, int((has_inc & ~inc_ok).sum()))
    _count(skipped, R_AZI_RANGE, int((inc_ok & azi_bad).sum()))
    azi[azi_bad] = math.nan
    keep = np.flatnonzero(inc_ok)
    md = np.asarray(bit_md_m, dtype=np.float64)[keep] - sensor_to_bit_m
    st = np.asarray(stamp_ns, dtype=np.int64)[keep]
    inc, azi = inc[keep], azi[keep]
    with np.errstate(invalid="ignore"):
        azi = np.where(np.isnan(azi), azi, azi % TWO_PI)
        azi = np.where(azi >= TWO_PI, 0.0, azi)  # x % 2pi of a tiny negative x rounds to 2pi
    # 2. strictly deeper than every earlier reading, then one per depth bin
    prev_max = np.maximum.accumulate(np.concatenate([[-math.inf], md[:-1]])) if len(md) else md
    deeper = md > prev_max
    _count(skipped, R_NOT_DEEPER, int((~deeper).sum()))
    md, st, inc, azi = md[deeper], st[deeper], inc[deeper], azi[deeper]
    bins = np.floor(md / min_spacing_m)
    first = np.concatenate([[True], bins[1:] != bins[:-1]]) if len(md) else np.zeros(0, dtype=bool)
    _count(skipped, R_DENSE, int((~first).sum()))
    md, st, inc, azi = md[first], st[first], inc[first], azi[first]
    # 3. held values
    same_azi = (azi[1:] == azi[:-1]) | (np.isnan(azi[1:]) & np.isnan(azi[:-1]))
    repeat = np.concatenate([[False], (inc[1:] == inc[:-1]) & same_azi]) if len(md) else first
    _count(skipped, R_REPEAT, int(repeat.sum()))
    fresh = ~repeat
    md, st, inc, azi = md[fresh], st[fresh], inc[fresh], azi[fresh]
    # 4. spikes: inclination first (left out), then azimuth of the readings kept (set NaN)
    med, _ = _neighbour_offsets(md, inc, wrap=False)
    spike = np.abs(med) > spike_rad  # NaN (too few neighbours) compares False: kept
    _count(skipped, R_INC_SPIKE, int(spike.sum()))
    calm = ~spike
    md, st, inc, azi = md[calm], st[calm], inc[calm], azi[calm]
    med_a, _ = _neighbour_offsets(md, azi, wrap=True)
    azi_spike = np.abs(med_a) * np.sin(inc) > spike_rad
    _count(skipped, R_AZI_SPIKE, int(azi_spike.sum()))
    azi = np.where(azi_spike, math.nan, azi)
    return ContinuousReadings(st, md, inc, azi, skipped)


def check_against_surveys(r: ContinuousReadings, survey: FloatArray, survey_stamp_ns: npt.NDArray[np.int64],
                          *, gate_rad: float, max_dls_rad_per_m: float) -> ContinuousReadings:
    """Check 5 of the module docstring.

    Args:
        r: The readings after checks 1-4.
        survey: (n, 3) station md (m), inclination and azimuth (rad), in md order.
        survey_stamp_ns: When each station is published (ns).
        gate_rad, max_dls_rad_per_m: ``g`` and ``K`` of the module docstring, in rad and rad/m.
    """
    skipped = dict(r.skipped)
    order = np.argsort(survey_stamp_ns, kind="stable")
    st_sorted = survey_stamp_ns[order]
    k = np.searchsorted(st_sorted, r.stamp_ns, side="right") - 1  # the last station published before
    judged = k >= 0
    s = survey[order[np.maximum(k, 0)]]
    allow = gate_rad + max_dls_rad_per_m * np.abs(r.md_m - s[:, 0])
    inc_far = judged & (np.abs(r.inclination_rad - s[:, 1]) > allow)
    _count(skipped, R_INC_SURVEY, int(inc_far.sum()))
    cos_dog = (np.cos(r.inclination_rad) * np.cos(s[:, 1])
               + np.sin(r.inclination_rad) * np.sin(s[:, 1]) * np.cos(r.azimuth_rad - s[:, 2]))
    with np.errstate(invalid="ignore"):
        dogleg = np.arccos(np.clip(cos_dog, -1.0, 1.0))  # NaN where the reading has no azimuth
        azi_far = judged & ~inc_far & (dogleg > allow)
    _count(skipped, R_AZI_SURVEY, int(azi_far.sum()))
    keep = ~inc_far
    azi = np.where(azi_far, math.nan, r.azimuth_rad)
    return ContinuousReadings(r.stamp_ns[keep], r.md_m[keep], r.inclination_rad[keep], azi[keep], skipped)


def describe(spike_rad: float, min_spacing_m: float, sensor_to_bit_m: float,
             max_dls_deg_per_30m: float) -> str:
    """The checks' settings in words, for the import report."""
    return (f"sensor {sensor_to_bit_m:g} m behind the bit, at most one reading per {min_spacing_m:g} m, "
            f"spikes over {spike_rad * DEG_PER_RAD:g} deg and departures from the last survey beyond "
            f"{max_dls_deg_per_30m:g} deg/30 m left out")
