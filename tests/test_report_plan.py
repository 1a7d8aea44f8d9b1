"""The well plan in the views: the drawn plan is the plan file's stations, the report's
plan-vs-actual panel and first box read the replay's plan block.

The plan files are parsed here on their own (csv, xml.etree) and their positions computed by
wellpathpy's minimum curvature (an independent implementation). Tolerance: 1e-6 m in float64
(the report and :func:`drawn_plan`).
"""

from __future__ import annotations

import csv
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import wellpathpy.mincurve as wellpathpy_mincurve  # the test extra: an independent minimum curvature
from test_report import parse

from bha_advisor.importers.plan import read_plan
from bha_advisor.jobs.replay import replay
from bha_advisor.params.record import assembly_rows
from bha_advisor.params.table import params_from_yaml
from bha_advisor.units import unit_system
from bha_advisor.view.path_drawing import PLAN_STEP_M, drawn_plan, plan_xy, section_xy
from bha_advisor.view.report import (
    PLAN_LABEL,
    PLAN_STATIONS_LABEL,
    build_report,
    load_tracks,
    well_path_figure,
)

REPO = Path(__file__).resolve().parents[1]
BAG = REPO / "bags" / "synthetic.mcap"
SYNTHETIC_PLAN = REPO / "bags" / "synthetic_plan.csv"
F9A_PLAN = REPO / "bags" / "volve_f9a_plan_reconstructed.xml"
PARAMS = params_from_yaml(REPO / "bha_advisor" / "config" / "advisor_params.yaml")
TOL_M = 1e-6


def csv_stations(path: Path) -> np.ndarray:
    """(md m, inclination deg, azimuth deg) of a plan CSV whose header names m and deg."""
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["md [m]", "inc [deg]", "azi [deg]"]
    return np.array([[float(v) for v in r] for r in rows[1:]])


def witsml_stations(path: Path) -> np.ndarray:
    ns = {"w": "http://www.witsml.org/schemas/1series"}
    out = []
    for st in ET.parse(path).getroot().iter("{http://www.witsml.org/schemas/1series}trajectoryStation"):
        md, inc, azi = (st.find(f"w:{k}", ns) for k in ("md", "incl", "azi"))
        assert md is not None and inc is not None and azi is not None
        assert (md.get("uom"), inc.get("uom"), azi.get("uom")) == ("m", "dega", "dega")
        out.append([float(md.text or ""), float(inc.text or ""), float(azi.text or "")])
    return np.array(out)


def wellpathpy_tne(stations: np.ndarray) -> np.ndarray:
    """(TVD, north, east) of the stations by wellpathpy, from (0, 0, 0) at the first."""
    md, inc, azi = stations.T
    tvd, north, east, _ = wellpathpy_mincurve.minimum_curvature(md, inc, azi)
    return np.column_stack([tvd, north, east])


@pytest.mark.parametrize("tie_md_m", [505.0, 510.0, 0.0])
def test_drawn_plan_is_the_plan_files_stations(tie_md_m: float) -> None:
    """The stations drawn are the file's from the tie md on, at wellpathpy's positions moved by
    one shift (1e-6 m); the line starts at the tie-in, passes through every station and its
    points are at most PLAN_STEP_M apart in md."""
    ref = witsml_stations(F9A_PLAN)
    tie_in = (12.0, -3.0, 4.5)
    d = drawn_plan(read_plan(F9A_PLAN), tie_md_m, tie_in)
    assert d is not None
    keep = ref[:, 0] >= tie_md_m
    assert d.station_md_m == pytest.approx(ref[keep, 0], abs=0.0)
    want = wellpathpy_tne(ref)[keep]
    shift = d.stations[0] - want[0]
    assert np.abs(d.stations - (want + shift)).max() < TOL_M
    assert d.line[0] == pytest.approx(np.array(tie_in), abs=1e-9)
    if tie_md_m in ref[:, 0]:  # tied at a station: that station is the tie-in
        assert d.stations[0] == pytest.approx(np.array(tie_in), abs=1e-9)
    for md, pos in zip(d.station_md_m, d.stations, strict=True):
        (k,) = np.flatnonzero(d.md_m == md)
        assert np.abs(d.line[k] - pos).max() < 1e-9
    assert np.diff(d.md_m).max() <= PLAN_STEP_M + 1e-9 and (np.diff(d.md_m) > 0).all()
    cut = d.until(tie_md_m + 100.0)  # Rerun draws the plan to 100 m beyond the newest station
    assert cut.md_m.max() <= tie_md_m + 100.0 and cut.station_md_m.max() <= tie_md_m + 100.0
    assert np.array_equal(cut.line, d.line[: len(cut.md_m)]) and len(cut.md_m) >= 2
    assert drawn_plan(read_plan(F9A_PLAN), float(ref[-1, 0]) + 1.0) is None  # tied beyond its end
    assert drawn_plan(read_plan(F9A_PLAN), math.nan) is None


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("planned")
    replay(BAG, out, {**PARAMS, "advisor.plan_file": str(SYNTHETIC_PLAN), "calibration.mode": "online"},
           progress=False)
    return out


def _line(ax: object, label: str) -> np.ndarray:
    (line,) = [x for x in ax.get_lines() if x.get_label() == label]  # type: ignore[attr-defined]
    return np.column_stack([line.get_xdata(), line.get_ydata()])


def test_report_draws_the_plan_files_stations(planned: Path) -> None:
    """In the section (along the newest station's azimuth) and the plan view, the plan's stations
    are the CSV's at wellpathpy's positions, tied at the first survey station (1e-6 m)."""
    tracks = load_tracks(planned / "advisories.mcap")
    ref = csv_stations(SYNTHETIC_PLAN)
    assert tracks.surveys[0, 0] == ref[0, 0]  # the bag's first station is the plan's first md
    want = wellpathpy_tne(ref)  # tied at the first station: (0, 0, 0) there, as the surveyed path
    fig, _ = well_path_figure(tracks, unit_system("si"), read_plan(SYNTHETIC_PLAN), [])
    section, plan_view = fig.axes[0], fig.axes[1]
    az = float(tracks.surveys[-1, 2])
    assert np.abs(_line(section, PLAN_STATIONS_LABEL) - section_xy(want, az)).max() < TOL_M
    pv = plan_xy(want) * [1.0, -1.0]  # the report's plan view has north up
    assert np.abs(_line(plan_view, PLAN_STATIONS_LABEL) - pv).max() < TOL_M
    assert len(_line(section, PLAN_LABEL)) > len(ref)  # the path between the stations, sampled


def test_report_first_box_and_offsets_are_the_plan_block(planned: Path, tmp_path: Path) -> None:
    res = build_report(planned, tmp_path / "rep")
    assert res.missing == []
    page = parse(res.html_path)
    box = dict((r[0], r[1]) for r in page.tables["first"][1:])
    summary = json.loads((planned / "summary.json").read_text())
    last = summary["plan"]["stations"][-1]
    text = box["against the plan at the last survey"]
    assert f"md {last['md_m']:.1f} m" in text
    assert f"{abs(last['high_m']):.2f} m {'high' if last['high_m'] >= 0 else 'low'}" in text
    assert f"{abs(last['right_m']):.2f} m {'right' if last['right_m'] >= 0 else 'left'}" in text
    assert f"({last['distance_sigma']:.1f} σ)" in text
    assert f"toolface {last['arc_back_toolface_deg']:.0f}°" in text
    assert box["well"] == "synthetic" and str(SYNTHETIC_PLAN) in box["plan"]
    assert box["assembly"].startswith(assembly_rows(summary["params"])[0][1])  # the file (or none) and hash
    assert "collar OD 184.2 mm" in box["assembly"]
    # the offsets panel: high and right of the plan per survey, as the block has them
    fig, _ = well_path_figure(load_tracks(planned / "advisories.mcap"), unit_system("si"),
                              read_plan(SYNTHETIC_PLAN), summary["plan"]["stations"])
    offsets = fig.axes[2]
    md = [s["md_m"] for s in summary["plan"]["stations"]]
    high = _line(offsets, "survey: high of the plan")
    assert high[:, 1] == pytest.approx(md, abs=1e-9)
    assert high[:, 0] == pytest.approx([s["high_m"] for s in summary["plan"]["stations"]], abs=1e-9)
    assert high[-1, 0] > 1.0  # the synthetic well builds away above its straight plan


def test_report_without_a_plan_file_says_so(planned: Path, tmp_path: Path) -> None:
    """A plan file the summary names but that is gone is named in the missing list; the rest is drawn."""
    folder = tmp_path / "copy"
    folder.mkdir()
    for name in ("advisories.mcap", "summary.json"):
        (folder / name).write_bytes((planned / name).read_bytes())
    summary = json.loads((folder / "summary.json").read_text())
    summary["plan"]["file"] = str(tmp_path / "gone.csv")
    (folder / "summary.json").write_text(json.dumps(summary))
    res = build_report(folder, tmp_path / "rep")
    assert any("gone.csv" in m for m in res.missing), res.missing
    assert (tmp_path / "rep" / "well_path.png").is_file()
    # --plan given to the report wins over the summary's file
    res = build_report(folder, tmp_path / "rep2", plan_file=SYNTHETIC_PLAN)
    assert res.missing == []


def test_report_flags_are_coloured_by_severity(planned: Path) -> None:
    """Each raised flag's column (its marks and its label) has its severity's colour
    (twin/alarms.SEVERITY; the synthetic bag raises WARN and ERROR flags)."""
    from matplotlib.colors import to_hex

    from bha_advisor.twin.alarms import SEVERITY, AdvisoryFlag
    from bha_advisor.view.advice import severity_hex
    from bha_advisor.view.report import depth_tracks_figure

    fig, _ = depth_tracks_figure(load_tracks(planned / "advisories.mcap"), unit_system("si"))
    flags_ax = fig.axes[8]
    names = [t.get_text() for t in flags_ax.get_xticklabels()]
    severities = {SEVERITY[AdvisoryFlag[n]] for n in names}
    assert len(severities) >= 2, names  # more than one colour to tell apart
    for tick in flags_ax.get_xticklabels():
        assert to_hex(tick.get_color()) == severity_hex(SEVERITY[AdvisoryFlag[tick.get_text()]])
    for row, coll in enumerate(flags_ax.collections):
        assert to_hex(coll.get_facecolor()[0]) == severity_hex(SEVERITY[AdvisoryFlag[names[row]]])
