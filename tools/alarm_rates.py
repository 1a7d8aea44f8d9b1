"""The alarm figures of the bundled real bags: replay each online, print summary.json's alarm block.

    .venv/bin/python tools/alarm_rates.py [OUT_DIR]

Each Volve bag is replayed with its params (``bags/<section>_params.yaml``; the ``_rt`` bags
with their section's) and ``--calibration online``; the table gives the share of advisories
per status, of the hole drilled under WARN, and per raised flag its share and its switches
per 10 m (docs/limits.md). The targets: WARN on at most 20 % of the advisories, no flag
switching more than once per 10 m on average.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BAGS = {  # bag stem: params stem
    "volve_f9a_12in": "volve_f9a_12in", "volve_f9a_8in": "volve_f9a_8in",
    "volve_f9a_12in_rt": "volve_f9a_12in", "volve_f9a_8in_rt": "volve_f9a_8in",
    "volve_f10_17in": "volve_f10_17in", "volve_f10_8in": "volve_f10_8in",
}


def main() -> int:
    out_root = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="alarm_rates_"))
    cli = REPO / ".venv" / "bin" / "bha-advisor"
    for bag, params in BAGS.items():
        out = out_root / bag
        run = subprocess.run([str(cli), "replay", str(REPO / "bags" / f"{bag}.mcap"), "--params",
                              str(REPO / "bags" / f"{params}_params.yaml"), "--calibration", "online",
                              "--out", str(out), "--no-progress"],
                             capture_output=True, text=True, check=False)
        if run.returncode:
            print(f"{bag}: replay failed (exit {run.returncode}): {run.stderr.strip()[-500:]}")
            continue
        a = json.loads((out / "summary.json").read_text())["alarms"]
        sf, sd = a["status_fraction"], a["status_fraction_of_drilled"]
        print(f"{bag}: {a['advisories']} advisories over {a['md_span_m']:.0f} m: OK {sf['OK']:.3f} "
              f"WARN {sf['WARN']:.3f} ERROR {sf['ERROR']:.3f}; of the {a['drilled_m']:.0f} m drilled "
              f"WARN {sd['WARN']:.3f} ERROR {sd['ERROR']:.3f}")
        for name, v in sorted(a["flags"].items(), key=lambda kv: -kv[1]["switches_per_10m"]):
            print(f"    {name:<26}{v['severity']:<6} on {v['fraction']:.3f}  switches {v['switches']:>5}  "
                  f"per 10 m {v['switches_per_10m']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
