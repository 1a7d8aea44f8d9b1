"""The well report: HTML whose images exist and whose tables equal summary.json; bad replay folders."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from bha_advisor.bag.bags import BagWriter
from bha_advisor.jobs.replay import replay
from bha_advisor.msgs.messages import INPUT_TOPICS, sample_to_dict
from bha_advisor.params.table import params_from_yaml
from bha_advisor.twin.advisor import SteeringSample, WobSample
from bha_advisor.units import DEG_PER_100FT_PER_DEG_PER_30M
from bha_advisor.view.report import build_report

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


def _assert_images_drawn(page: _Page, folder: Path) -> None:
    assert page.images
    for src in page.images:
        png = folder / src
        assert png.is_file() and png.stat().st_size > MIN_PNG_BYTES, src
        px = np.asarray(Image.open(png).convert("L"), dtype=float)
        assert px.std() > 10.0, f"{src} is blank"


def test_report_images_exist_and_tables_match_the_summary(replayed: Path, tmp_path: Path) -> None:
    res = build_report(replayed, tmp_path / "rep")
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
    assert "not available: summary.json has no hindcast block" in text  # until the twin writes one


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


def test_online_calibration_report_tables_the_twin(tmp_path: Path) -> None:
    out = tmp_path / "online"
    replay(BAG, out, {**PARAMS, "calibration.mode": "online"}, progress=False)
    summary = json.loads((out / "summary.json").read_text())
    res = build_report(out)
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


def test_report_files_are_readable(replayed: Path, tmp_path: Path) -> None:
    res = build_report(replayed, tmp_path / "rep")
    for p in [res.html_path, *res.images]:
        assert p.stat().st_mode & 0o444 == 0o444, p  # not mkstemp's 0600
