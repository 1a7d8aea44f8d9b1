"""Steering tables (``import --steering``): the parser, its refusals by name, the ratio -> force
conversion, the steering samples of an import, and the bundled Volve F-10 table."""

from __future__ import annotations

import csv
import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bha_advisor.bag.bags import read_all
from bha_advisor.errors import InvalidInputError
from bha_advisor.importers.importer import import_well
from bha_advisor.importers.steering_table import parse_steering_table
from bha_advisor.model.rss_command import (
    RssCommand,
    check_command,
    command_force_n,
    command_ratio,
    commanded_curvature_per_m,
    wrap_toolface_rad,
)
from bha_advisor.params.table import (
    ParameterError,
    build_from_params,
    params_from_yaml,
    rated_curvature_per_m,
)
from bha_advisor.units import dls_deg_per_30m_to_curvature

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
XML = REPO / "tests" / "data" / "volve" / "F-9A_trajectory_witsml141.xml"
PARAMS = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
F10_TABLE = BAGS / "volve_f10_steering.csv"
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
LOG_STEP_NS = 5_000_000_000  # the rebuilt F-10 log's row spacing while drilling (tools/make_f10.py)
HEADER = "md_m,steering_ratio_pct,toolface_deg,source\n"


def _tool() -> ModuleType:
    spec = importlib.util.spec_from_file_location("make_f10", REPO / "tools" / "make_f10.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["make_f10"] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_rows_in_si_with_units_from_the_header() -> None:
    t = parse_steering_table(HEADER + "1405,100,342,line 248\n1443,100,270,line 249\n1463,,,POOH\n", "t.csv")
    assert [r.md_m for r in t.rows] == [1405.0, 1443.0, 1463.0]
    first, second, third = (r.command for r in t.rows)
    assert first == RssCommand(1.0, pytest.approx(math.radians(342.0 - 360.0)))
    assert second is not None and second.toolface_rad == pytest.approx(-math.pi / 2)
    assert third is None and t.rows[2].note == "POOH"  # not recorded
    assert t.at(1400.0) is None and t.at(1443.0) is t.rows[1] and t.at(1e4) is t.rows[2]


def test_units_in_brackets_feet_fraction_and_a_unit_row() -> None:
    a = parse_steering_table("MD [ft],Steering ratio [fraction],Toolface [rad]\n1000,0.5,1.0\n", "a.csv")
    assert a.rows[0].md_m == pytest.approx(304.8) and a.rows[0].command == RssCommand(0.5, 1.0)
    b = parse_steering_table("md;ratio;tf\nm;%;deg\n10;20;90\n", "b.csv")
    assert b.rows[0].command == RssCommand(0.2, pytest.approx(math.pi / 2))


@pytest.mark.parametrize(("row", "field", "value"), [
    ("1405,250,342", "steering ratio", "2.5"),
    ("1405,100,1e9", "toolface_rad", "17453292"),
    ("1405,nan,342", "steering_ratio_pct", "nan"),
    ("1405,100,inf", "toolface_deg", "inf"),
    ("nan,100,0", "md_m", "nan"),
    ("-5,100,0", "md_m", "-5"),
    ("1405,-1,0", "steering ratio", "-0.01"),
    ("1405,100,", "toolface_deg", "''"),
    ("1405,abc,0", "steering_ratio_pct", "abc"),
])
def test_bad_rows_are_refused_by_name(row: str, field: str, value: str) -> None:
    with pytest.raises(InvalidInputError) as info:
        parse_steering_table(HEADER.replace(",source", "") + row + "\n", "bad.csv")
    text = str(info.value)
    assert "bad.csv line 2" in text and field in text and value in text


def test_md_not_increasing_names_both_lines() -> None:
    with pytest.raises(InvalidInputError) as info:
        parse_steering_table(HEADER + "1405,100,342,a\n1405,100,270,b\n", "t.csv")
    assert "t.csv line 3 md_m" in str(info.value) and "line 2" in str(info.value)


@pytest.mark.parametrize(("text", "what"), [
    ("md_m,toolface_deg\n1,2\n", "column 'ratio'"),
    ("md,ratio_pct,toolface_deg\n1,2,3\n", "column 'md' unit"),
    ("md_m,ratio_kn,toolface_deg\n1,2,3\n", "'kn' is a force unit"),
    ("md_m,ratio_pct,toolface_deg\n", "at least one setting"),
    ("md_m,ratio_pct,tf_deg,toolface_deg\n1,2,3,4\n", "one column for each quantity"),
])
def test_bad_tables_are_refused_by_name(text: str, what: str) -> None:
    with pytest.raises(InvalidInputError, match=what):
        parse_steering_table(text, "t.csv")


@FAST
@given(st.text(max_size=300))
def test_garbage_raises_only_the_project_error(text: str) -> None:
    try:
        parse_steering_table(HEADER + text, "g.csv")
    except InvalidInputError:
        pass


@FAST
@given(st.lists(st.tuples(st.floats(0.1, 50.0), st.floats(0.0, 100.0), st.floats(-360.0, 360.0)),
                min_size=1, max_size=20))
def test_written_tables_read_back(rows: list[tuple[float, float, float]]) -> None:
    md = [float(x) for x in np.cumsum([r[0] for r in rows])]
    text = HEADER + "".join(f"{m!r},{r!r},{t!r},note {k}\n"
                            for k, (m, (_, r, t)) in enumerate(zip(md, rows, strict=True)))
    table = parse_steering_table(text, "w.csv")
    assert [row.md_m for row in table.rows] == md
    for row, (_, ratio, tf) in zip(table.rows, rows, strict=True):
        assert row.command is not None
        assert row.command.ratio == pytest.approx(ratio / 100.0, abs=1e-15)
        assert -math.pi < row.command.toolface_rad <= math.pi
        assert math.cos(row.command.toolface_rad) == pytest.approx(math.cos(math.radians(tf)), abs=1e-9)
        assert math.sin(row.command.toolface_rad) == pytest.approx(math.sin(math.radians(tf)), abs=1e-9)


@FAST
@given(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True))
def test_check_command_refuses_or_returns_a_valid_setting(ratio: float, toolface: float) -> None:
    try:
        c = check_command(ratio, toolface, "x")
    except InvalidInputError as exc:
        assert "x " in str(exc)
        return
    assert 0.0 <= c.ratio <= 1.0 and -math.pi < c.toolface_rad <= math.pi


def test_ratio_to_force_and_curvature() -> None:
    """Full command is the actuator limit (MODEL.md §11); the curvature is r K_rated along tau."""
    c = RssCommand(0.6, wrap_toolface_rad(math.radians(90.0)))
    assert command_force_n(c, 7500.0) == pytest.approx(4500.0)
    assert command_ratio(-4500.0, 7500.0) == pytest.approx(0.6)
    kb, kr = commanded_curvature_per_m(c, dls_deg_per_30m_to_curvature(6.0))
    assert kb == pytest.approx(0.0, abs=1e-15) and kr == pytest.approx(dls_deg_per_30m_to_curvature(3.6))
    with pytest.raises(InvalidInputError, match="force_max_n"):
        command_force_n(c, 0.0)


def test_rated_dls_parameter() -> None:
    assert rated_curvature_per_m({}) == pytest.approx(dls_deg_per_30m_to_curvature(6.0))
    assert rated_curvature_per_m({"actuator.rated_dls_deg_per_30m": 4.6}) == pytest.approx(
        dls_deg_per_30m_to_curvature(4.6))
    for bad in (0.0, math.nan, 1e9):
        with pytest.raises(ParameterError, match=r"actuator\.rated_dls_deg_per_30m"):
            build_from_params({"actuator.rated_dls_deg_per_30m": bad})


def _log(tmp_path: Path) -> tuple[Path, Path]:
    log = tmp_path / "log.csv"
    rows = [f"{500 + 0.5 * k},100,36\n" for k in range(200)]  # 36 m/h: 50 s per 0.5 m row
    log.write_text("MD [m],WOB [kN],ROP [m/h]\n" + "".join(rows))
    lmap = tmp_path / "m.yaml"
    lmap.write_text("header_units: brackets\nfields: {md: MD, wob: WOB, rop: ROP}\nsteer_period_s: 20\n")
    return log, lmap


def test_import_steering_holds_each_setting_from_its_md(tmp_path: Path) -> None:
    log, lmap = _log(tmp_path)
    table = tmp_path / "s.csv"
    table.write_text(HEADER + "520,50,90,a\n540,,,b\n560,100,0,c\n")
    out = tmp_path / "o.mcap"
    rep = import_well(XML, log, out, log_map=lmap, force_max_n=8000.0, steering=table)
    assert "steering table s.csv: 3 rows (2 settings, 1 not recorded" in rep.steering
    msgs, _ = read_all(out)
    wobs = [(m.log_time_ns, m.decode().bit_depth_m) for m in msgs if m.topic == "/wob"]
    steer = [(m.log_time_ns, m.decode()) for m in msgs if m.topic == "/rss_command"]
    assert [t for t, _ in steer] == sorted(t for t, _ in steer)
    t_of = dict((round(md, 3), t) for t, md in wobs)
    for t, s in steer:  # the setting at the bit's depth: the deepest WOB row at or before t
        md = max(d for tw, d in wobs if tw <= t)
        if md < 520 or 540 <= md < 560:
            assert s.force_n == 0.0 and math.isnan(s.toolface_rad)
        elif md < 540:
            assert s.force_n == pytest.approx(4000.0) and s.toolface_rad == pytest.approx(math.pi / 2)
        else:
            assert s.force_n == pytest.approx(8000.0) and s.toolface_rad == 0.0
    for md in (520.0, 540.0, 560.0):  # each setting also published when the bit reaches its md
        assert any(t == t_of[md] + 1 for t, _ in steer)
    gaps = np.diff([t for t, _ in steer])
    assert gaps.max() <= 20e9 + 1  # repeated every steer_period_s: never stale


def test_import_steering_needs_params_and_refuses_a_second_source(tmp_path: Path) -> None:
    log, lmap = _log(tmp_path)
    table = tmp_path / "s.csv"
    table.write_text(HEADER + "520,50,90,a\n")
    with pytest.raises(InvalidInputError, match=r"actuator\.force_max_n"):
        import_well(XML, log, tmp_path / "o.mcap", log_map=lmap, steering=table)
    both = tmp_path / "both.yaml"
    both.write_text("header_units: brackets\nfields: {md: MD, wob: WOB, rop: ROP, steer_force: WOB}\n")
    with pytest.raises(InvalidInputError, match="not both"):
        import_well(XML, log, tmp_path / "o.mcap", log_map=both, force_max_n=1.0, steering=table)
    assert not (tmp_path / "o.mcap").exists()


def test_cli_bad_steering_table_is_exit_2_naming_line_and_value(tmp_path: Path) -> None:
    log, lmap = _log(tmp_path)
    table = tmp_path / "s.csv"
    table.write_text(HEADER + "520,250,90,a\n")
    res = subprocess.run([sys.executable, "-m", "bha_advisor.cli", "import", "--surveys", str(XML), "--log",
                          str(log), "--log-map", str(lmap), "--steering", str(table), "--params", str(PARAMS),
                          "--out", str(tmp_path / "o.mcap")], capture_output=True, text=True, check=False)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "s.csv line 2 steering ratio = 2.5" in res.stderr
    assert not (tmp_path / "o.mcap").exists()


def test_f10_table_rows_cite_report_lines_that_say_them() -> None:
    """Every row of the bundled table is what the tool's rules read in its verbatim report line."""
    tool = _tool()
    with open(F10_TABLE, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    table = parse_steering_table(F10_TABLE.read_text(encoding="utf-8"), F10_TABLE.name)
    assert len(table.rows) == len(rows)
    settings_seen = []
    for row, parsed in zip(rows, table.rows, strict=True):
        said = tool._settings(row["report_text"])
        if parsed.command is None:
            text = row["report_text"]
            assert not said and any(p.search(text) for p in (tool._DOWNLINK, tool._POOH, tool._STEERED))
        else:
            pct, tf = float(row["steering_ratio_pct"]), float(row["toolface_deg"])
            assert (pct, tf) in [(r, t) for _, r, t in said]
            settings_seen.append((parsed.md_m, pct, tf))
    assert settings_seen[:2] == [(1405.0, 100.0, 342.0), (1443.0, 100.0, 270.0)]  # the reports' 17 1/2 in
    assert [(p, t) for _, p, t in settings_seen[2:]] == [(20.0, 90.0), (60.0, 90.0), (80.0, 90.0)]


def test_f10_bags_carry_the_table_at_the_params_force_limit() -> None:
    table = parse_steering_table(F10_TABLE.read_text(encoding="utf-8"), F10_TABLE.name)
    for name in ("volve_f10_17in", "volve_f10_8in"):
        force_max = build_from_params(params_from_yaml(BAGS / f"{name}_params.yaml"))[0].force_max_n
        msgs, _ = read_all(BAGS / f"{name}.mcap")
        bit, wob_ns = -math.inf, -math.inf
        seen = set()
        for m in msgs:
            d = m.decode()
            if m.topic == "/wob":
                bit, wob_ns = max(bit, d.bit_depth_m), m.log_time_ns
            elif m.topic == "/rss_command" and m.log_time_ns - wob_ns < LOG_STEP_NS:  # the bit's depth known
                row = table.at(bit)
                want = 0.0 if row is None or row.command is None else command_force_n(row.command, force_max)
                assert d.force_n == pytest.approx(want), (name, bit)
                seen.add((round(d.force_n / force_max, 6), round(d.toolface_rad, 6)) if d.force_n else 0.0)
        assert len(seen) >= 3, (name, seen)  # the section's settings all appear


def test_steering_file_binary_fifo_and_missing_are_refused_by_name(tmp_path: Path) -> None:
    from bha_advisor.importers.importer import read_steering
    from bha_advisor.io.files import InputFileError

    binary = tmp_path / "b.csv"
    binary.write_bytes(b"md_m,ratio_pct,toolface_deg\n\x00\x01")
    with pytest.raises(InvalidInputError, match="NUL byte"):
        read_steering(binary)
    fifo = tmp_path / "f.csv"
    os.mkfifo(fifo)
    with pytest.raises(InputFileError, match="steering table"):
        read_steering(fifo)  # refused before anything blocks
    with pytest.raises(InputFileError, match="steering table"):
        read_steering(tmp_path / "none.csv")


def test_import_never_overwrites_the_steering_table(tmp_path: Path) -> None:
    log, lmap = _log(tmp_path)
    table = tmp_path / "s.csv"
    table.write_text(HEADER + "520,50,90,a\n")
    before = table.read_bytes()
    with pytest.raises(InvalidInputError, match="steering table"):
        import_well(XML, log, table, log_map=lmap, force_max_n=8000.0, steering=table)
    res = subprocess.run([sys.executable, "-m", "bha_advisor.cli", "import", "--surveys", str(XML), "--log",
                          str(log), "--log-map", str(lmap), "--steering", str(table), "--params", str(PARAMS),
                          "--out", str(table)], capture_output=True, text=True, check=False)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert table.read_bytes() == before
