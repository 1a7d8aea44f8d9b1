"""The assembly on every run: a params file gives it in full (or is refused by name), calibrate
and replay take the same parameters, a state that does not fit is an error, and summary.json
records the file, its hash, the assembly and the state used."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bha_advisor.errors import ConfigError
from bha_advisor.params.config import CASE_STUDY_CONFIG, load_config
from bha_advisor.params.record import assembly_rows, describe, params_record
from bha_advisor.params.table import (
    ASSEMBLY_REQUIRED,
    ASSEMBLY_WARNED,
    IN_FILE_REQUIRED,
    IN_FILE_WARNED,
    PARAMS,
    SPECS,
    read_params_file,
)

REPO = Path(__file__).resolve().parents[1]
CLI = Path(sys.executable).with_name("bha-advisor")
SHIPPED_TEXT = CASE_STUDY_CONFIG.read_text(encoding="utf-8")
VOLVE_12 = REPO / "bags" / "volve_f9a_12in_params.yaml"


def _without(text: str, key: str) -> str:
    """The params text without the line of one leaf key (``od_m:``)."""
    lines = [ln for ln in text.splitlines(keepends=True) if not ln.strip().startswith(f"{key}:")]
    assert len(lines) == len(text.splitlines()) - 1, key
    return "".join(lines)


def _cli(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(CLI), *args], capture_output=True, text=True, timeout=300, cwd=cwd,
                          check=False)


def test_rule_names_are_parameters_of_the_table() -> None:
    assert set(ASSEMBLY_REQUIRED) <= set(SPECS) and set(ASSEMBLY_WARNED) <= set(SPECS)
    assert not set(ASSEMBLY_REQUIRED) & set(ASSEMBLY_WARNED)
    assert [p.name for p in PARAMS if p.in_file == IN_FILE_REQUIRED] == [
        p.name for p in PARAMS if p.name in ASSEMBLY_REQUIRED]
    assert "assembly.od_m" in ASSEMBLY_REQUIRED and "bit.radius_m" in ASSEMBLY_REQUIRED


@pytest.mark.parametrize("name", ASSEMBLY_REQUIRED)
def test_a_file_missing_a_key_of_the_assembly_is_refused_by_name(name: str, tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(_without(VOLVE_12.read_text(encoding="utf-8"), name.rsplit(".", 1)[1]), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert name in str(info.value) and str(path) in str(info.value), str(info.value)


@pytest.mark.parametrize("name", ASSEMBLY_WARNED)
def test_a_file_missing_an_intended_default_warns_with_the_value(name: str, tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(_without(VOLVE_12.read_text(encoding="utf-8"), name.rsplit(".", 1)[1]), encoding="utf-8")
    cfg = load_config(path)
    (line,) = cfg.warnings()
    assert name in line and repr(SPECS[name].default) in line and str(path) in line
    assert SPECS[name].in_file == IN_FILE_WARNED


def test_the_shipped_files_are_complete() -> None:
    for path in (CASE_STUDY_CONFIG, VOLVE_12, REPO / "bags" / "volve_f9a_8in_params.yaml"):
        assert load_config(path).warnings() == [], path


def test_deleting_od_from_a_params_file_is_exit_2_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(_without(VOLVE_12.read_text(encoding="utf-8"), "od_m"), encoding="utf-8")
    res = _cli("replay", str(REPO / "bags" / "volve_f9a_12in.mcap"), "--out", str(tmp_path / "r"),
               "--params", str(path))
    assert res.returncode == 2 and "assembly.od_m" in res.stderr and "Traceback" not in res.stderr, res.stderr
    assert not (tmp_path / "r").exists()
    res = _cli("predict", "--config", str(path), "--wob-kn", "150", "--rss-force-kn", "0",
               "--inclination-deg", "20")
    assert res.returncode == 2 and "assembly.od_m" in res.stderr, res.stderr


@pytest.mark.parametrize(("text", "key"), [
    ("bha_advisor:\n  ros__parameters:\n    bit:\n", "bit"),
    ("bha_advisor:\n  ros__parameters:\n    bit: {}\n", "bit"),
    ("bha_advisor:\n  ros__parameters: {}\n", "ros__parameters"),
    ("assembly:\nbit: {xi: 75.0}\n", "assembly"),
])
def test_an_empty_section_is_refused_with_the_file_name(text: str, key: str, tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        read_params_file(path)
    msg = str(info.value)
    assert str(path) in msg and key in msg and "empty section" in msg, msg


def test_params_file_hash_is_of_its_bytes() -> None:
    p = read_params_file(VOLVE_12)
    assert p.sha256 == hashlib.sha256(VOLVE_12.read_bytes()).hexdigest() and p.path == str(VOLVE_12)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(left_out=st.lists(st.sampled_from(ASSEMBLY_REQUIRED + ASSEMBLY_WARNED), unique=True, max_size=6))
def test_any_keys_left_out_are_refused_or_named(left_out: list[str], tmp_path: Path) -> None:
    text = VOLVE_12.read_text(encoding="utf-8")
    for name in left_out:
        text = _without(text, name.rsplit(".", 1)[1])
    path = tmp_path / "p.yaml"
    path.write_text(text, encoding="utf-8")
    required = [n for n in left_out if n in ASSEMBLY_REQUIRED]
    in_file = set(read_params_file(VOLVE_12))
    emptied = [sec for sec in {n.split(".")[0] for n in left_out}
               if {n for n in in_file if n.startswith(sec + ".")} <= set(left_out)]
    if emptied:
        with pytest.raises(ConfigError, match="empty section"):
            read_params_file(path)
    elif required:
        with pytest.raises(ConfigError) as info:
            read_params_file(path)
        msg = str(info.value)  # every missing one (or, a section left empty, that section's)
        assert str(path) in msg and any(n in msg for n in required), msg
    else:
        p = read_params_file(path)
        assert sorted(n for n, _ in p.defaulted) == sorted(left_out)


def test_record_lists_every_assembly_parameter_with_its_unit() -> None:
    p = read_params_file(VOLVE_12)
    rec = params_record(p)
    assert rec["file"] == str(VOLVE_12) and rec["sha256"] == p.sha256
    assert rec["assembly"]["assembly.od_m"] == {"value": 0.2413, "unit": "m", "given": True}
    assert set(rec["assembly"]) == {s.name for s in PARAMS if s.name.split(".")[0] in
                                    ("assembly", "actuator", "bit", "model")}
    assert rec["calibration_state"] is None and "volve_f9a_12in_params.yaml" in describe(rec)
    rows = dict(assembly_rows(rec))
    assert rows["assembly.od_m"] == "0.2413 m" and rows["bit.xi"] == "75.0"
    assert rows["params"] == describe(rec)
    assert assembly_rows(None) == [] and assembly_rows({"assembly": "x"}) == []
    mem = params_record({"bit.xi": 12.0})
    assert dict(assembly_rows(mem))["bit.g1_n"] == "10000.0 N (default)"
    assert mem["file"] is None and mem["assembly"]["bit.xi"]["given"] is True
    assert mem["assembly"]["bit.g1_n"]["given"] is False


# -- calibrate and replay: one set of parameters, a state that fits or exit 2 -------------------

@pytest.mark.slow
def test_calibrate_then_replay_with_the_defaults_accepts_the_state(tmp_path: Path) -> None:
    """No --params on either: both take the bag's own params file, so the state fits."""
    bag = REPO / "bags" / "volve_f9a_12in.mcap"
    state = tmp_path / "s.yaml"
    res = _cli("calibrate", str(bag), "--out", str(state))
    assert res.returncode == 0 and f"params: {REPO / 'bags' / 'volve_f9a_12in_params.yaml'}" in res.stdout, (
        res.stdout + res.stderr)
    res = _cli("replay", str(bag), "--out", str(tmp_path / "r"), "--calibration", "online",
               "--calibration-state", str(state))
    assert res.returncode == 0 and "warning" not in res.stderr, res.stderr
    assert "params: " in res.stdout and "volve_f9a_12in_params.yaml" in res.stdout
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    rec = summary["params"]
    assert rec["file"].endswith("volve_f9a_12in_params.yaml")
    assert rec["sha256"] == hashlib.sha256(VOLVE_12.read_bytes()).hexdigest()
    assert rec["assembly"]["bit.radius_m"] == {"value": 0.155575, "unit": "m", "given": True}
    assert rec["calibration_state"] == {"path": str(state), "used": True}
    assert rec["assembly_hash"] == yaml.safe_load(state.read_text())["assembly_hash"]

    # Another assembly: exit 2 naming the state, nothing written; with 'prior' a warning and exit 0.
    res = _cli("replay", str(bag), "--out", str(tmp_path / "o"), "--params", str(CASE_STUDY_CONFIG),
               "--calibration", "online", "--calibration-state", str(state))
    assert res.returncode == 2 and "belongs to another assembly" in res.stderr and str(state) in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "o").exists()
    res = _cli("replay", str(bag), "--out", str(tmp_path / "o"), "--params", str(CASE_STUDY_CONFIG),
               "--calibration", "online", "--calibration-state", str(state),
               "--calibration-state-mismatch", "prior")
    assert res.returncode == 0 and "belongs to another assembly" in res.stderr, res.stderr
    rec = json.loads((tmp_path / "o" / "summary.json").read_text())["params"]
    assert rec["calibration_state"]["used"] is False and "prior" in rec["calibration_state"]["why_not"]
    assert rec["file"] == str(CASE_STUDY_CONFIG)


def test_a_corrupt_state_is_exit_2(tmp_path: Path) -> None:
    state = tmp_path / "s.yaml"
    state.write_text("format: [\n")
    res = _cli("replay", str(REPO / "bags" / "synthetic.mcap"), "--out", str(tmp_path / "r"),
               "--calibration-state", str(state))
    assert res.returncode == 2 and str(state) in res.stderr and "Traceback" not in res.stderr, res.stderr


@pytest.mark.slow
def test_a_fleet_replay_names_each_bags_params_file(tmp_path: Path) -> None:
    res = _cli("replay", "bags/synthetic.mcap", "bags/volve_f9a_8in.mcap", "--out", str(tmp_path / "f"))
    assert res.returncode == 0, res.stderr
    assert "params of synthetic.mcap: bags/synthetic_params.yaml" in res.stdout  # the bag's own file
    assert "params of volve_f9a_8in.mcap: bags/volve_f9a_8in_params.yaml" in res.stdout
    rec = json.loads((tmp_path / "f" / "volve_f9a_8in" / "summary.json").read_text())["params"]
    assert rec["file"] == "bags/volve_f9a_8in_params.yaml" and rec["sha256"] == hashlib.sha256(
        (REPO / "bags" / "volve_f9a_8in_params.yaml").read_bytes()).hexdigest()


def test_the_report_names_the_assembly(tmp_path: Path) -> None:
    from bha_advisor.jobs.replay import replay
    from bha_advisor.view.report import build_report

    replay(REPO / "bags" / "synthetic.mcap", tmp_path / "r", read_params_file(CASE_STUDY_CONFIG),
           progress=False)
    page = build_report(tmp_path / "r").html_path.read_text(encoding="utf-8")
    sha = hashlib.sha256(CASE_STUDY_CONFIG.read_bytes()).hexdigest()
    assert "<h2>Assembly</h2>" in page and f"params: {CASE_STUDY_CONFIG} (sha256 {sha[:12]}..." in page
    assert "<td>assembly.od_m</td><td>0.18415 m</td>" in page and "not recorded" not in page
    # a summary.json written by anyone: a bad params block is shown bounded or not at all
    summary = tmp_path / "r" / "summary.json"
    doc = json.loads(summary.read_text())
    doc["params"] = {"file": "x" * 100_000, "assembly": {"bit.xi": {"value": "y" * 100_000}, "z": 3}}
    summary.write_text(json.dumps(doc))
    page = build_report(tmp_path / "r", tmp_path / "rep2").html_path.read_text(encoding="utf-8")
    assert "<h2>Assembly</h2>" in page and "x" * 300 not in page and "y" * 300 not in page
    doc["params"] = "not a record"
    summary.write_text(json.dumps(doc))
    page = build_report(tmp_path / "r", tmp_path / "rep3").html_path.read_text(encoding="utf-8")
    assert "<h2>Assembly</h2>" not in page and "not recorded in summary.json" in page
