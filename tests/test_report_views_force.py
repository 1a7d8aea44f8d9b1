"""The report and Rerun draw one force convention: the same magnitudes and toolfaces.

One replay through the CLI (``replay --plan --calibration online --rerun``) and one report
through the CLI; the report's force and toolface tracks and Rerun's (read back from the .rrd)
must be equal for every advisory (rel 1e-12) under the same labels; the report's first box, the
Rerun ratio/toolface tracks and advice panel and the CLI's printed line show the last
advisory's ratio, toolface and advice line.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_report import parse
from test_rerun import column, read_rrd

from bha_advisor.bag.bags import read_all
from bha_advisor.units import unit_system
from bha_advisor.view import rerun_sink as rs
from bha_advisor.view.advice import advice_rows, advice_summary, recommended_polar, toolface_deg
from bha_advisor.view.report import COMMANDED_LABEL, RECOMMENDED_LABEL, depth_tracks_figure, load_tracks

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


def test_report_and_rerun_draw_one_force_convention(run: tuple[Path, str, Any]) -> None:
    """The force and toolface tracks of the report and of Rerun: the same magnitudes (kN) and
    toolfaces ([0, 360) deg) for every advisory, under the same labels."""
    out, _, _ = run
    tracks = load_tracks(out / "advisories.mcap")
    fig, _ = depth_tracks_figure(tracks, unit_system("si"))
    force_ax, toolface_ax = fig.axes[1], fig.axes[3]
    chunks = read_rrd(out / "view.rrd")
    ok = np.isfinite(tracks.md_m)
    for ax, entity, scale in ((force_ax, rs.FORCE_RECOMMENDED, 1.0), (force_ax, rs.FORCE, 1.0),
                              (toolface_ax, rs.TOOLFACE_RECOMMENDED, 1.0)):
        label = rs.SERIES[entity][0]
        assert label in (RECOMMENDED_LABEL, COMMANDED_LABEL)
        (line,) = [x for x in ax.get_lines() if x.get_label() == label]
        report = np.asarray(line.get_xdata(), dtype=float)
        rerun = np.array([v[0] for v in column(chunks[entity], "Scalars:scalars")])  # type: ignore[index]
        assert len(rerun) == int(ok.sum()) == len(report)
        both = np.isfinite(report) | np.isfinite(rerun)
        assert both.sum() > 0.99 * len(report)
        assert report[both] * scale == pytest.approx(rerun[both], rel=1e-12), entity
    drawn = np.array(toolface_ax.get_lines()[0].get_xdata(), dtype=float)
    assert ((drawn[np.isfinite(drawn)] >= 0.0) & (drawn[np.isfinite(drawn)] < 360.0)).all()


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

