"""Peak memory of ``bha-advisor import`` and ``bha-advisor report`` against the size of their input.

Generates CSV drilling logs of growing size (six columns, three of them mapped), a LAS log and a
WITSML log, and a large replay summary; runs each command in a child process and reads the
child's peak resident set size from ``os.wait4`` (the kernel's ru_maxrss of that child alone).
Prints the peak, the peak above an import of a one-row log (the interpreter and its libraries),
and that excess in bytes of memory per byte of input. docs/limits.md quotes the figures.

    .venv/bin/python bench/memory_bounds.py                 # CSV 25, 50, 100 MB; LAS, WITSML 20 MB
    .venv/bin/python bench/memory_bounds.py --csv-mb 50 200 --las-mb 0 --witsml-mb 0
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "bha_advisor.cli"]
MB = 1_000_000
KIB = 1024
MD_STEP_M = 0.005  # m between log rows
SURVEY_STEP_M = 30.0
SUMMARY_INTERVALS = 1000
MAP = "header_units: brackets\nfields: {md: MD, wob: WOB, rop: ROP}\nsteer_period_s: 60\n"


def peak_rss_bytes(cmd: Sequence[str]) -> tuple[int, float, int]:
    """(peak RSS in bytes, wall seconds, exit status) of ``cmd`` run as a child process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(list(cmd), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0 and proc.stderr is not None:
        sys.stderr.write(proc.stderr.read().decode(errors="replace"))
    return usage.ru_maxrss * KIB, time.perf_counter() - t0, proc.returncode  # ru_maxrss: KiB on Linux


def rows_for(size_bytes: int) -> int:
    return max(1, size_bytes // len(_row(12345.678)))


def _row(md: float) -> str:
    return f"{md:.3f},152.3,24.7,121,15.25,201.5\n"


def write_csv_log(path: Path, size_bytes: int) -> float:
    """A depth log of about ``size_bytes``; returns its deepest md (m)."""
    n = rows_for(size_bytes)
    with path.open("w") as fh:
        fh.write("MD [m],WOB [kN],ROP [m/h],RPM [rpm],TORQUE [kN.m],SPP [bar]\n")
        for k in range(0, n, 10_000):
            fh.write("".join(_row(1000.0 + j * MD_STEP_M) for j in range(k, min(n, k + 10_000))))
    return 1000.0 + n * MD_STEP_M


def write_las_log(path: Path, size_bytes: int) -> float:
    n = max(1, size_bytes // len(" 12345.678 152.3 24.7\n"))
    with path.open("w") as fh:
        fh.write("~Version\n VERS. 2.0 :\n WRAP. NO :\n~Well\n NULL. -999.25 :\n~Curve\n DEPT.M :\n"
                 " WOB.KN :\n ROP.M/H :\n~A\n")
        for k in range(0, n, 10_000):
            fh.write("".join(f" {1000.0 + j * MD_STEP_M:.3f} 152.3 24.7\n"
                             for j in range(k, min(n, k + 10_000))))
    return 1000.0 + n * MD_STEP_M


def write_witsml_log(path: Path, size_bytes: int) -> float:
    row = "<data>12345.678,152.3,24.7</data>\n"
    n = max(1, size_bytes // len(row))
    with path.open("w") as fh:
        fh.write('<logs version="1.4.1.1"><log><indexType>measured depth</indexType><indexCurve>DEPT'
                 '</indexCurve><logData><mnemonicList>DEPT,WOB,ROP</mnemonicList>'
                 "<unitList>m,kN,m/h</unitList>\n")
        for k in range(0, n, 10_000):
            fh.write("".join(f"<data>{1000.0 + j * MD_STEP_M:.3f},152.3,24.7</data>\n"
                             for j in range(k, min(n, k + 10_000))))
        fh.write("</logData></log></logs>\n")
    return 1000.0 + n * MD_STEP_M


def write_surveys(path: Path, deepest_m: float) -> None:
    n = int(deepest_m // SURVEY_STEP_M) + 2
    path.write_text("md [m],inc [deg],azi [deg]\n"
                    + "".join(f"{k * SURVEY_STEP_M:.1f},{min(90.0, k * 0.1):.2f},45.0\n" for k in range(n)))


def write_summary(path: Path, size_bytes: int) -> int:
    """A replay summary of about ``size_bytes``: SUMMARY_INTERVALS hindcast intervals and interval
    scores (a survey every 30 m over 30 km), padded with warning lines, which the report lists
    nowhere (so the figure is the reading, not matplotlib drawing tens of thousands of bars)."""
    rec = {"md_from_m": 1000.0, "md_to_m": 1030.0, "inclination_sigma_deg": 0.2, "azimuth_sigma_deg": 0.3,
           "inclination_error_deg": {"calibrated": 0.1, "uncalibrated": 0.2, "constant_rate": 0.3},
           "azimuth_error_deg": {"calibrated": 0.1, "uncalibrated": 0.2, "constant_rate": 0.3}}
    iv = {"md_to_m": 1030.0, "predicted_deg_per_30m": 2.0, "measured_deg_per_30m": 2.1}
    n = SUMMARY_INTERVALS
    warning = "survey 1234: inclination jump of 3.2 deg over 30 m, flagged"
    pad = max(0, size_bytes - n * (len(json.dumps(rec)) + len(json.dumps(iv)) + 4)) // (len(warning) + 4)
    path.write_text(json.dumps({"bag": "none.mcap", "advisories": 0, "hindcast": {"intervals": n},
                                "hindcast_intervals": [rec] * n, "intervals": [iv] * n,
                                "warnings": [warning] * pad}))
    return path.stat().st_size


def run_import(tmp: Path, log: Path, deepest_m: float, fmt: str) -> tuple[int, float]:
    surveys = tmp / "surveys.csv"
    write_surveys(surveys, deepest_m)
    lmap = tmp / "map.yaml"
    lmap.write_text(MAP)
    rss, wall, status = peak_rss_bytes([*CLI, "import", "--surveys", str(surveys), "--log", str(log),
                                        "--log-map", str(lmap), "--log-format", fmt,
                                        "--out", str(tmp / "out.mcap")])
    if status != 0:
        raise SystemExit(f"import of {log.name} failed (exit {status})")
    return rss, wall


def line(what: str, size: int, rss: int, base: int, wall: float) -> None:
    excess = max(rss - base, 0)
    print(f"{what:<28} {size / MB:9.1f} MB  peak {rss / MB:8.1f} MB  above baseline {excess / MB:8.1f} MB"
          f"  {excess / size:6.2f} B/B  ({wall:.0f} s)", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--csv-mb", type=float, nargs="*", default=[25, 50, 100])
    ap.add_argument("--las-mb", type=float, default=20)
    ap.add_argument("--witsml-mb", type=float, default=20)
    ap.add_argument("--summary-mb", type=float, default=15)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="memory_bounds.") as d:
        tmp = Path(d)
        log = tmp / "log.csv"
        deepest = write_csv_log(log, 1)
        base, wall = run_import(tmp, log, deepest, "csv")
        print(f"baseline: import of a one-row CSV log, peak {base / MB:.1f} MB ({wall:.0f} s)")
        for mb in args.csv_mb:
            deepest = write_csv_log(log, int(mb * MB))
            rss, wall = run_import(tmp, log, deepest, "csv")
            line("import, CSV log", log.stat().st_size, rss, base, wall)
        log.unlink()
        whole = (("las", args.las_mb, write_las_log), ("witsml", args.witsml_mb, write_witsml_log))
        for fmt, mb, write in whole:
            if mb > 0:
                path = tmp / f"log.{fmt}"
                deepest = write(path, int(mb * MB))
                rss, wall = run_import(tmp, path, deepest, fmt)
                line(f"import, {fmt.upper()} log", path.stat().st_size, rss, base, wall)
                path.unlink()
        replay_dir = tmp / "replay"
        replay_dir.mkdir()
        empty = replay_dir / "summary.json"
        empty.write_text("{}")
        rbase, wall, _ = peak_rss_bytes([*CLI, "report", str(replay_dir)])
        print(f"baseline: report of an empty summary, peak {rbase / MB:.1f} MB ({wall:.0f} s)")
        size = write_summary(empty, int(args.summary_mb * MB))
        rss, wall, _ = peak_rss_bytes([*CLI, "report", str(replay_dir)])
        line("report, summary.json", size, rss, rbase, wall)
        with empty.open("r+b") as fh:  # sparse: a 400 MB summary without writing 400 MB
            fh.truncate(400 * MB)
        rss, wall, _ = peak_rss_bytes([*CLI, "report", str(replay_dir)])
        line("report, 400 MB summary.json", 400 * MB, rss, rbase, wall)


if __name__ == "__main__":
    main()
