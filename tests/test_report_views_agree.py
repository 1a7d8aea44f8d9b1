"""The report, the Rerun recording and the CLI say the same advice: ratio, toolface, the line.

One replay through the CLI (``replay --plan --calibration online --rerun``) and one report
through the CLI; the last advisory with a depth, decoded from the replay's MCAP, is the
reference. The report's first box, the Rerun tracks and advice panel (read back from the .rrd)
and the CLI's printed advice line must show that advisory's values: the float tracks exactly
(float64 scalars), the printed ones as formatted by ``view/advice.advice_rows``.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from test_report import parse
from test_rerun import column, read_rrd

from bha_advisor.bag.bags import read_all
from bha_advisor.view import rerun_sink as rs
from bha_advisor.view.advice import advice_rows, advice_summary, recommended_polar, toolface_deg

REPO = Path(__file__).resolve().parents[1]
BAG = REPO / "bags" / "synthetic.mcap"
PLAN = REPO / "bags" / "synthetic_plan.csv"
CLI = Path(sys.executable).with_name("bha-advisor")


def _run(*args: str | Path) -> subprocess.CompletedProcess[str]:
    res = subprocess.run([str(CLI), *map(str, args)], capture_output=True, text=True, timeout=900,
                         check=False)
    assert res.returncode == 0, res.stdout + res.stderr
    return res


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str, Any]:
    out = tmp_path_factory.mktemp("agree") / "replay"
    printed = _run("replay", BAG, "--plan", PLAN, "--calibration", "online", "--out", out,
                   "--rerun", out / "view.rrd")
    _run("report", out)
    advisories = [m.decode() for m in read_all(out / "advisories.mcap")[0]]
    with_depth = [a for a in advisories if math.isfinite(a.bit_depth_m) or math.isfinite(a.survey_md_m)]
    return out, printed.stdout + printed.stderr, with_depth[-1]


def test_the_last_advisory_carries_ratio_toolface_and_a_line(run: tuple[Path, str, Any]) -> None:
    _, _, last = run
    assert 0.0 <= last.recommended_steering_ratio_pct <= 100.0
    assert math.isfinite(last.recommended_toolface_rad)
    assert last.advice


def test_report_rerun_and_cli_agree(run: tuple[Path, str, Any]) -> None:
    out, printed, last = run
    ratio, tf_deg = last.recommended_steering_ratio_pct, toolface_deg(last.recommended_toolface_rad)
    want = dict(advice_rows(advice_summary(last), 1e-3, "kN"))
    # the CLI prints the advisory's advice line
    assert last.advice in printed
    # the report's first box: the same advisory, the same line and setting
    box = dict((r[0], r[1]) for r in parse(out / "report" / "report.html").tables["first"][1:])
    assert box["latest advice"] == last.advice
    assert box["steering ratio"] == want["steering ratio"]
    assert box["steering ratio"].startswith(f"{ratio:.0f} % at toolface {tf_deg:.0f}°")
    # Rerun: the last row of the ratio and toolface tracks, and the advice panel's last text
    chunks = read_rrd(out / "view.rrd")
    md_cm = round((last.bit_depth_m if math.isfinite(last.bit_depth_m) else last.survey_md_m) * 100)
    for entity, value in ((rs.RATIO_RECOMMENDED, ratio), (rs.TOOLFACE_RECOMMENDED, recommended_polar(
            last.recommended_force_n, last.recommended_force_magnitude_n, last.recommended_toolface_rad)[1])):
        at = [int(v) for v in column(chunks[entity], rs.MD_TIMELINE)]
        got = [v[0] for v in column(chunks[entity], "Scalars:scalars")]  # type: ignore[index]
        assert at[-1] == md_cm and got[-1] == value, entity
    at = [int(v) for v in column(chunks[rs.ADVICE], rs.MD_TIMELINE)]
    texts = [v[0] for v in column(chunks[rs.ADVICE], "TextDocument:text")]  # type: ignore[index]
    assert at[-1] == md_cm
    head = texts[-1].splitlines()[0]  # "**STATUS** at md ... m: <the advice line>"
    assert head.endswith(f": {last.advice}"), head
    assert f"**steering ratio**: {want['steering ratio']}" in texts[-1]

