"""`bha-advisor report` at its bounds: FIFOs and oversized or misshapen summaries are named in a report
that is still written; a report that cannot be written (a full disk) fails and keeps the earlier one."""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bha_advisor.errors import BhaAdvisorError
from bha_advisor.jobs.replay import replay
from bha_advisor.params.table import params_from_yaml
from bha_advisor.units import unit_system
from bha_advisor.view.report import (
    MAX_SUMMARY_BYTES,
    REPORT_NAME,
    build_report,
    calibration,
    hindcast,
    scores,
)

REPO = Path(__file__).resolve().parents[1]
BAG = REPO / "bags" / "synthetic.mcap"
PARAMS = params_from_yaml(REPO / "bha_advisor" / "config" / "advisor_params.yaml")
CLI = [sys.executable, "-m", "bha_advisor.cli", "report"]
CLI_TIMEOUT_S = 300  # a FIFO that blocked would hang: the timeout fails the test instead
FSIZE_LIMIT_BYTES = 16 * 1024  # the report's PNGs are tens of kB: their write fails part way


@pytest.fixture(scope="module")
def replayed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("replay")
    replay(BAG, out, PARAMS, progress=False)
    return out


def _copy(replayed: Path, tmp: Path) -> Path:
    folder = tmp / "r"
    shutil.copytree(replayed, folder)
    return folder


def _report(folder: Path) -> tuple[subprocess.CompletedProcess[str], str]:
    res = subprocess.run([*CLI, str(folder)], capture_output=True, text=True, timeout=CLI_TIMEOUT_S,
                         check=False)
    page = (folder / "report" / REPORT_NAME).read_text(encoding="utf-8") if res.returncode == 0 else ""
    return res, page


@pytest.mark.parametrize("name", ["summary.json", "advisories.mcap"])
def test_a_fifo_is_named_in_the_report_not_waited_on(replayed: Path, tmp_path: Path, name: str) -> None:
    folder = _copy(replayed, tmp_path)
    (folder / name).unlink()
    os.mkfifo(folder / name)
    res, page = _report(folder)
    assert res.returncode == 0, res.stderr
    assert "FIFO" in res.stderr and "FIFO" in page, res.stderr


def test_the_input_bag_is_named_never_opened(replayed: Path, tmp_path: Path) -> None:
    """The report draws the advisories only: a FIFO named as the input bag is never opened
    (opening it would block until the timeout) and appears only as the header's bag."""
    folder = _copy(replayed, tmp_path)
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    summary = json.loads((folder / "summary.json").read_text())
    summary["bag"] = str(fifo)
    (folder / "summary.json").write_text(json.dumps(summary))
    res, page = _report(folder)
    assert res.returncode == 0, res.stderr
    assert "FIFO" not in res.stderr and "FIFO" not in page
    assert f"<td>{fifo}</td>" in page and "tracks.png" in page


def test_a_summary_over_the_limit_is_refused_before_reading(replayed: Path, tmp_path: Path) -> None:
    folder = _copy(replayed, tmp_path)
    with (folder / "summary.json").open("r+b") as fh:
        fh.truncate(400 * 1000 * 1000)  # sparse: its size is refused by fstat, nothing is read
    res = build_report(folder)
    assert any(f"more than the limit of {MAX_SUMMARY_BYTES} bytes" in m for m in res.missing), res.missing


@pytest.mark.parametrize(("patch", "key"), [
    ({"hindcast_intervals": [{"md_to_m": 1.0, "inclination_error_deg": 5}]},
     "hindcast_intervals[0].inclination_error_deg"),
    ({"hindcast_intervals": {"md_to_m": 1.0}}, "hindcast_intervals"),
    ({"intervals": [{"md_to_m": 10**400, "predicted_deg_per_30m": 1, "measured_deg_per_30m": 2}]},
     "intervals[0].md_to_m"),
    ({"scores": {"all": {"mae_deg_per_30m": "a lot"}}}, "scores.all.mae_deg_per_30m"),
    ({"calibration": {"parameters": {"steering_gain": [1, 2]}}}, "calibration.parameters.steering_gain"),
])
def test_a_misshapen_summary_value_is_named_and_the_report_written(
        replayed: Path, tmp_path: Path, patch: dict[str, Any], key: str) -> None:
    folder = _copy(replayed, tmp_path)
    summary = json.loads((folder / "summary.json").read_text())
    summary.setdefault("hindcast", {"intervals": 1})
    summary.update(patch)
    (folder / "summary.json").write_text(json.dumps(summary))
    res, page = _report(folder)
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    assert f"summary.json key {key}" in res.stderr and f"summary.json key {key}" in page, res.stderr
    assert "tracks.png" in page  # the sections that could be read are drawn


def _small_files() -> None:
    """In the child: files may not grow past FSIZE_LIMIT_BYTES; a write beyond fails with EFBIG."""
    resource.setrlimit(resource.RLIMIT_FSIZE, (FSIZE_LIMIT_BYTES, FSIZE_LIMIT_BYTES))
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # else the kernel kills the process instead


def test_a_full_disk_fails_the_report_and_keeps_the_earlier_one(replayed: Path, tmp_path: Path) -> None:
    """Real EFBIG from RLIMIT_FSIZE: exit 2 naming the file, the earlier report byte for byte, no
    temporary left; then a run with room replaces it."""
    folder = _copy(replayed, tmp_path)
    first = build_report(folder)
    report_dir = first.html_path.parent
    before = {p.name: p.read_bytes() for p in report_dir.iterdir()}
    assert REPORT_NAME in before and len(before) > 2
    res = subprocess.run([*CLI, str(folder)], capture_output=True, text=True, timeout=CLI_TIMEOUT_S,
                         check=False, preexec_fn=_small_files)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "cannot be written" in res.stderr and "too large" in res.stderr.lower(), res.stderr
    assert {p.name: p.read_bytes() for p in report_dir.iterdir()} == before
    again = build_report(folder)
    assert again.missing == first.missing and not [p for p in report_dir.iterdir() if p.name.startswith(".")]


SCALAR = st.none() | st.booleans() | st.integers(-10**400, 10**400) | st.floats() | st.text(max_size=5)
JSON = st.recursive(SCALAR, lambda inner: st.lists(inner, max_size=3)
                    | st.dictionaries(st.text(max_size=4), inner, max_size=3), max_leaves=12)
KEYS = st.sampled_from(["md_to_m", "predicted_deg_per_30m", "measured_deg_per_30m", "inclination_error_deg",
                        "azimuth_error_deg", "inclination_sigma_deg", "calibrated", "value", "sigma",
                        "parameters", "steering_gain", "rms_inclination_error_deg", "all", "mae_deg_per_30m"])
SHAPED = st.recursive(JSON, lambda inner: st.lists(inner, max_size=3)
                      | st.dictionaries(KEYS, inner, max_size=4), max_leaves=16)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(summary=st.fixed_dictionaries({}, optional={k: SHAPED for k in (
    "scores", "intervals", "hindcast", "hindcast_intervals", "calibration")}))
def test_any_summary_draws_or_names_what_it_could_not_read(summary: dict[str, Any], tmp_path: Path) -> None:
    """Whatever the JSON holds, each section is drawn or raises the project's error naming a key."""
    u = unit_system("si")
    for section in (scores, hindcast):
        try:
            section(summary, u, tmp_path)
        except BhaAdvisorError as exc:
            assert "summary.json key" in str(exc)
    try:
        calibration(summary, None, u, tmp_path)
    except BhaAdvisorError as exc:
        assert "summary.json key" in str(exc)


def test_a_report_killed_mid_way_leaves_the_earlier_one_and_the_next_run_sweeps_its_folder(
        replayed: Path, tmp_path: Path) -> None:
    """SIGKILL while the report is drawn (its temporary folder beside the report folder exists):
    the earlier report is untouched, and the next report removes the killed run's folder."""
    folder = _copy(replayed, tmp_path)
    first = build_report(folder)
    before = {p.name: p.read_bytes() for p in first.html_path.parent.iterdir()}
    proc = subprocess.Popen([*CLI, str(folder)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + CLI_TIMEOUT_S
    staged: list[Path] = []
    while not staged and proc.poll() is None and time.monotonic() < deadline:
        staged = [p for p in folder.iterdir() if p.name.startswith(".report.") and p.name.endswith(".tmp")]
        time.sleep(0.01)
    proc.kill()
    proc.wait(timeout=CLI_TIMEOUT_S)
    if not staged:
        pytest.fail("the report finished before its temporary folder was seen")
    assert {p.name: p.read_bytes() for p in first.html_path.parent.iterdir()} == before
    build_report(folder)
    assert not [p for p in folder.iterdir() if p.name.startswith(".report.")]
