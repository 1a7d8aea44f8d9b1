"""The Rerun view: recordings that verify and read back, a real-browser render, live modes."""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from browser import free_port, kill_group, screenshot
from PIL import Image
from rerun.chunk import RrdReader
from rosutil import Harness, start_node, stop_node

from bha_advisor.io.bags import read_all
from bha_advisor.io.params import build_from_params, params_from_yaml
from bha_advisor.jobs.replay import replay
from bha_advisor.view import rerun_sink as rs

REPO = Path(__file__).resolve().parents[1]
BAG = REPO / "bags" / "synthetic.mcap"
PARAMS_FILE = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
RERUN = Path(sys.executable).with_name("rerun")
ALL_ENTITIES = {
    *rs.SCALAR_ENTITIES,
    rs.BUILD_MEASURED,
    rs.SECTION_SURVEYED,
    rs.SECTION_AHEAD,
    rs.PATH_SURVEYED,
    rs.PATH_AHEAD,
    rs.MAP_IMAGE,
    rs.MAP_POINT,
    rs.LOG,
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
    replay(BAG, out, params_from_yaml(PARAMS_FILE), progress=False, rerun_path=out / "replay.rrd")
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
    md = column(pred, "md")
    assert len(md) == len(advisories)  # one row per advisory on the md timeline
    got = [v[0] for v in column(pred, "Scalars:scalars")]  # type: ignore[index]
    want = [a.build_rate_deg_per_30m for a in advisories]
    assert all((math.isnan(g) and math.isnan(w)) or g == w for g, w in zip(got, want, strict=True))
    wob = [v[0] for v in column(chunks[rs.WOB], "Scalars:scalars")]  # type: ignore[index]
    assert wob == pytest.approx([a.wob_n / 1000.0 for a in advisories], rel=1e-12, nan_ok=True)
    measured = column(chunks[rs.BUILD_MEASURED], "Scalars:scalars")
    assert len(measured) == 20  # one point per survey interval
    texts = [v[0] for v in column(chunks[rs.LOG], "TextLog:text")]  # type: ignore[index]
    assert any(t.startswith("[ERROR] ") for t in texts) and any("command +" in t for t in texts)


def test_tendency_map_marks_the_case_study_in_region_one() -> None:
    model, _ = build_from_params(params_from_yaml(PARAMS_FILE))
    img = rs.tendency_map(model)
    assert img.shape == (rs.MAP_SIZE, rs.MAP_SIZE, 3)
    x, y = rs.map_pixel(model, 6.0)
    assert tuple(img[int(y), int(x)]) == tuple(rs.REGION_COLORS[1])  # the case study is in Region I
    assert len({tuple(c) for c in img.reshape(-1, 3)}) >= 3  # several regions are drawn


def _crop_stats(png: Path, box: tuple[float, float, float, float]) -> np.ndarray:
    im = np.asarray(Image.open(png).convert("L"), dtype=float)
    h, w = im.shape
    x0, y0, x1, y1 = box
    return im[int(y0 * h) : int(y1 * h), int(x0 * w) : int(x1 * w)]


# Plot areas of the blueprint, as fractions of the page: the three time series on top, the
# vertical section, 3D path and tendency map below.
PANELS = {
    "inputs": (0.02, 0.08, 0.32, 0.40),
    "curvature": (0.35, 0.08, 0.65, 0.40),
    "bit": (0.68, 0.08, 0.98, 0.40),
    "tendency": (0.52, 0.50, 0.72, 0.72),
}


def test_view_renders_in_a_real_browser(recording: tuple[Path, Path], tmp_path: Path) -> None:
    rrd, _ = recording
    view, empty = tmp_path / "view.png", tmp_path / "empty.png"

    def drawn(png: Path) -> bool:
        return all(_crop_stats(png, box).std() > 10.0 for box in PANELS.values())

    errors = screenshot(rrd, view, tmp_path, until=drawn)
    screenshot(None, empty, tmp_path)
    if os.environ.get("BHA_ADVISOR_SCREENSHOT"):
        shutil.copy(view, os.environ["BHA_ADVISOR_SCREENSHOT"])
    unexpected = [e for e in errors if not any(k in e for k in EXTERNAL_FETCH_ERRORS)]
    assert not unexpected, unexpected
    for name, box in PANELS.items():
        drawn, blank = _crop_stats(view, box), _crop_stats(empty, box)
        assert drawn.std() > 10.0, f"{name}: nothing drawn (std {drawn.std():.1f})"
        assert np.abs(drawn - blank).mean() > 5.0, f"{name}: same as the empty viewer"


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


def _drive(h: Harness) -> None:
    h.wait_subscribers(20.0)
    for k in range(5):
        h.send_wob(10.0 + k, 140e3 + 5e3 * k)
        h.send_steer(10.1 + k, 2e3)
    h.send_survey(15.0, 1200.0, math.pi / 8)
    h.wait_advisory(lambda a: a.survey_md_m == 1200.0, 20.0)
    h.spin_for(1.5)  # the sink flushes every 0.5 s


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


def test_live_node_without_viewer_logs_once_and_carries_on(tmp_path: Path) -> None:
    port = free_port()  # nothing listens here
    node = start_node("-p", "rerun.mode:=connect", "-p", f"rerun.url:=rerun+http://127.0.0.1:{port}/proxy")
    h = Harness("rerun_absent")
    try:
        _drive(h)
        adv = h.advisories[-1] if h.advisories else None
        assert adv is None or adv.status in (0, 1)
    finally:
        h.close()
        code, out = stop_node(node, signal.SIGINT)
    assert code == 0 and "Traceback" not in out, out
    assert out.count("no Rerun viewer listening") == 1, out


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
