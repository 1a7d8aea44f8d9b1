"""The Volve F-10 steering table, drilling log and bags from the daily reports (deterministic).

Usage: .venv/bin/python tools/make_f10.py [--tables-only]

Reads ../shared/data/real/volve-f10/ (SOURCE.md there): the daily reports' lines
(``F-10_daily_report_events.jsonl``, one JSON object per line) and the WITSML trajectory.
Writes, in bags/:

- ``volve_f10_steering.csv``: the PowerDrive settings the reports write, one row per change,
  each with the report line it comes from, verbatim. Parsed by the rules below, not by hand.
- ``volve_f10_reports_log.csv``: a drilling log of the bags' sections, rebuilt from the lines
  that say "Drilled ... from A m to B m": the bit depth goes from A to B linearly in time
  between the line's start and end time, a row every LOG_STEP_S; WOB is the midpoint of the
  line's stated range ("WOB 4-10 MT" -> 7 t); a line that states none holds the WOB of the
  drilling line before it (as the advisor holds its last WOB), and the column
  ``wob_report_line`` says which line each WOB is from. Times are the reports' clock (rig
  local time, taken as CEST, UTC+02:00).
- ``volve_f10_17in.mcap`` and ``volve_f10_8in.mcap`` (unless --tables-only): ``bha-advisor
  import`` of the trajectory, that log and the steering table, with ``volve_f10_map.yaml`` and
  the section's params file.

Steering rules (a line's "A" and "B" are the depths of its "from A m to B m", else B is its
``end_depth_md``):
1. A setting "342 deg / 100%" (toolface, ratio), "60% right" / "left" (toolface 90 / 270 deg)
   or "neutral" (0 %) holds from A when it is the first setting of a line that drilled from A
   to B (the line reports the interval drilled with it), else from B.
2. A line that downlinks the PowerDrive or PD Xceed/Exceed without writing the setting, says
   or the hole was "steered" starts a "not recorded" row (ratio and toolface empty), from A if
   it drilled, else from B; a line that decides to pull the tool out ("POOH") starts one from B.
3. A row that repeats the setting in effect is left out; a row at the md of the row before
   replaces it (the later line wins); a row above the row before (a trip) is left out.
"""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
REAL = next((p / "shared" / "data" / "real" for p in REPO.parents
             if (p / "shared" / "data" / "real").is_dir()), REPO.parent / "shared" / "data" / "real")
F10 = REAL / "volve-f10"
REPORTS = F10 / "F-10_daily_report_events.jsonl"
TRAJECTORY = F10 / "F-10_trajectory_witsml141.xml"
CLI = Path(sys.executable).with_name("bha-advisor")
RIG_TZ = timezone(timedelta(hours=2))  # CEST: the reports' clock (April-June 2009), an assumption
LOG_STEP_S = 5.0  # s between the rebuilt log's rows while drilling
RIGHT_DEG = 90.0
LEFT_DEG = 270.0
# (name, md from, md to (exclusive), params file): the two sections with written settings
SECTIONS = (("volve_f10_17in", 1400.0, 1640.0, "volve_f10_17in_params.yaml"),
            ("volve_f10_8in", 3863.0, 4306.0, "volve_f10_8in_params.yaml"))

_NUM = r"\d+(?:[.,]\d+)?"
_DRILLED = re.compile(rf"[Dd]rill(?:ed|ing)(?!\s+param)[^.]*?from\s+({_NUM})\s*m?\s*(?:MD\s*)?"
                      rf"(?:to|-)\s*({_NUM})\s*m", re.S)
_DEG_PCT = re.compile(rf"({_NUM})\s*deg\s*/\s*({_NUM})\s*%")
_SIDE = re.compile(r"(?<![\d])(\d{1,3})\s*%\s*(right|left)", re.I)
_NEUTRAL = re.compile(r"set in neutral", re.I)
_DOWNLINK = re.compile(r"downlink(?:ed)?\s+(?:the\s+)?(?:powerdrive|PD\s+X?c?eed|PD\s+Exceed)", re.I)
_STEERED = re.compile(r"drilled and stee?a?red", re.I)
_POOH = re.compile(r"(?:decided|decision) to POOH", re.I)
_WOB = re.compile(rf"WOB\s*~?\s*({_NUM})(?:\s*-\s*({_NUM}))?\s*(?:MT|tons?)\b", re.I)


def _num(text: str) -> float:
    return float(text.replace(",", "."))


@dataclass(frozen=True)
class Line:
    number: int  # 1-based line of the JSONL file
    date: str
    start: datetime
    end: datetime
    end_md: float
    remark: str


def read_lines() -> list[Line]:
    out = []
    with open(REPORTS, encoding="utf-8") as fh:
        for n, text in enumerate(fh, start=1):
            d = json.loads(text)
            day = datetime.fromisoformat(d["report_date"]).replace(tzinfo=RIG_TZ)
            h0, m0 = map(int, d["start_time"].split(":"))
            h1, m1 = map(int, d["end_time"].split(":"))
            start = day + timedelta(hours=h0, minutes=m0)
            end = day + timedelta(hours=h1, minutes=m1)
            if end <= start:
                end += timedelta(days=1)  # "21:15 - 00:00": midnight of the next day
            out.append(Line(n, d["report_date"], start, end, float(d["end_depth_md"] or "nan"),
                            " ".join((d["remark"] or "").split())))
    return out


def _settings(remark: str) -> list[tuple[int, float, float]]:
    """(position in the text, ratio %, toolface deg) of each setting written in a remark."""
    found = [(m.start(), _num(m.group(2)), _num(m.group(1))) for m in _DEG_PCT.finditer(remark)]
    found += [(m.start(), _num(m.group(1)), RIGHT_DEG if m.group(2).lower() == "right" else LEFT_DEG)
              for m in _SIDE.finditer(remark)]
    found += [(m.start(), 0.0, 0.0) for m in _NEUTRAL.finditer(remark)]
    return sorted(found)


def steering_rows(lines: list[Line]) -> list[dict[str, str]]:
    rows: list[dict[str, str]] = []

    def add(md: float, ratio: float | None, toolface: float | None, line: Line) -> None:
        cells = {"md_m": f"{md:g}", "steering_ratio_pct": "" if ratio is None else f"{ratio:g}",
                 "toolface_deg": "" if toolface is None else f"{toolface:g}",
                 "report_date": line.date, "report_line": str(line.number), "report_text": line.remark}
        if rows:
            last = rows[-1]
            if (last["steering_ratio_pct"], last["toolface_deg"]) == (cells["steering_ratio_pct"],
                                                                      cells["toolface_deg"]):
                return  # rule 3: repeats the setting in effect
            if md < float(last["md_m"]):
                return  # rule 3: a trip
            if md == float(last["md_m"]):
                rows.pop()  # rule 3: the later line wins
        rows.append(cells)

    for line in lines:
        drilled = _DRILLED.search(line.remark)
        a = _num(drilled.group(1)) if drilled else line.end_md
        b = _num(drilled.group(2)) if drilled else line.end_md
        settings = _settings(line.remark)
        for k, (_, ratio, toolface) in enumerate(settings):
            add(a if (k == 0 and drilled) else b, ratio, toolface, line)  # rule 1
        if settings:
            continue
        if _DOWNLINK.search(line.remark) or _STEERED.search(line.remark):
            add(a, None, None, line)  # rule 2
        elif _POOH.search(line.remark) and "powerdrive" in line.remark.lower():
            add(b, None, None, line)  # rule 2: the tool comes out after the line's drilling
    return rows


def log_rows(lines: list[Line]) -> list[dict[str, str]]:
    rows: list[dict[str, str]] = []
    deepest = -1.0
    wob_t, wob_from = "", ""
    for line in lines:
        drilled = _DRILLED.search(line.remark)
        if not drilled:
            continue
        a, b = _num(drilled.group(1)), _num(drilled.group(2))
        if b <= a or a < deepest:
            continue  # not a new interval of hole
        if not any(lo <= b and a < hi for _, lo, hi, _ in SECTIONS):
            continue  # only the bags' sections
        deepest = b
        wob = _WOB.search(line.remark)
        if wob is not None:
            wob_t = f"{(_num(wob.group(1)) + _num(wob.group(2) or wob.group(1))) / 2:g}"
            wob_from = str(line.number)
        # else: hold the last stated WOB (none yet: empty; the importer skips and counts those rows)
        span_s = (line.end - line.start).total_seconds()
        steps = max(int(span_s // LOG_STEP_S), 1)
        for k in range(steps + 1):
            f = k / steps
            t = (line.start + timedelta(seconds=f * span_s)).astimezone(UTC)
            if rows and t.strftime("%Y-%m-%dT%H:%M:%SZ") <= rows[-1]["time"]:
                continue  # a line starts when the one before ends: one row at that time
            rows.append({"time": t.strftime("%Y-%m-%dT%H:%M:%SZ"), "md_m": f"{a + f * (b - a):.3f}",
                         "wob_t": wob_t, "report_line": str(line.number), "wob_report_line": wob_from})
    return rows


def write_csv(path: Path, rows: list[dict[str, str]]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def main() -> int:
    lines = read_lines()
    write_csv(BAGS / "volve_f10_steering.csv", steering_rows(lines))
    write_csv(BAGS / "volve_f10_reports_log.csv", log_rows(lines))
    if "--tables-only" in sys.argv:
        return 0
    for name, md_from, md_to, params in SECTIONS:
        subprocess.run([str(CLI), "import", "--surveys", str(TRAJECTORY),
                        "--log", str(BAGS / "volve_f10_reports_log.csv"),
                        "--log-map", str(BAGS / "volve_f10_map.yaml"),
                        "--steering", str(BAGS / "volve_f10_steering.csv"), "--params", str(BAGS / params),
                        "--md-from", f"{md_from:g}", "--md-to", f"{md_to:g}",
                        "--out", str(BAGS / f"{name}.mcap")], check=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
