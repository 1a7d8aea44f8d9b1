"""The Rerun view: recordings that verify and read back, a real-browser render, live modes."""

from __future__ import annotations

import itertools
import math
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bha_advisor_msgs.msg import Advisory
from browser import free_port, kill_group, screenshot
from PIL import Image
from rerun.chunk import RrdReader
from rosutil import Harness, start_node, stop_node

from bha_advisor.bag.bags import read_all
from bha_advisor.jobs.replay import replay
from bha_advisor.model import tendency
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.alarms import Severity
from bha_advisor.view import rerun_sink as rs
from bha_advisor.view import tendency_image as ti

REPO = Path(__file__).resolve().parents[1]
BAG = REPO / "bags" / "synthetic.mcap"
PLAN_FILE = REPO / "bags" / "synthetic_plan.csv"  # the plan the synthetic bag follows
PARAMS_FILE = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
RERUN = Path(sys.executable).with_name("rerun")
ALL_ENTITIES = {
    rs.WOB,
    rs.FORCE,
    rs.FORCE_RECOMMENDED,
    rs.FORCE_MAX,
    rs.RATIO_FULL,
    rs.BUILD_PREDICTED,
    rs.BUILD_TARGET,
    rs.BUILD_MEASURED,
    rs.TURN_MEASURED,
    rs.INC_SURVEYED,
    rs.INC_CHORD,
    rs.TILT,
    rs.OVERGAUGE,
    rs.BUILD_PHYSICS,
    rs.BUILD_CAL_HI,
    rs.INC_PROJECTED,
    rs.INC_AHEAD,
    rs.AZI_SURVEYED,
    rs.AZI_PROJECTED,
    rs.AZI_AHEAD_HI,
    rs.TOOLFACE_CURVATURE,
    rs.TOOLFACE_RECOMMENDED,
    rs.TURN_PREDICTED,
    f"{rs.CALIBRATION}/steering_gain",
    f"{rs.CALIBRATION}/gravity_gain_plus_sigma",
    rs.SECTION_SURVEYED,
    rs.SECTION_AHEAD,
    rs.PLAN_SURVEYED,
    rs.PLAN_AHEAD,
    rs.PATH_SURVEYED,
    rs.PATH_AHEAD,
    f"{rs.SECTION}/grid",
    f"{rs.SECTION}/depth_labels",
    f"{rs.PLAN}/grid",
    f"{rs.PATH3D}/grid",
    f"{rs.PATH3D}/north",
    rs.SECTION_BAND,
    rs.SECTION_STATIONS,
    rs.PLAN_BAND,
    rs.PLAN_STATIONS,
    rs.PATH_BAND,
    rs.PATH_STATIONS,
    rs.MAP_IMAGE,
    rs.MAP_POINT,
    rs.LOG,
    rs.ADVICE,
    rs.SECTION_WELL_PLAN,
    rs.PLAN_WELL_PLAN,
    rs.PATH_WELL_PLAN,
    rs.SECTION_PLAN_STATIONS,
    rs.PLAN_PLAN_STATIONS,
    rs.PATH_PLAN_STATIONS,
}
# The sandbox has no DNS: the web viewer's own fetches of external resources fail. Those
# are the only console errors tolerated; anything else fails the browser test.
EXTERNAL_FETCH_ERRORS = ("net::ERR_NAME_NOT_RESOLVED", "TypeError: Failed to fetch")


def assert_rrd_verifies(path: Path, tmp: Path) -> None:
    """`rerun rrd verify` accepts the file."""
    res = subprocess.run(
        [str(RERUN), "rrd", "verify", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ, XDG_CONFIG_HOME=str(tmp)),
        check=False,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "verified without error" in res.stdout + res.stderr


def read_rrd(path: Path) -> dict[str, list[object]]:
    """Chunks of an .rrd by entity path (without the leading slash)."""
    out: dict[str, list[object]] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a live recording saved by `rerun --save` has no footer
        for c in RrdReader(str(path)).stream().to_chunks():
            out.setdefault(str(c.entity_path).lstrip("/"), []).append(c)
    return out


def column(chunks: list[object], name: str) -> list[object]:
    vals: list[object] = []
    for c in chunks:
        rb = c.to_record_batch()  # type: ignore[attr-defined]
        if name in rb.schema.names:
            vals += rb.column(name).to_pylist()
    return vals


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    out = tmp_path_factory.mktemp("rr")
    params = {**params_from_yaml(PARAMS_FILE), "calibration.mode": "online",  # the twin's panels too
              "advisor.plan_file": str(PLAN_FILE)}  # and the plan's
    replay(BAG, out, params, progress=False, rerun_path=out / "replay.rrd")
    return out / "replay.rrd", out / "advisories.mcap"


def test_rrd_verifies(recording: tuple[Path, Path], tmp_path: Path) -> None:
    rrd, _ = recording
    assert_rrd_verifies(rrd, tmp_path)


def test_rrd_reads_back_with_entities_rows_and_values(recording: tuple[Path, Path]) -> None:
    rrd, mcap = recording
    chunks = read_rrd(rrd)
    assert ALL_ENTITIES <= set(chunks), ALL_ENTITIES - set(chunks)
    advisories = [m.decode() for m in read_all(mcap)[0]]
    pred = chunks[rs.BUILD_PREDICTED]
    md = column(pred, rs.MD_TIMELINE)
    # one row per advisory with a depth; the synthetic bag's WOB carries the bit depth, so all
    with_depth = [a for a in advisories if math.isfinite(a.survey_md_m) or a.wob_n == a.wob_n]
    assert len(md) == len(with_depth) == len(advisories)
    assert min(md) > 0  # never md 0 (the synthetic well starts at 1000 m)
    got = [v[0] for v in column(pred, "Scalars:scalars")]  # type: ignore[index]
    want = [a.build_rate_deg_per_30m for a in advisories]
    assert all((math.isnan(g) and math.isnan(w)) or g == w for g, w in zip(got, want, strict=True))
    wob = [v[0] for v in column(chunks[rs.WOB], "Scalars:scalars")]  # type: ignore[index]
    assert wob == pytest.approx([a.wob_n / 1000.0 for a in advisories], rel=1e-12, nan_ok=True)
    measured = column(chunks[rs.BUILD_MEASURED], "Scalars:scalars")
    assert len(measured) == 20  # one point per survey interval
    surveyed = column(chunks[rs.INC_SURVEYED], "Scalars:scalars")
    assert len(surveyed) == 21  # one point per station


def test_log_has_one_short_entry_per_change_of_status_or_flags(recording: tuple[Path, Path]) -> None:
    rrd, mcap = recording
    advisories = [m.decode() for m in read_all(mcap)[0]]
    changes = sum(
        1
        for k, (prev, a) in enumerate(zip([None, *advisories], advisories, strict=False))
        if k == 0 or (a.status, a.validity_mask) != (prev.status, prev.validity_mask)
    )
    chunks = read_rrd(rrd)
    texts = [v[0] for v in column(chunks[rs.LOG], "TextLog:text")]  # type: ignore[index]
    details = [v[0] for v in column(chunks[rs.LOG], "details")]  # type: ignore[index]
    assert len(texts) == changes < len(advisories) / 100
    assert texts[0].startswith("ERROR: +") and all(len(t) <= 80 for t in texts), texts
    assert any("command +" in d for d in details) and len(details) == len(texts)
    assert all(a != b for a, b in itertools.pairwise(texts))  # never the same row twice in a row


def test_tendency_map_marks_the_case_study_in_region_one() -> None:
    model, _ = build_from_params(params_from_yaml(PARAMS_FILE))
    tmap = ti.tendency_map(model)
    regions = tendency.tendency_grid(model).region
    assert regions.shape == (tendency.GRID_SIZE, tendency.GRID_SIZE)
    assert len(set(regions.ravel().tolist())) >= 3  # several regions are drawn
    x, y = tmap.pixel(*tendency.operating_point(model, 6.0))
    assert tuple(tmap.image[int(y), int(x)]) == tuple(ti.REGION_COLORS[1])  # the case study is in Region I
    # the axes' corners map to the plot's corners: the region colours lie inside them, not outside
    x0, y0 = tmap.pixel(tendency.K1_RANGE[0], 10 ** tendency.LOG_ETA_PSI_RANGE[0])
    x1, y1 = tmap.pixel(tendency.K1_RANGE[1], 10 ** tendency.LOG_ETA_PSI_RANGE[1])
    inside = tmap.image[int(y1) + 2 : int(y0) - 2, int(x0) + 2 : int(x1) - 2].reshape(-1, 3)
    colours = {tuple(c) for c in ti.REGION_COLORS[1:].tolist()}
    share = np.mean([tuple(c) in colours for c in inside[::37].tolist()])
    assert share > 0.8  # the legend covers a corner
    assert tuple(tmap.image[int(y0) + 30, int(x0) + 30]) not in colours  # below the plot: the axis label area


def test_grid_and_nice_step() -> None:
    assert [rs.nice_step(s, 5) for s in (7.0, 120.0, 900.0, 4000.0)] == [2.0, 50.0, 200.0, 1000.0]
    lines, pos, labels = rs.grid_2d(np.array([12.0, 480.0]), np.array([-30.0, 260.0]))
    assert labels[0] == "0" and "500" in labels and len(lines) == len(labels) == len(pos)


# Plot areas of the blueprint (fractions of the 1600 x 1000 page) and a colour each one must
# show: the data drawn inside the view's visible range, not only a non-empty panel. Columns
# from the blueprint's own shares (rs.ROW1, rs.ROW2, rs.ROW3).
ROW1, ROW2, ROW3 = (0.08, 0.23), (0.29, 0.44), (0.51, 0.80)  # row shares 3:3:5
ADVICE_ROWS = (0.50, 0.66)  # the advice panel: the upper part (3:2) of the last column of the bottom row
LOG_ROWS = (0.71, 0.80)


def _column(row: tuple[tuple[str, int], ...], origin: str, rows: tuple[float, float],
            pad: tuple[float, float] = (0.02, 0.01)) -> tuple[float, float, float, float]:
    """The plot box of ``origin`` in a row of (origin, share), inset by ``pad`` of the page width."""
    total = sum(share for _, share in row)
    k = [o for o, _ in row].index(origin)
    x0 = sum(share for _, share in row[:k]) / total
    x1 = x0 + row[k][1] / total
    return (x0 + pad[0], rows[0], x1 - pad[1], rows[1])


def _track(origin: str) -> tuple[float, float, float, float]:
    in_row1 = origin in dict(rs.ROW1)
    return _column(rs.ROW1 if in_row1 else rs.ROW2, origin, ROW1 if in_row1 else ROW2)


def _bottom(origin: str, rows: tuple[float, float] = ROW3) -> tuple[float, float, float, float]:
    return _column(rs.ROW3[:-1], origin, rows, (0.01, 0.01))


PANELS: dict[str, tuple[tuple[float, float, float, float], list[int]]] = {
    "WOB": (_track("tracks/wob"), rs.ORANGE),
    "RSS force": (_track("tracks/force"), rs.BLUE),
    "toolface": (_track("tracks/toolface"), rs.ORANGE),  # the hole curvature's (the twin's)
    "build rate": (_track("tracks/build"), rs.RED),
    "turn rate": (_track("tracks/turn"), rs.RED),
    "inclination": (_track("tracks/inclination"), rs.RED),
    "azimuth": (_track("tracks/azimuth"), rs.ORANGE),  # projected at the bit
    "bit tilt": (_track("tracks/tilt"), rs.PURPLE),
    "overgauge": (_track("tracks/overgauge"), rs.BROWN),
    "calibration": (_track(rs.CALIBRATION), rs.PURPLE),  # the walk bias (the gains overlap near 1)
    "alarms": (_track(rs.ALARMS), rs.ALARM_COLORS[Severity.WARN]),  # INPUT_MISSING, INPUT_STALE
    "vertical section": (_bottom(rs.SECTION), rs.BLUE),
    "vertical section projection": (_bottom(rs.SECTION), rs.ORANGE),
    "vertical section plan": (_bottom(rs.SECTION), rs.PLAN_COLOR),
    "plan view": (_bottom(rs.PLAN), rs.BLUE),
    "plan view plan": (_bottom(rs.PLAN), rs.PLAN_COLOR),
    "3D path": (_bottom(rs.PATH3D), rs.BLUE),
    "3D path plan": (_bottom(rs.PATH3D), rs.PLAN_COLOR),
    "tendency map": (_bottom("tendency"), [int(c) for c in ti.REGION_COLORS[1]]),
}
MIN_DATA_PIXELS = 25  # pixels of the panel's data colour (within COLOUR_TOLERANCE)
COLOUR_TOLERANCE = 40.0
TEXT_DARKNESS = 110.0  # a pixel of text: every channel below this (dark text on the light theme)
MIN_ADVICE_TEXT_PIXELS = 1500  # the advice's lines of text; the viewer's "(empty)" placeholder has far fewer


def _crop(png: Path, box: tuple[float, float, float, float]) -> np.ndarray:
    im = np.asarray(Image.open(png).convert("RGB"), dtype=float)
    h, w, _ = im.shape
    x0, y0, x1, y1 = box
    return im[int(y0 * h) : int(y1 * h), int(x0 * w) : int(x1 * w)]


def _text_pixels(png: Path, box: tuple[float, float, float, float]) -> int:
    return int((_crop(png, box) < TEXT_DARKNESS).all(axis=2).sum())


def _data_pixels(png: Path, box: tuple[float, float, float, float], colour: list[int]) -> int:
    d = np.linalg.norm(_crop(png, box) - np.array(colour, dtype=float), axis=2)
    return int((d < COLOUR_TOLERANCE).sum())


@pytest.mark.slow
def test_view_renders_in_a_real_browser(recording: tuple[Path, Path], tmp_path: Path) -> None:
    rrd, _ = recording
    view, empty = tmp_path / "view.png", tmp_path / "empty.png"

    def drawn(png: Path) -> bool:
        return (all(_data_pixels(png, box, c) >= MIN_DATA_PIXELS for box, c in PANELS.values())
                and _text_pixels(png, _bottom("advice", ADVICE_ROWS)) >= MIN_ADVICE_TEXT_PIXELS)

    errors = screenshot(rrd, view, tmp_path, until=drawn)
    screenshot(None, empty, tmp_path)
    if os.environ.get("BHA_ADVISOR_SCREENSHOT"):
        shutil.copy(view, os.environ["BHA_ADVISOR_SCREENSHOT"])
    unexpected = [e for e in errors if not any(k in e for k in EXTERNAL_FETCH_ERRORS)]
    assert not unexpected, unexpected
    for name, (box, colour) in PANELS.items():
        n, blank = _data_pixels(view, box, colour), _data_pixels(empty, box, colour)
        assert n >= MIN_DATA_PIXELS, f"{name}: no data drawn in its visible range ({n} pixels of {colour})"
        assert blank < MIN_DATA_PIXELS, f"{name}: the empty viewer has the colour too ({blank})"
    log = _crop(view, _bottom("advice", LOG_ROWS))
    assert log.std() > 10.0, "advisory log: nothing drawn"
    advice = _text_pixels(view, _bottom("advice", ADVICE_ROWS))
    assert advice >= MIN_ADVICE_TEXT_PIXELS, f"advice panel: {advice} pixels of text"
    assert _text_pixels(empty, _bottom("advice", ADVICE_ROWS)) < MIN_ADVICE_TEXT_PIXELS


def _start_sink(path: Path, port: int, tmp: Path) -> subprocess.Popen[bytes]:
    proc = subprocess.Popen(
        [str(RERUN), "--save", str(path), "--bind", "127.0.0.1", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        env=dict(os.environ, XDG_CONFIG_HOME=str(tmp / "xdg")),
    )
    end = time.monotonic() + 20
    import socket

    while time.monotonic() < end:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return proc
        except OSError:
            time.sleep(0.1)
    kill_group(proc)
    raise TimeoutError("rerun --save did not listen")


def _drive(h: Harness) -> Advisory:
    """Send five WOB/steering pairs and a survey; the advisory that used all of the last ones.

    None may be lost: the node counts every sample sent. Topics are separate streams (a
    loaded node may take a WOB queue before the steering one), so the survey goes out once
    the node has taken in every WOB and steering sample: its advisory uses the last of each.
    """
    h.wait_subscribers(120.0)
    for k in range(5):
        h.send_wob(10.0 + k, 140e3 + 5e3 * k)
        h.send_steer(10.1 + k, 2e3)
    h.assert_node_received_all({"wob": 5, "steering": 5, "survey": 0}, 60.0)
    h.send_survey(15.0, 1200.0, math.pi / 8)
    adv = h.wait_advisory(lambda a: a.survey_md_m == 1200.0 and a.wob_n == 160e3, 60.0)
    assert (adv.force_stamp.sec, adv.force_stamp.nanosec) == (14, 100_000_000), adv.reasons
    h.assert_node_received_all({"wob": 5, "steering": 5, "survey": 1}, 60.0)
    h.spin_for(1.5)  # the sink flushes every 0.5 s
    return adv


@pytest.mark.slow
def test_live_node_streams_to_a_running_viewer(tmp_path: Path) -> None:
    port = free_port()
    saved = tmp_path / "live.rrd"
    sink = _start_sink(saved, port, tmp_path)
    node = start_node("-p", "rerun.mode:=connect", "-p", f"rerun.url:=rerun+http://127.0.0.1:{port}/proxy")
    h = Harness("rerun_live")
    try:
        _drive(h)
    finally:
        h.close()
        code, out = stop_node(node, signal.SIGINT)
        time.sleep(1.0)
        kill_group(sink, signal.SIGINT)  # Ctrl-C: rerun --save writes what it received and exits
    assert code == 0 and "Traceback" not in out, out
    chunks = read_rrd(saved)
    assert rs.BUILD_PREDICTED in chunks and rs.MAP_IMAGE in chunks
    wob = [v[0] for v in column(chunks[rs.WOB], "Scalars:scalars")]  # type: ignore[index]
    assert 160.0 in wob  # the last WOB sent (kN) reached the viewer


@pytest.mark.slow
def test_live_node_without_viewer_logs_once_and_carries_on(tmp_path: Path) -> None:
    port = free_port()  # nothing listens here
    node = start_node("-p", "rerun.mode:=connect", "-p", f"rerun.url:=rerun+http://127.0.0.1:{port}/proxy")
    h = Harness("rerun_absent")
    try:
        adv = _drive(h)
        # a missing viewer does not degrade the advisory: OK, and the model's prediction
        model, _ = build_from_params(params_from_yaml(PARAMS_FILE))
        assert adv.status == 0 and adv.validity_mask == 0, adv.reasons
        assert adv.build_rate_deg_per_30m == model.predict(160e3, 2e3, math.pi / 8).build_rate_deg_per_30m
    finally:
        h.close()
        code, out = stop_node(node, signal.SIGINT)
    assert code == 0 and "Traceback" not in out, out
    assert out.count("no Rerun viewer listening") == 1, out


@pytest.mark.slow
def test_live_node_saves_a_recording(tmp_path: Path) -> None:
    path = tmp_path / "saved.rrd"
    node = start_node("-p", "rerun.mode:=save", "-p", f"rerun.path:={path}")
    h = Harness("rerun_save")
    try:
        _drive(h)
    finally:
        h.close()
        code, out = stop_node(node, signal.SIGINT)
    assert code == 0, out
    assert_rrd_verifies(path, tmp_path)
    assert rs.BUILD_PREDICTED in read_rrd(path)


def test_calibrated_band_and_projection_are_the_twins(recording: tuple[Path, Path]) -> None:
    from bha_advisor.bag.bags import BagReadReport
    from bha_advisor.jobs.replay import feed, load_inputs
    from bha_advisor.twin.advisor import Advisor

    rrd, _ = recording
    model, settings = build_from_params({**params_from_yaml(PARAMS_FILE), "calibration.mode": "online"})
    advisories: list[object] = []
    samples, _ = load_inputs(BAG, BagReadReport(str(BAG)))
    feed(Advisor(model, settings), samples, advisories.append)
    twins = [a.twin for a in advisories]  # type: ignore[attr-defined]
    assert sum(t is not None for t in twins) > 0.99 * len(twins)  # all but the first, before any input
    nan = math.nan
    chunks = read_rrd(rrd)
    hi = [v[0] for v in column(chunks[rs.BUILD_CAL_HI], "Scalars:scalars")]  # type: ignore[index]
    pred = [a.prediction.build_rate_deg_per_30m if a.prediction else math.nan for a in advisories]  # type: ignore[attr-defined]
    want = [p + t.build_rate_sigma_deg_per_30m if t else nan for p, t in zip(pred, twins, strict=True)]  # type: ignore[union-attr]
    assert hi == pytest.approx(want, rel=1e-12, nan_ok=True)
    inc = [v[0] for v in column(chunks[rs.INC_PROJECTED], "Scalars:scalars")]  # type: ignore[index]
    assert inc == pytest.approx(
        [t.bit.inclination_rad * 180 / math.pi if t else nan for t in twins], rel=1e-12, nan_ok=True
    )  # type: ignore[union-attr]
    gain = [v[0] for v in column(chunks[f"{rs.CALIBRATION}/steering_gain"], "Scalars:scalars")]  # type: ignore[index]
    assert gain == pytest.approx([t.parameters[0] if t else nan for t in twins], rel=1e-12, nan_ok=True)  # type: ignore[union-attr]


DEG = 180.0 / math.pi
FLOAT32_REL = 1e-6  # Rerun stores positions as float32 (2^-24 relative), scalars as float64
FLOAT32_ABS_M = 1e-4  # near the tie-in, where positions are ~0


def _rows(chunks: list[object], name: str) -> tuple[list[int], list[object]]:
    """(md_cm, value) of every row of an entity's chunks, in row order."""
    return [int(v) for v in column(chunks, rs.MD_TIMELINE)], column(chunks, name)  # type: ignore[call-overload]


def _fields(a: object, where: str) -> np.ndarray:
    return np.array([getattr(a, f"projected_{k}_{where}_m") for k in ("tvd", "north", "east")])


def test_projection_drawn_is_the_advisories(recording: tuple[Path, Path]) -> None:
    """The well-path projection and the projected tracks read back from the .rrd equal the
    projection fields of the advisories written beside it (decoded from the MCAP).

    Positions: float32 in Rerun (rel 1e-6, abs 1e-4 m); angles and md: float64 (rel 1e-12).
    """
    rrd, mcap = recording
    chunks = read_rrd(rrd)
    advisories = [m.decode() for m in read_all(mcap)[0]]
    carried = [a for a in advisories if math.isfinite(a.projected_tvd_ahead_m)]
    assert len(carried) > 0.99 * len(advisories)  # calibration online: all but the first carry one

    def md_cm(a: Any) -> int:
        return round((a.bit_depth_m if math.isfinite(a.bit_depth_m) else a.survey_md_m) * 100)

    # the well-path panels draw the last advisory of each metre drilled
    drawn = [a for a, b in itertools.pairwise([*carried, None])
             if b is None or md_cm(a) // rs.PROJECTION_ROW_STEP_CM != md_cm(b) // rs.PROJECTION_ROW_STEP_CM]
    assert 100 < len(drawn) < len(carried) / 5
    md, strips = _rows(chunks[rs.PATH_AHEAD], "LineStrips3D:strips")
    assert len(strips) == len(drawn)
    assert md == [md_cm(a) for a in drawn]
    for a, row in zip(drawn, strips, strict=True):
        (line,) = row  # type: ignore[misc]
        want = [[e, n, -t] for t, n, e in (_fields(a, "at_bit"), _fields(a, "ahead"))]
        assert np.asarray(line) == pytest.approx(np.asarray(want), rel=FLOAT32_REL, abs=FLOAT32_ABS_M)
    _, section = _rows(chunks[rs.SECTION_AHEAD], "LineStrips2D:strips")
    for a, row in zip(drawn, section, strict=True):
        (line,) = row  # type: ignore[misc]
        az = a.survey_azimuth_rad  # the section runs along the newest station's azimuth
        ends = (_fields(a, "at_bit"), _fields(a, "ahead"))
        want = [[n * math.cos(az) + e * math.sin(az), t] for t, n, e in ends]
        assert np.asarray(line) == pytest.approx(np.asarray(want), rel=FLOAT32_REL, abs=FLOAT32_ABS_M)
    # the sigma cone: from the bit to the station ahead moved across the hole by
    # (ahead length) x sigma (inclination pair first, then azimuth)
    _, band = _rows(chunks[rs.PATH_BAND], "LineStrips3D:strips")
    for a, row in zip(drawn[::97], band[::97], strict=True):
        lines = np.asarray(row)
        assert lines.shape == (4, 2, 3)
        bit = np.array([a.projected_east_at_bit_m, a.projected_north_at_bit_m, -a.projected_tvd_at_bit_m])
        ahead = np.array([a.projected_east_ahead_m, a.projected_north_ahead_m, -a.projected_tvd_ahead_m])
        length = a.projected_md_ahead_m - a.projected_md_at_bit_m
        th, az = a.projected_inclination_ahead_rad, a.projected_azimuth_ahead_rad
        tangent = np.array([math.sin(th) * math.sin(az), math.sin(th) * math.cos(az), -math.cos(th)])
        offsets = [length * a.projected_inclination_ahead_sigma_rad] * 2 + [
            length * a.projected_azimuth_ahead_sigma_rad * math.sin(a.projected_inclination_ahead_rad)] * 2
        for line, offset in zip(lines, offsets, strict=True):
            assert line[0] == pytest.approx(bit, rel=FLOAT32_REL, abs=FLOAT32_ABS_M)
            assert np.linalg.norm(line[1] - ahead) == pytest.approx(offset, rel=1e-3, abs=FLOAT32_ABS_M)
            assert abs(np.dot(line[1] - ahead, tangent)) <= 1e-3 * offset + FLOAT32_ABS_M  # across the hole
    # the projected inclination and azimuth tracks: at the bit at the advisory's md, ahead at its own
    for entity, name, where, sign in (
        (rs.INC_AHEAD, "inclination", "ahead", 0.0),
        (rs.INC_AHEAD_HI, "inclination", "ahead", 1.0),
        (rs.AZI_AHEAD_LO, "azimuth", "ahead", -1.0),
        (rs.AZI_PROJ_HI, "azimuth", "at_bit", 1.0),
    ):
        at, values = _rows(chunks[entity], "Scalars:scalars")
        got = [v[0] for v in values]  # type: ignore[index]
        key = f"projected_{name}_{where}"
        rows = drawn if where == "ahead" else carried
        want = [(getattr(a, f"{key}_rad") + sign * getattr(a, f"{key}_sigma_rad")) * DEG for a in rows]
        if where == "ahead":  # the advisories of the well-path panels, at the md of the station ahead
            assert at == [round(a.projected_md_ahead_m * 100) for a in drawn]
            assert got == pytest.approx(want, rel=1e-12)
        else:  # one row per advisory (NaN without a projection)
            assert [g for g in got if g == g] == pytest.approx(want, rel=1e-12)
    # toolfaces in [0, 360) deg (view/advice.py's convention, the report's too)
    tf = [v[0] for v in column(chunks[rs.TOOLFACE_CURVATURE], "Scalars:scalars")]  # type: ignore[index]
    assert tf == pytest.approx([(a.curvature_toolface_rad * DEG) % 360.0 for a in advisories], rel=1e-12,
                               nan_ok=True)
    rec = [v[0] for v in column(chunks[rs.TOOLFACE_RECOMMENDED], "Scalars:scalars")]  # type: ignore[index]
    want_rec = [(a.recommended_toolface_rad * DEG) % 360.0 for a in advisories]
    assert rec == pytest.approx(want_rec, rel=1e-12, nan_ok=True)


def test_thinned_rows_keep_the_last_of_each_run() -> None:
    md = np.array([5.0, 50.0, 150.0, math.nan, 160.0, 99.0, 420.0])
    assert rs.thinned_rows(md).tolist() == [1, 4, 5, 6]  # a run ends where the next row is in another metre


def test_projection_columns_of_a_known_station() -> None:
    """A hand-computed projection: straight down from the tie-in, 30 m to the station ahead."""
    from bha_advisor.view.path_drawing import DrawnProjection, DrawnStation

    bit = DrawnStation(100.0, 0.0, 0.01, 0.0, 0.0, 100.0, 0.0, 0.0)
    ahead = DrawnStation(130.0, 0.0, 0.01, 0.0, 0.02, 130.0, 0.0, 0.0)
    pc = rs.projection_columns([None, DrawnProjection(bit, ahead)], [math.nan, 0.0])
    assert pc.rows.tolist() == [1]
    four = [DrawnProjection(bit, ahead)] * 4
    thinned = rs.projection_columns(four, [0.0] * 4, np.array([10.0, 90.0, 120.0, 150.0]))
    assert thinned.rows.tolist() == [1, 3]  # the last of each metre
    assert pc.path_line[0].tolist() == [[0.0, 0.0, -100.0], [0.0, 0.0, -130.0]]
    assert pc.section_line[0].tolist() == [[0.0, 100.0], [0.0, 130.0]]
    # vertical hole: the inclination sigma moves the end north by 30 m x 0.01; the azimuth's is x sin(0) = 0
    want = np.array([[0.0, -0.3, -130.0], [0.0, 0.3, -130.0], [0.0, 0.0, -130.0], [0.0, 0.0, -130.0]])
    assert pc.path_band[0, :, 1, :] == pytest.approx(want, abs=1e-12)
    assert (pc.path_band[0, :, 0, :] == pc.path_line[0, 0]).all()  # every sigma line starts at the bit


def test_alarm_rows_are_coloured_by_severity(recording: tuple[Path, Path]) -> None:
    """Each alarm row's colour is its flag's severity's (twin/alarms.SEVERITY), its legend names both."""
    from bha_advisor.twin.alarms import SEVERITY, AdvisoryFlag
    from bha_advisor.view.advice import SEVERITY_RGB

    rrd, _ = recording
    chunks = read_rrd(rrd)
    rows = [e for e in chunks if e.startswith(f"{rs.ALARMS}/")]
    assert {"INPUT_MISSING", "NO_PREDICTION"} <= {e.rsplit("/", 1)[1] for e in rows}
    seen = set()
    for entity in rows:
        flag = AdvisoryFlag[entity.rsplit("/", 1)[1]]
        colours = column(chunks[entity], "SeriesLines:colors")
        names = column(chunks[entity], "SeriesLines:names")
        r, g, b = SEVERITY_RGB[SEVERITY[flag]]
        assert colours[0] == [(r << 24) | (g << 16) | (b << 8) | 0xFF], entity  # RGBA packed
        assert names[0] == [f"{rs.ALARM_FLAGS.index(flag)}: {flag.name} ({SEVERITY[flag].name})"]
        seen.add(SEVERITY[flag])
    assert len(seen) >= 2
