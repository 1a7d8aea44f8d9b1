"""The well report: HTML whose images exist and whose tables equal summary.json; bad replay folders."""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from bha_advisor.bag.bags import BagWriter, read_all
from bha_advisor.jobs.replay import replay
from bha_advisor.msgs.messages import INPUT_TOPICS, sample_to_dict
from bha_advisor.params.table import params_from_yaml
from bha_advisor.twin.advisor import SteeringSample, WobSample
from bha_advisor.units import DEG_PER_100FT_PER_DEG_PER_30M, unit_system
from bha_advisor.view.report import (
    PROJECTED_LABEL,
    ReportResult,
    advisory_number_fields,
    build_report,
    depth_tracks_figure,
    load_tracks,
    well_path_figure,
)

REPO = Path(__file__).resolve().parents[1]
BAG = REPO / "bags" / "synthetic.mcap"
PARAMS = params_from_yaml(REPO / "bha_advisor" / "config" / "advisor_params.yaml")
MIN_PNG_BYTES = 10_000  # a drawn figure, not an empty canvas


class _Page(HTMLParser):
    """Images and tables (by class) of a page, cells as text."""

    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.tables: dict[str, list[list[str]]] = {}
        self._table: str | None = None
        self._cell: list[str] | None = None
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "img":
            self.images.append(str(a["src"]))
        elif tag == "table":
            self._table = str(a.get("class") or "")
            self.tables[self._table] = []
        elif tag == "tr" and self._table is not None:
            self.tables[self._table].append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th") and self._cell is not None and self._table is not None:
            self.tables[self._table][-1].append("".join(self._cell))
            self._cell = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data: str) -> None:
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)


def parse(path: Path) -> _Page:
    p = _Page()
    p.feed(path.read_text(encoding="utf-8"))
    return p


@pytest.fixture(scope="module")
def replayed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("replay")
    replay(BAG, out, PARAMS, progress=False)
    return out


@pytest.fixture(scope="module")
def report(replayed: Path, tmp_path_factory: pytest.TempPathFactory) -> ReportResult:
    """The report of the calibration-off replay, built once for the tests that only read it."""
    return build_report(replayed, tmp_path_factory.mktemp("rep"))


def _assert_images_drawn(page: _Page, folder: Path) -> None:
    assert page.images
    for src in page.images:
        png = folder / src
        assert png.is_file() and png.stat().st_size > MIN_PNG_BYTES, src
        px = np.asarray(Image.open(png).convert("L"), dtype=float)
        assert px.std() > 10.0, f"{src} is blank"


def test_report_images_exist_and_tables_match_the_summary(replayed: Path, report: ReportResult) -> None:
    res = report
    assert res.missing == []
    page = parse(res.html_path)
    _assert_images_drawn(page, res.html_path.parent)
    assert {"tracks.png", "well_path.png", "interval_errors.png"} <= set(page.images)
    summary = json.loads((replayed / "summary.json").read_text())
    rows = page.tables["scores"][1:]
    assert [r[0] for r in rows] == list(summary["scores"])
    for r in rows:
        s = summary["scores"][r[0]]
        assert int(r[1]) == s["intervals"]
        for cell, key in zip(
            r[2:],
            (
                "mean_measured_deg_per_30m",
                "mean_predicted_deg_per_30m",
                "mae_deg_per_30m",
                "rms_deg_per_30m",
                "bias_deg_per_30m",
            ),
            strict=True,
        ):
            assert float(cell) == pytest.approx(s[key], rel=1e-3, abs=1e-4), (r[0], key)
    header = dict((r[0], r[1]) for r in page.tables["header"][1:])
    assert header["bag"] == str(BAG) and header["well"] == "synthetic"
    assert header["formulation / upper stabilizer"] == "consistent / blocked"
    assert header["software"].startswith("bha_advisor ")
    text = " ".join(page.text)
    assert "not available: summary.json has no hindcast block" in text  # calibration off: no hindcast


def test_field_units_scale_the_tables(replayed: Path, tmp_path: Path) -> None:
    res = build_report(replayed, tmp_path / "rep", units="field")
    page = parse(res.html_path)
    summary = json.loads((replayed / "summary.json").read_text())
    assert "deg/100 ft" in page.tables["scores"][0][2]
    mae = float(page.tables["scores"][1][4])
    assert mae == pytest.approx(
        summary["scores"]["all"]["mae_deg_per_30m"] * DEG_PER_100FT_PER_DEG_PER_30M, rel=1e-3
    )
    assert dict((r[0], r[1]) for r in page.tables["header"][1:])["units"] == "field"


def test_hindcast_and_calibration_blocks_are_tabled_when_present(replayed: Path, tmp_path: Path) -> None:
    folder = tmp_path / "with_twin"
    shutil.copytree(replayed, folder)
    summary = json.loads((folder / "summary.json").read_text())
    summary["hindcast"] = {
        "intervals": 19,
        "rms_inclination_error_deg": {"calibrated": 0.031, "uncalibrated": 0.21, "constant_rate": 0.083},
        "rms_azimuth_error_deg": {"calibrated": 0.12, "uncalibrated": 0.4, "constant_rate": 0.15},
        "coverage_2sigma": 0.947,
    }
    summary["calibration"] = {
        "parameters": {
            "steering_gain": {"value": 1.23, "sigma": 0.05},
            "gravity_gain": {"value": 0.91, "sigma": 0.02},
            "build_bias_deg_per_30m": {"value": 0.004, "sigma": 0.01},
            "walk_bias_deg_per_30m": {"value": -0.002, "sigma": 0.01},
        },
        "updates": 19,
        "outliers": 1,
    }
    (folder / "summary.json").write_text(json.dumps(summary))
    page = parse(build_report(folder).html_path)
    hc = {r[0]: (float(r[1]), float(r[2])) for r in page.tables["hindcast"][1:]}
    for p in ("calibrated", "uncalibrated", "constant_rate"):
        assert hc[p] == (
            pytest.approx(summary["hindcast"]["rms_inclination_error_deg"][p]),
            pytest.approx(summary["hindcast"]["rms_azimuth_error_deg"][p]),
        )
    cal = {r[0]: (float(r[1]), float(r[2])) for r in page.tables["calibration"][1:]}
    for name, v in summary["calibration"]["parameters"].items():
        assert cal[name] == (pytest.approx(v["value"]), pytest.approx(v["sigma"]))
    assert "2σ coverage: 0.947" in " ".join(page.text)


@pytest.mark.parametrize("content", [None, "{not json", "[1, 2]", "\udcff"])
def test_missing_or_corrupt_summary_gives_a_report_that_says_so(
    replayed: Path, tmp_path: Path, content: str | None
) -> None:
    folder = tmp_path / "bad"
    shutil.copytree(replayed, folder)
    s = folder / "summary.json"
    if content is None:
        s.unlink()
    elif content == "\udcff":
        s.write_bytes(b"\xff\xfe{")
    else:
        s.write_text(content)
    res = build_report(folder)
    assert len(res.missing) == 1 and "summary.json" in res.missing[0]
    page = parse(res.html_path)
    text = " ".join(page.text)
    assert "Missing from this report" in text and "summary.json" in text
    _assert_images_drawn(page, res.html_path.parent)  # the tracks still come from the advisories


def test_bag_without_surveys_and_missing_advisories(tmp_path: Path) -> None:
    bag = tmp_path / "no_surveys.mcap"
    with BagWriter(bag) as w:
        for k in range(50):
            t = 1_000_000_000 * (k + 1)
            for smp in (WobSample(t, 150e3 + k, 1000.0 + k), SteeringSample(t + 1, 2e3)):
                type_name, d = sample_to_dict(smp)
                w.write(INPUT_TOPICS[type_name], type_name, d, smp.stamp_ns)
    out = tmp_path / "replay"
    replay(bag, out, PARAMS, progress=False)
    res = build_report(out)
    text = " ".join(parse(res.html_path).text)
    assert any("no survey station" in m for m in res.missing)
    assert "not available: 0 survey station(s)" in text
    (out / "advisories.mcap").unlink()
    res = build_report(out)
    assert "advisories.mcap is missing" in res.missing
    assert "not available: no advisories to draw" in " ".join(parse(res.html_path).text)


def test_cli_report_says_where_and_refuses_a_missing_folder(replayed: Path, tmp_path: Path) -> None:
    cli = [sys.executable, "-m", "bha_advisor.cli", "report"]
    ok = subprocess.run(
        [*cli, str(replayed), "--out", str(tmp_path / "r")],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert ok.returncode == 0, ok.stderr
    assert f"wrote {tmp_path / 'r' / 'report.html'}" in ok.stdout
    bad = subprocess.run(
        [*cli, str(tmp_path / "nowhere")], capture_output=True, text=True, timeout=300, check=False
    )
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "not a replay folder" in bad.stderr


def test_report_output_is_atomic_and_never_the_input(replayed: Path, tmp_path: Path) -> None:
    folder = tmp_path / "copy"
    shutil.copytree(replayed, folder)
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    res = build_report(folder)
    after = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    assert before == after  # the replay's own files are untouched
    assert not [p for p in res.html_path.parent.iterdir() if p.name.endswith(".tmp")]
    assert math.isfinite(res.html_path.stat().st_size)


def test_online_calibration_report_tables_the_twin(online: Path, online_report: ReportResult) -> None:
    summary = json.loads((online / "summary.json").read_text())
    res = online_report
    page = parse(res.html_path)
    assert {"hindcast_errors.png", "calibration.png"} <= set(page.images)  # the advisories carry the twin
    _assert_images_drawn(page, res.html_path.parent)
    hc = {r[0]: (float(r[1]), float(r[2])) for r in page.tables["hindcast"][1:]}
    for p in ("calibrated", "uncalibrated", "constant_rate"):
        assert hc[p] == (
            pytest.approx(summary["hindcast"]["rms_inclination_error_deg"][p], rel=1e-3),
            pytest.approx(summary["hindcast"]["rms_azimuth_error_deg"][p], rel=1e-3),
        )
    cal = {r[0]: (float(r[1]), float(r[2])) for r in page.tables["calibration"][1:]}
    for name, v in summary["calibration"]["parameters"].items():
        assert cal[name] == (
            pytest.approx(v["value"], rel=1e-3, abs=1e-6),
            pytest.approx(v["sigma"], rel=1e-3),
        )


def test_report_files_are_readable(report: ReportResult) -> None:
    res = report
    for p in [res.html_path, *res.images]:
        assert p.stat().st_mode & 0o444 == 0o444, p  # not mkstemp's 0600


@pytest.fixture(scope="module")
def online(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("online")
    replay(BAG, out, {**PARAMS, "calibration.mode": "online"}, progress=False)
    return out


@pytest.fixture(scope="module")
def online_report(online: Path) -> ReportResult:
    """The report of the calibration-online replay (in its folder), built once for the tests that read it."""
    return build_report(online)


def _lines(ax: Any, label: str) -> list[np.ndarray]:
    """The (n, 2) data of the lines of ``ax`` with that legend label."""
    return [np.column_stack([ln.get_xdata(), ln.get_ydata()]) for ln in ax.lines if ln.get_label() == label]


def test_the_well_path_draws_the_advisories_projection(online: Path, online_report: ReportResult) -> None:
    """The projection line of the well-path figure is the last advisory's projected bit and
    station ahead (fields decoded from the MCAP, compared to rel 1e-12), and the report tables
    them; the sigma cone's ends lie (ahead length) x sigma from the station ahead."""
    advisories = [m.decode() for m in read_all(online / "advisories.mcap")[0]]
    last = [a for a in advisories if math.isfinite(a.projected_tvd_ahead_m)][-1]
    tracks = load_tracks(online / "advisories.mcap")
    fig, proj = well_path_figure(tracks, unit_system("si"))
    assert proj is not None
    section, plan = fig.axes[0], fig.axes[1]
    az = tracks.surveys[-1, 2]
    assert az == last.survey_azimuth_rad  # the section runs along the newest station
    ends = [(getattr(last, f"projected_tvd_{w}_m"), getattr(last, f"projected_north_{w}_m"),
             getattr(last, f"projected_east_{w}_m")) for w in ("at_bit", "ahead")]
    (drawn,) = _lines(section, PROJECTED_LABEL)
    want = np.array([[n * math.cos(az) + e * math.sin(az), t] for t, n, e in ends])
    assert drawn == pytest.approx(want, rel=1e-12, abs=1e-9)
    (drawn,) = _lines(plan, PROJECTED_LABEL)
    assert drawn == pytest.approx(np.array([[e, n] for _, n, e in ends]), rel=1e-12, abs=1e-9)
    length = last.projected_md_ahead_m - last.projected_md_at_bit_m
    across_azimuth = last.projected_azimuth_ahead_sigma_rad * math.sin(last.projected_inclination_ahead_rad)
    for ax, sigma in ((section, last.projected_inclination_ahead_sigma_rad), (plan, across_azimuth)):
        cone = [ln for ln in ax.lines if ln.get_linestyle() == ":"]
        assert len(cone) == 2
        tip = _lines(ax, PROJECTED_LABEL)[0][1]
        # in the plane of the view the cone's ends are at most (ahead length) x sigma from the station
        gaps = [float(np.linalg.norm(np.column_stack([c.get_xdata(), c.get_ydata()])[1] - tip)) for c in cone]
        assert gaps[0] == pytest.approx(gaps[1], rel=1e-9)
        assert 0.0 < gaps[0] <= length * sigma * (1 + 1e-9)
    fig, notes = depth_tracks_figure(tracks, unit_system("si"))
    inclination, azimuth = fig.axes[6], fig.axes[7]
    deg = 180.0 / math.pi
    for ax, name in ((inclination, "inclination"), (azimuth, "azimuth")):
        for where, label in (("at_bit", "projected at bit"), ("ahead", "projected ahead")):
            (line,) = _lines(ax, label)
            rows = [a for a in advisories if math.isfinite(getattr(a, f"projected_{name}_{where}_rad"))]
            rows.sort(key=lambda a: getattr(a, f"projected_md_{where}_m"))
            want = np.array([[getattr(a, f"projected_{name}_{where}_rad") * deg,
                              getattr(a, f"projected_md_{where}_m")] for a in rows])
            assert line == pytest.approx(want, rel=1e-12)
    assert not [n for n in notes if "projected" in n or "toolface" in n]
    res = online_report
    table = parse(res.html_path).tables["projection"]
    assert [r[0] for r in table[1:]] == ["bit", "ahead"]
    assert float(table[2][1]) == pytest.approx(last.projected_md_ahead_m, rel=1e-3)  # 4 significant digits
    assert float(table[2][6]) == pytest.approx(last.projected_tvd_ahead_m, rel=1e-3)


def test_calibration_off_draws_no_projection_and_says_so(replayed: Path, report: ReportResult) -> None:
    tracks = load_tracks(replayed / "advisories.mcap")
    _, proj = well_path_figure(tracks, unit_system("si"))
    assert proj is None
    text = " ".join(parse(report.html_path).text)
    assert "the twin's projection: not in the advisories (calibration off)" in text
    assert "projected inclination: not in the advisories (calibration off)" in text


def test_the_report_columns_are_the_message_fields(replayed: Path) -> None:
    """Every numeric scalar field of Advisory.msg is a column, and nothing else is."""
    text = (REPO / "msg_defs" / "bha_advisor_msgs" / "msg" / "Advisory.msg").read_text()
    names = set(re.findall(r"^(?:float64|uint32|uint8) ([a-z_0-9]+)\s*$", text, flags=re.M))
    tracks = load_tracks(replayed / "advisories.mcap")
    assert set(tracks.columns) == names == set(advisory_number_fields())
    advisories = [m.decode() for m in read_all(replayed / "advisories.mcap")[0]]
    assert tracks.columns["wob_n"].tolist() == pytest.approx([a.wob_n for a in advisories], nan_ok=True)
