"""`bha-advisor import` at its bounds: special files, out-of-range stations and stamps, ragged and
wrapped LAS, a missing output folder, and the memory a large CSV log costs (measured, not mocked)."""

from __future__ import annotations

import io
import math
import os
import subprocess
import sys
from pathlib import Path

import lasio
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bha_advisor.bag.bags import read_all
from bha_advisor.errors import ConfigError, InvalidInputError
from bha_advisor.importers.csv_log import parse_csv_log, parse_csv_stream
from bha_advisor.importers.importer import import_well, read_log
from bha_advisor.importers.las import parse_las
from bha_advisor.importers.mapping import load_log_map
from bha_advisor.importers.surveys_csv import parse_surveys_csv

REPO = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "bha_advisor.cli"]
SURVEYS = "md [m],inc [deg],azi [deg]\n0,0,0\n500,10,45\n1000,20,45\n"
MAP = "header_units: brackets\nfields: {md: MD, wob: WOB, rop: ROP}\n"
LOG = "MD [m],WOB [kN],ROP [m/h]\n600,100,20\n610,110,20\n620,120,20\n"
CLI_TIMEOUT_S = 120  # a FIFO that blocked would hang: the timeout fails the test instead
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _files(tmp: Path, log: str = LOG, lmap: str = MAP, surveys: str = SURVEYS) -> tuple[Path, Path, Path]:
    s, lg, m = tmp / "s.csv", tmp / "log.csv", tmp / "map.yaml"
    s.write_text(surveys)
    lg.write_text(log)
    m.write_text(lmap)
    return s, lg, m


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=CLI_TIMEOUT_S, check=False)


@pytest.mark.parametrize("which", ["--surveys", "--log", "--log-map"])
def test_a_fifo_as_any_input_is_refused_by_name_not_waited_on(tmp_path: Path, which: str) -> None:
    s, lg, m = _files(tmp_path)
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    paths = {"--surveys": str(s), "--log": str(lg), "--log-map": str(m), which: str(fifo)}
    res = _cli("import", *[x for kv in paths.items() for x in kv], "--out", str(tmp_path / "o.mcap"))
    assert res.returncode == 2, res.stderr
    assert "FIFO" in res.stderr and str(fifo) in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "o.mcap").exists()


def test_out_in_a_missing_folder_is_refused_and_the_folder_not_created(tmp_path: Path) -> None:
    s, lg, m = _files(tmp_path)
    res = _cli("import", "--surveys", str(s), "--log", str(lg), "--log-map", str(m),
               "--out", str(tmp_path / "nodir" / "x.mcap"))
    assert res.returncode == 2 and "nodir" in res.stderr and "does not exist" in res.stderr, res.stderr
    assert not (tmp_path / "nodir").exists()


@pytest.mark.parametrize(("row", "field"), [("1e308,10,45", "md_m"), ("-5,10,45", "md_m"),
                                            ("700,200,45", "inclination_rad"), ("700,10,1e6", "azimuth_rad"),
                                            ("inf,10,45", "md_m")])
def test_an_implausible_survey_station_is_refused_naming_line_and_field(row: str, field: str) -> None:
    text = SURVEYS + row + "\n"
    with pytest.raises(InvalidInputError, match=rf"s\.csv line 5 {field}"):
        parse_surveys_csv(text, "s.csv")


def test_a_rop_clock_past_2038_names_start_utc_the_map_and_the_log(tmp_path: Path) -> None:
    """1000 m at 1 m/h from 2037-12-31 is 41 days: past the last int32 second of a ROS stamp."""
    s, lg, m = _files(tmp_path, "MD [m],WOB [kN],ROP [m/h]\n600,100,1\n1600,100,1\n",
                      MAP + "start_utc: '2037-12-31T00:00:00Z'\n")
    with pytest.raises(InvalidInputError) as exc:
        import_well(s, lg, tmp_path / "o.mcap", log_map=m)
    msg = str(exc.value)
    assert "log.csv" in msg and "2037-12-31T00:00:00Z" in msg and "map.yaml" in msg and "2038-01-19" in msg
    res = _cli("import", "--surveys", str(s), "--log", str(lg), "--log-map", str(m), "--out",
               str(tmp_path / "o.mcap"))
    assert res.returncode == 2 and "start_utc" in res.stderr and "int32" in res.stderr, res.stderr
    assert not (tmp_path / "o.mcap").exists()


def test_a_clock_before_1970_is_refused_naming_start_utc(tmp_path: Path) -> None:
    s, lg, m = _files(tmp_path, lmap=MAP + "start_utc: '1969-06-01T00:00:00Z'\n")
    with pytest.raises(InvalidInputError, match=r"log\.csv ROP clock = '1969-06-01.*1970-01-01.*1969-06-01"):
        import_well(s, lg, tmp_path / "o.mcap", log_map=m)


def test_a_time_log_past_2038_names_its_time_column(tmp_path: Path) -> None:
    log = "TIME,MD [m],WOB [kN]\n2040-01-01T00:00:00Z,600,100\n2040-01-01T00:00:05Z,601,100\n"
    s, lg, m = _files(tmp_path, log, "header_units: brackets\nfields: {md: MD, wob: WOB, time: TIME}\n")
    with pytest.raises(InvalidInputError, match=r"log\.csv column 'TIME' = '2040-01-01T00:00:00Z'"):
        import_well(s, lg, tmp_path / "o.mcap", log_map=m)
    elapsed = "T [s],MD [m],WOB [kN]\n0,600,100\n3e9,601,100\n"  # 95 years after the start
    s, lg, m = _files(tmp_path, elapsed, "header_units: brackets\nfields: {md: MD, wob: WOB, time: T}\n")
    with pytest.raises(InvalidInputError, match=r"column 'T \[s\]' \(time\).*start_utc '2000-01-01"):
        import_well(s, lg, tmp_path / "o.mcap", log_map=m)


@pytest.mark.parametrize("value", ["1e-300", "1.0e-300", "0.001", "-1"])
def test_a_rop_floor_that_would_stretch_the_clock_is_refused_naming_key_and_file(tmp_path: Path,
                                                                                value: str) -> None:
    m = tmp_path / "map.yaml"
    m.write_text(MAP + f"min_rop_m_per_h: {value}\n")
    with pytest.raises(ConfigError, match=r"map\.yaml: key 'min_rop_m_per_h'"):
        load_log_map(m)
    s, lg, _ = _files(tmp_path, "MD [m],WOB [kN],ROP [m/h]\n600,100,0\n700,100,0\n", m.read_text())
    res = _cli("import", "--surveys", str(s), "--log", str(lg), "--log-map", str(m), "--out",
               str(tmp_path / "o.mcap"))
    assert res.returncode == 2 and "min_rop_m_per_h" in res.stderr and "map.yaml" in res.stderr, res.stderr


# ---------------------------------------------------------------- LAS rows

LAS_HEAD = """~Version
 VERS. 2.0 : LAS 2.0
 WRAP. {wrap} : one or several lines per depth step
~Well
 NULL. -999.25 : null
~Curve
 DEPT.M : depth
 WOB.KN : weight on bit
 ROP.M/H : rate of penetration
 RPM.RPM : rotary speed
~A
"""
ROWS = [(100.0 + 0.5 * k, 120.0 + k, 30.0 + k, 100.0 + k) for k in range(6)]


def _unwrapped(rows: list[tuple[float, ...]]) -> str:
    return LAS_HEAD.format(wrap="NO") + "".join(" ".join(map(repr, r)) + "\n" for r in rows)


def _wrapped(rows: list[tuple[float, ...]], split: int = 2) -> str:
    """The LAS 2.0 wrapped layout: the index alone on its line, the other values over lines."""
    body = ""
    for r in rows:
        body += f"{r[0]!r}\n"
        rest = [repr(v) for v in r[1:]]
        body += "".join(" ".join(rest[k:k + split]) + "\n" for k in range(0, len(rest), split))
    return LAS_HEAD.format(wrap="YES") + body


def _curves(text: str) -> dict[str, list[float]]:
    t = parse_las(text, "w.las")
    return {k: [float(x) for x in c.numbers] for k, c in t.columns.items() if c.numbers is not None}


def test_a_wrapped_las_reads_as_the_same_log_unwrapped() -> None:
    flat = _curves(_unwrapped(ROWS))
    assert flat["WOB"] == [r[1] for r in ROWS]
    assert _curves(_wrapped(ROWS)) == flat
    assert _curves(_wrapped(ROWS, split=1)) == flat
    las = lasio.LASFile()  # and lasio's own wrapped writing
    for k, (name, unit) in enumerate((("DEPT", "M"), ("WOB", "KN"), ("ROP", "M/H"), ("RPM", "RPM"))):
        las.append_curve(name, np.array([r[k] for r in ROWS]), unit=unit)
    buf = io.StringIO()
    las.write(buf, wrap=True, version=2.0)
    assert "WRAP.   YES" in buf.getvalue()
    assert _curves(buf.getvalue()) == flat


def test_a_wrapped_las_imports_with_its_wob(tmp_path: Path) -> None:
    s, _, _ = _files(tmp_path)
    lg = tmp_path / "w.las"
    lg.write_text(_wrapped([(600.0 + k, 100.0 + k, 20.0, 90.0) for k in range(20)]))
    rep = import_well(s, lg, tmp_path / "o.mcap")
    assert rep.wob_messages == 20
    msgs, _ = read_all(tmp_path / "o.mcap")
    wob = [m.decode().wob_n for m in msgs if m.type_name.endswith("WeightOnBit")]
    assert wob == pytest.approx([(100.0 + k) * 1000.0 for k in range(20)])


def test_a_ragged_las_row_is_refused_naming_its_line() -> None:
    text = _unwrapped(ROWS)
    lines = text.splitlines(keepends=True)
    short = len(LAS_HEAD.splitlines()) + 2  # the third data row (1-based line number)
    lines[short - 1] = " ".join(lines[short - 1].split()[:3]) + "\n"
    with pytest.raises(InvalidInputError, match=rf"w\.las line {short} = 3 .*4 values, one per curve"):
        parse_las("".join(lines), "w.las")
    wrapped = _wrapped(ROWS).replace("\n122.0 32.0\n", "\n122.0\n", 1)  # a wrapped step one value short
    with pytest.raises(InvalidInputError, match=r"w\.las line \d+ = \d+ .*4 values in the wrapped depth"):
        parse_las(wrapped, "w.las")


@FAST
@given(rows=st.lists(st.tuples(*[st.floats(-1e6, 1e6, allow_nan=False)] * 4), min_size=1, max_size=30),
       split=st.integers(1, 3), cut=st.data())
def test_las_wrapped_or_not_reads_every_value_and_any_missing_value_is_refused(
        rows: list[tuple[float, ...]], split: int, cut: st.DataObject) -> None:
    rows = [tuple(round(v, 3) for v in r) for r in rows]
    expected = {name: [r[k] for r in rows] for k, name in enumerate(("DEPT", "WOB", "ROP", "RPM"))}
    for text in (_unwrapped(rows), _wrapped(rows, split)):
        got = _curves(text)
        for name, vals in expected.items():
            assert got[name] == pytest.approx([math.nan if v == -999.25 else v for v in vals], nan_ok=True)
    text = _unwrapped(rows)
    head = len(LAS_HEAD.splitlines())
    lines = text.splitlines()
    k = cut.draw(st.integers(head, len(lines) - 1))
    lines[k] = " ".join(lines[k].split()[:-1])  # one value dropped from one row
    with pytest.raises(InvalidInputError, match=rf"line {k + 1} "):
        parse_las("\n".join(lines) + "\n", "w.las")


# ---------------------------------------------------------------- CSV streaming

CELL = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                 st.sampled_from(["", "-999.25", " 7 "]), st.text(alphabet="abcé1.,;\"-: ", max_size=8))


@FAST
@given(table=st.lists(st.lists(CELL, min_size=3, max_size=3), min_size=1, max_size=40),
       encoding=st.sampled_from(["utf-8", "latin-1", "utf-8-sig"]))
def test_csv_columns_keep_every_cell_as_text_or_the_same_number(table: list[list[str]],
                                                                 encoding: str) -> None:
    """Compact storage is exact: a numeric column holds float(cell) (NaN for a null), a column with
    any other cell holds text that reads back to the same value; from a byte stream as from text."""
    import csv

    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([["A", "B", "C"], *table])
    text = buf.getvalue()
    nulls = ("", "-999.25")
    try:
        from_text = parse_csv_log(text, "t.csv", ",", nulls)
    except InvalidInputError:
        return
    from_bytes = parse_csv_stream(io.BytesIO(text.encode(encoding)), "t.csv", ",", nulls)
    rows = [r for r in table if any(c.strip() for c in r)]
    for k, name in enumerate("ABC"):
        for col in (from_text.columns[name], from_bytes.columns[name]):
            assert len(col) == len(rows)
            if col.numbers is not None:
                want = [math.nan if r[k].strip() in nulls else float(r[k]) for r in rows]
                assert list(col.numbers) == pytest.approx(want, nan_ok=True)
            else:
                assert col.cells is not None
                for cell, r in zip(col.cells, rows, strict=True):
                    if cell != r[k]:  # a number written back as text when the column turned to text
                        assert _value(cell, nulls) == pytest.approx(_value(r[k], nulls), nan_ok=True)


def _value(cell: str, nulls: tuple[str, ...]) -> float:
    return math.nan if cell.strip() in nulls else float(cell)


def test_a_latin1_byte_deep_in_a_csv_log_rereads_the_file_as_latin1(tmp_path: Path) -> None:
    body = "".join(f"{600 + k * 0.01:.2f},100,20,ok\n" for k in range(50_000))
    lg = tmp_path / "log.csv"
    lg.write_bytes(("MD,WOB,ROP,NOTE\n" + body + "700,100,20,d\xe9but\n").encode("latin-1"))
    table = read_log(lg)
    assert table.rows == 50_001 and table.columns["NOTE"].cells is None  # not mapped: name only
    md = table.columns["MD"].numbers
    assert md is not None and md[-1] == 700.0


def test_a_binary_log_is_refused_naming_the_line() -> None:
    with pytest.raises(InvalidInputError, match=r"x content = 'NUL byte on line 2'.*binary file"):
        parse_csv_log("MD,WOB\n1,\x002\n", "x")


def test_a_witsml_log_streams_its_rows_and_wants_its_curve_list_first() -> None:
    from bha_advisor.importers.witsml import parse_log

    rows = "".join(f"<data>{600 + k},{100 + k},-999.25</data>" for k in range(1000))
    head = ('<logs version="1.4.1.1"><log><indexType>measured depth</indexType><indexCurve>DEPT</indexCurve>'
            "<nullValue>-999.25</nullValue><logData>")
    lists = "<mnemonicList>DEPT,WOB,ROP</mnemonicList><unitList>m,kN,m/h</unitList>"
    t = parse_log(head + lists + rows + "</logData></log></logs>", "l.xml")
    assert t.rows == 1000 and t.index_kind == "depth" and t.columns["WOB"].unit == "kN"
    wob, rop = t.columns["WOB"].numbers, t.columns["ROP"].numbers
    assert wob is not None and list(wob[:2]) == [100.0, 101.0]
    assert rop is not None and np.isnan(rop).all()
    with pytest.raises(InvalidInputError, match=r"l\.xml <mnemonicList> = None .*before the rows"):
        parse_log(head + rows + lists + "</logData></log></logs>", "l.xml")


@pytest.mark.slow  # a 20 MB log imported in a child process; the CSV importer has quick tests of its own
def test_import_memory_grows_with_the_log_by_a_few_bytes_per_byte(tmp_path: Path) -> None:
    """Peak RSS (the child's ru_maxrss from wait4) above a one-row import, for a 20 MB CSV log.

    The bound (6 bytes of memory per byte of log) is the measured figure (under 4) with headroom; a
    log held as Python strings costs about 12."""
    sys.path.insert(0, str(REPO / "bench"))
    try:
        import memory_bounds as mb
    finally:
        sys.path.pop(0)
    lg = tmp_path / "log.csv"
    base, _ = mb.run_import(tmp_path, lg, mb.write_csv_log(lg, 1), "csv")
    size = 20 * mb.MB
    rss, _ = mb.run_import(tmp_path, lg, mb.write_csv_log(lg, size), "csv")
    assert (rss - base) / lg.stat().st_size < 6.0, (rss, base)
    assert np.isfinite(rss)
