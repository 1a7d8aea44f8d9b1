"""Build a replay bag from the real Volve F-9 A data (Equinor, Volve field data; CC BY-NC-SA 4.0).

Inputs: the depth-based drilling log ``USROP_A_0_F-9A_depth.csv`` (WOB against MD) and the
survey listing ``F-9A_trajectory.csv``. Both are depth-indexed; the bag needs time, so a time
base is derived from the rate of penetration: t(md) = sum of d(md) / ROP over the log rows
(ROP below ``MIN_ROP_M_PER_H`` or missing is held at the last valid value, then floored).
Each log row becomes one WeightOnBit message (bit depth = the row's MD). Each survey station
is published when the bit has drilled ``SENSOR_TO_BIT_M`` past it (the MWD sensor reaches the
station), or at the start for stations above the log. The steering force is unknown: the
log has no RSS settings, so a zero force is published every ``STEER_PERIOD_S`` and the bag's
README says so.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from bha_advisor.errors import InvalidInputError
from bha_advisor.io.bags import BagWriter
from bha_advisor.io.messages import INPUT_TOPICS, sample_to_dict
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.units import RAD_PER_DEG

N_PER_KKGF = 9806.65  # N per kilo-kilogram-force (1 kkgf = 9.80665 kN)
M_PER_H_TO_M_PER_S = 1.0 / 3600.0
MIN_ROP_M_PER_H = 1.0  # m/h: floor of the time base (stops a zero ROP from stopping time)
SENSOR_TO_BIT_M = 15.0  # m, assumed MWD survey sensor to bit distance
STEER_PERIOD_S = 5.0  # s between the zero steering commands
START_STAMP_S = 1_475_107_200  # s: 2016-09-29 00:00 UTC, the trajectory's survey date
NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class VolveBagInfo:
    md_from_m: float
    md_to_m: float
    wob_messages: int
    survey_messages: int
    steering_messages: int
    duration_s: float


def _float(row: dict[str, str], key: str, line: int, path: Path) -> float:
    try:
        return float(row[key])
    except (KeyError, ValueError):
        raise InvalidInputError(f"{path.name} line {line} '{key}'", row.get(key), "a number") from None


def build_volve_bag(log_csv: Path, survey_csv: Path, out: Path, md_from_m: float, md_to_m: float
                    ) -> VolveBagInfo:
    """Write the bag for the log rows with md in [md_from_m, md_to_m).

    Raises:
        InvalidInputError: a malformed CSV cell, naming the file, line and column.
    """
    rows = []
    with open(log_csv, newline="", encoding="utf-8") as fh:
        for line, row in enumerate(csv.DictReader(fh), start=2):
            md = _float(row, "Measured Depth m", line, log_csv)
            if md_from_m <= md < md_to_m:
                rows.append((md, _float(row, "Weight on Bit kkgf", line, log_csv),
                             _float(row, "Rate of Penetration m/h", line, log_csv)))
    if not rows:
        raise InvalidInputError("md range", (md_from_m, md_to_m), f"overlapping the log {log_csv.name}")
    stations = []
    with open(survey_csv, newline="", encoding="utf-8") as fh:
        for line, row in enumerate(csv.DictReader(fh), start=2):
            stations.append((_float(row, "md_m", line, survey_csv), _float(row, "inc_deg", line, survey_csv),
                             _float(row, "azi_true_deg", line, survey_csv)))
    t = 0.0
    rop = MIN_ROP_M_PER_H
    times = []
    prev_md = rows[0][0]
    for md, _wob, r in rows:
        if math.isfinite(r) and r >= MIN_ROP_M_PER_H:
            rop = r
        t += (md - prev_md) / (rop * M_PER_H_TO_M_PER_S)
        prev_md = md
        times.append(t)
    t0 = START_STAMP_S * NS_PER_S

    def stamp(seconds: float) -> int:
        return t0 + round(seconds * NS_PER_S)

    def time_at(md: float) -> float:
        for (m, _w, _r), ts in zip(rows, times, strict=True):
            if m >= md:
                return ts
        return times[-1]

    samples: list[WobSample | SteeringSample | SurveySample] = []
    for (md, wob_kkgf, _r), ts in zip(rows, times, strict=True):
        if math.isfinite(wob_kkgf):
            samples.append(WobSample(stamp(ts), max(wob_kkgf, 0.0) * N_PER_KKGF, md))
    n_steer = int(times[-1] // STEER_PERIOD_S) + 1
    samples += [SteeringSample(stamp(k * STEER_PERIOD_S) + 1, 0.0) for k in range(n_steer)]
    first_md = rows[0][0]
    above = [st for st in stations if st[0] + SENSOR_TO_BIT_M <= first_md]
    tie_in_md = above[-1][0] if above else -math.inf  # the last station above the log
    n_survey = 0
    for md, inc, azi in stations:
        if md > md_to_m:
            break
        if md < tie_in_md:
            continue
        ts = 0.0 if md + SENSOR_TO_BIT_M <= first_md else time_at(md + SENSOR_TO_BIT_M)
        samples.append(SurveySample(stamp(ts) + 2, md, inc * RAD_PER_DEG, azi * RAD_PER_DEG))
        n_survey += 1
    samples.sort(key=lambda s: s.stamp_ns)
    with BagWriter(out) as w:
        for s in samples:
            type_name, d = sample_to_dict(s)
            w.write(INPUT_TOPICS[type_name], type_name, d, s.stamp_ns)
    return VolveBagInfo(rows[0][0], rows[-1][0], sum(isinstance(s, WobSample) for s in samples),
                        n_survey, n_steer, times[-1])
