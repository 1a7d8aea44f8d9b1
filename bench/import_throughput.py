"""Importer throughput: the same 13,746 Volve F-9 A log rows as CSV, LAS 2.0 and WITSML 1.4.1 log.

Prints, best of 7 interleaved runs (each round times every candidate once, so a load burst
on a shared machine hits all of them), the rows per second of parsing + mapping to SI for each format, side by
side with ``csv.reader`` alone on the CSV (the floor any CSV parser pays), and the ratios;
then the time of a whole ``import_well`` (parse, time base, samples, MCAP writing) of the
12 1/4 in section. Figures only, never pass/fail.
"""

from __future__ import annotations

import csv
import io
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import lasio
import numpy as np

from bha_advisor.importers.csv_log import parse_csv_log
from bha_advisor.importers.importer import import_well
from bha_advisor.importers.las import parse_las
from bha_advisor.importers.mapping import DEFAULT_MAP, LogMap, load_log_map, map_log
from bha_advisor.importers.witsml import parse_log

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data" / "volve"
USROP = DATA / "USROP_A_0_F-9A_depth_md_wob_rop.csv"
XML = DATA / "F-9A_trajectory_witsml141.xml"
VOLVE_MAP = REPO / "bags" / "volve_usrop_map.yaml"
REPEATS = 7


def best_interleaved(fns: dict[str, Callable[[], object]]) -> dict[str, float]:
    """The best time of each candidate over REPEATS rounds, one run of each per round."""
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(REPEATS):
        for name, fn in fns.items():
            t = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t)
    return best


def main() -> int:
    csv_text = USROP.read_text()
    lmap = load_log_map(VOLVE_MAP)
    rows = list(csv.DictReader(io.StringIO(csv_text)))
    md = np.array([float(r["Measured Depth m"]) for r in rows])
    wob = np.array([float(r["Weight on Bit kkgf"]) for r in rows])
    rop = np.array([float(r["Rate of Penetration m/h"]) for r in rows])
    las = lasio.LASFile()
    las.append_curve("DEPT", md, unit="m")
    las.append_curve("WOB", wob, unit="kkgf")
    las.append_curve("ROP", rop, unit="m/h")
    buf = io.StringIO()
    las.write(buf, version=2.0, fmt="%.12g")
    las_text = buf.getvalue()
    xml_text = ('<logs version="1.4.1.1"><log><indexType>measured depth</indexType>'
                "<indexCurve>DEPT</indexCurve><logData><mnemonicList>DEPT,WOB,ROP</mnemonicList>"
                "<unitList>m,kkgf,m/h</unitList>"
                + "".join(f"<data>{float(a)!r},{float(b)!r},{float(c)!r}</data>"
                          for a, b, c in zip(md, wob, rop, strict=True))
                + "</logData></log></logs>")
    n = len(rows)
    plain: LogMap = DEFAULT_MAP
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "v.mcap"
        results = best_interleaved({
            "floor": lambda: list(csv.reader(io.StringIO(csv_text))),
            "CSV (csv_log + map)": lambda: map_log(parse_csv_log(csv_text, "c", ",", lmap.null_values), lmap),
            "LAS 2.0 (lasio + map)": lambda: map_log(parse_las(las_text, "l"), plain),
            "WITSML log (defusedxml + map)": lambda: map_log(parse_log(xml_text, "x"), plain),
            "import": lambda: import_well(XML, USROP, out, log_map=VOLVE_MAP, md_to_m=883.0),
        })
    floor = results.pop("floor")
    t_all = results.pop("import")
    print(f"{n} rows, best of {REPEATS} interleaved rounds")
    print(f"  {'csv.reader alone':32s} {n / floor:12,.0f} rows/s")
    for name, t in results.items():
        print(f"  {name:32s} {n / t:12,.0f} rows/s   {floor / t:5.2f} x csv.reader")
    print(f"  whole import of the 12 1/4 in section (7,802 WOB + 6,986 steering + 10 surveys): "
          f"{t_all:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
