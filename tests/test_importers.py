"""bha-advisor import: real Volve files (WITSML trajectory, USROP CSV), LAS, WITSML logs, units."""

from __future__ import annotations

import math
import resource
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bha_advisor.bag.bags import read_all
from bha_advisor.errors import ConfigError, InvalidInputError
from bha_advisor.importers.importer import import_well, read_log, read_surveys
from bha_advisor.importers.mapping import load_log_map, map_log
from bha_advisor.importers.unit_table import FORCE, LENGTH, factor_to_si
from bha_advisor.units import RAD_PER_DEG

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data" / "volve"  # copies of ../shared/data/real (see its README.md)
BAGS = REPO / "bags"
XML = DATA / "F-9A_trajectory_witsml141.xml"
SURVEY_CSV = DATA / "F-9A_trajectory.csv"
USROP = DATA / "USROP_A_0_F-9A_depth_md_wob_rop.csv"
VOLVE_MAP = BAGS / "volve_usrop_map.yaml"
CLI = Path(sys.executable).with_name("bha-advisor")
SPLIT_MD_M = 883.0


def test_witsml_trajectory_of_f9a_parses_every_station() -> None:
    s = read_surveys(XML)
    assert len(s.stations) == 25 and s.azimuth_reference == "true north" and not s.skipped
    assert s.stations[0].md_m == 0.0 and s.stations[-1].md_m == 1206.0
    assert s.stations[10].md_m == pytest.approx(537.599975585938, abs=1e-12)
    assert max(st.inclination_rad for st in s.stations) / RAD_PER_DEG == pytest.approx(59.1, abs=0.05)


@pytest.mark.parametrize(
    ("well", "stations", "max_inc_deg"), [("F-4", 87, 55.2), ("F-7", 42, 9.5), ("F-9A", 25, 59.1)]
)
def test_witsml_and_csv_surveys_agree_to_the_csv_rounding(
    well: str, stations: int, max_inc_deg: float
) -> None:
    """The three raw Volve WITSML trajectories; the CSVs are the XML converted to degrees with
    6 decimals (SOURCE.md gives the station counts and maximum inclinations)."""
    x = read_surveys(DATA / f"{well}_trajectory_witsml141.xml")
    c = read_surveys(DATA / f"{well}_trajectory.csv")
    assert len(x.stations) == len(c.stations) == stations and x.azimuth_reference == "true north"
    assert max(s.inclination_rad for s in x.stations) / RAD_PER_DEG == pytest.approx(max_inc_deg, abs=0.05)
    for a, b in zip(x.stations, c.stations, strict=True):
        assert abs(a.md_m - b.md_m) <= 5.1e-7
        assert abs(a.inclination_rad - b.inclination_rad) / RAD_PER_DEG <= 5.1e-7
        d_azi = math.remainder(a.azimuth_rad - b.azimuth_rad, 2 * math.pi)
        assert abs(d_azi) / RAD_PER_DEG <= 5.1e-7


@pytest.mark.parametrize(
    ("bag", "md_from", "md_to"),
    [("volve_f9a_12in.mcap", -math.inf, SPLIT_MD_M), ("volve_f9a_8in.mcap", SPLIT_MD_M, math.inf)],
)
def test_bundled_volve_bags_are_the_general_import(
    tmp_path: Path, bag: str, md_from: float, md_to: float
) -> None:
    """The bundled bags are exactly what the importer makes of the real files + the shipped map."""
    out = tmp_path / bag
    rep = import_well(XML, USROP, out, log_map=VOLVE_MAP, md_from_m=md_from, md_to_m=md_to)
    assert out.read_bytes() == (BAGS / bag).read_bytes()
    msgs, _ = read_all(out)
    assert rep.wob_messages == sum(m.topic == "/wob" for m in msgs)
    assert rep.survey_messages == sum(m.topic == "/survey" for m in msgs)
    assert "ROP clock" in rep.time_base and "0 N every 5 s" in rep.steering


def test_csv_surveys_give_the_same_bag_but_for_the_rounding(tmp_path: Path) -> None:
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    import_well(XML, USROP, a, log_map=VOLVE_MAP, md_to_m=SPLIT_MD_M)
    import_well(SURVEY_CSV, USROP, b, log_map=VOLVE_MAP, md_to_m=SPLIT_MD_M)
    ma, _ = read_all(a)
    mb, _ = read_all(b)
    assert [(m.topic, m.log_time_ns) for m in ma] == [(m.topic, m.log_time_ns) for m in mb]
    differ = [(x, y) for x, y in zip(ma, mb, strict=True) if x.data != y.data]
    assert differ and all(x.topic == "/survey" for x, _ in differ)
    for x, y in differ:
        assert abs(x.decode().inclination_rad - y.decode().inclination_rad) < 1e-8


def test_rop_clock_follows_the_log(tmp_path: Path) -> None:
    """Independent check of the time base on the real log: t = sum d(md)/ROP with the 1 m/h floor."""
    import csv

    rows = list(csv.DictReader(USROP.open(newline="")))
    md = np.array([float(r["Measured Depth m"]) for r in rows])
    rop = np.array([float(r["Rate of Penetration m/h"]) for r in rows])
    sel = md < SPLIT_MD_M
    md, rop = md[sel], rop[sel]
    held = rop.copy()
    for k in range(len(held)):  # hold the last valid ROP (the floor before the first)
        if not (np.isfinite(held[k]) and held[k] >= 1.0):
            held[k] = held[k - 1] if k else 1.0
    t_s = np.concatenate([[0.0], np.cumsum(np.diff(md) / (held[1:] / 3600.0))])
    out = tmp_path / "v.mcap"
    import_well(XML, USROP, out, log_map=VOLVE_MAP, md_to_m=SPLIT_MD_M)
    wob = [m for m in read_all(out)[0] if m.topic == "/wob"]
    t0 = wob[0].log_time_ns
    got = np.array([(m.log_time_ns - t0) / 1e9 for m in wob])
    assert len(got) == len(t_s)
    np.testing.assert_allclose(got, t_s, atol=1e-6)
    assert wob[0].decode().wob_n == pytest.approx(5.8422697256 * 9806.65, rel=1e-12)


def test_units_table_refuses_unknown_and_wrong_dimension() -> None:
    assert factor_to_si("kkgf", FORCE, "x") == pytest.approx(9806.65)
    assert factor_to_si("KLB", FORCE, "x") == pytest.approx(4448.2216152605)
    assert factor_to_si("KDN", FORCE, "x") == 10000.0
    assert factor_to_si("F", LENGTH, "x") == 0.3048
    with pytest.raises(InvalidInputError, match="furlong"):
        factor_to_si("furlong", LENGTH, "log.las curve 'DEPT'")
    with pytest.raises(InvalidInputError, match="'m/h' is a speed unit"):
        factor_to_si("m/h", FORCE, "log.csv column 'WOB'")


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(CLI), *args], capture_output=True, text=True, timeout=120, check=False)


def volve_8in_import(out: Path) -> list[str]:
    """The CLI arguments that import the 8.5-in section of F-9A into ``out`` (= bags/volve_f9a_8in.mcap)."""
    return ["import", "--surveys", str(XML), "--log", str(USROP), "--log-map", str(VOLVE_MAP),
            "--md-from", "883", "--out", str(out)]


def test_cli_import_writes_the_bag_and_reports(tmp_path: Path) -> None:
    out = tmp_path / "v8.mcap"
    res = run_cli(*volve_8in_import(out))
    assert res.returncode == 0, res.stderr
    assert "5944 WOB, 8 surveys" in res.stdout and "ROP clock" in res.stdout
    assert out.read_bytes() == (BAGS / "volve_f9a_8in.mcap").read_bytes()
    assert not list(tmp_path.glob(".*.tmp"))  # the temporary file was renamed away


FSIZE_LIMIT_BYTES = 128 * 1024  # the 8.5-in bag is ~470 kB: its write fails part way


def _small_files() -> None:
    """In the child: files may not grow past FSIZE_LIMIT_BYTES; a write beyond fails with EFBIG."""
    resource.setrlimit(resource.RLIMIT_FSIZE, (FSIZE_LIMIT_BYTES, FSIZE_LIMIT_BYTES))
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # else the kernel kills the process instead


def test_an_import_failing_while_writing_keeps_the_old_output_and_leaves_no_partial_file(
    tmp_path: Path,
) -> None:
    """The bag write fails part way (real EFBIG from RLIMIT_FSIZE, not a mock): exit 2, one line,
    the existing output byte for byte as it was, no temporary left; then a clean run replaces it."""
    out = tmp_path / "v8.mcap"
    old = b"an earlier output, kept until a new bag is complete\n"
    out.write_bytes(old)
    args = volve_8in_import(out)
    res = subprocess.run([str(CLI), *args], capture_output=True, text=True, timeout=120, check=False,
                         preexec_fn=_small_files)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "too large" in res.stderr.lower(), res.stderr  # EFBIG: "File too large"
    assert out.read_bytes() == old
    assert [p.name for p in tmp_path.iterdir()] == ["v8.mcap"]  # no partial or temporary file
    res = run_cli(*args)
    assert res.returncode == 0, res.stderr
    assert out.read_bytes() == (BAGS / "volve_f9a_8in.mcap").read_bytes()
    assert [p.name for p in tmp_path.iterdir()] == ["v8.mcap"]


def test_cli_refuses_to_overwrite_an_input(tmp_path: Path) -> None:
    log = tmp_path / "log.csv"
    log.write_bytes(USROP.read_bytes())
    res = run_cli(
        "import", "--surveys", str(XML), "--log", str(log), "--log-map", str(VOLVE_MAP), "--out", str(log)
    )
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "refusing to overwrite it" in res.stderr
    assert log.read_bytes() == USROP.read_bytes()


def test_cli_bad_unit_is_exit_2_naming_file_column_and_unit(tmp_path: Path) -> None:
    log = tmp_path / "bad_unit.csv"
    text = USROP.read_text().replace("Weight on Bit kkgf", "Weight on Bit furlongs", 1)
    log.write_text(text)
    res = run_cli(
        "import",
        "--surveys",
        str(XML),
        "--log",
        str(log),
        "--log-map",
        str(VOLVE_MAP),
        "--out",
        str(tmp_path / "o.mcap"),
    )
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "bad_unit.csv" in res.stderr and "furlongs" in res.stderr and not (tmp_path / "o.mcap").exists()


def test_missing_column_names_file_field_and_what_is_there(tmp_path: Path) -> None:
    log = tmp_path / "no_wob.csv"
    log.write_text(USROP.read_text().replace("Weight on Bit kkgf", "Hookload kkgf", 1))
    lmap = load_log_map(VOLVE_MAP)
    with pytest.raises(InvalidInputError, match=r"no_wob.csv field 'wob'.*Weight on Bit kkgf.*Hookload kkgf"):
        map_log(read_log(log, lmap=lmap), lmap)


def test_log_map_refuses_duplicate_and_unknown_keys(tmp_path: Path) -> None:
    p = tmp_path / "m.yaml"
    p.write_text("fields:\n  md: DEPT\n  md: MD\n  wob: WOB\n")
    with pytest.raises(ConfigError, match=r"md.*duplicate key"):
        load_log_map(p)
    p.write_text("fields: {md: DEPT, wob: WOB}\nsensor_to_bit: 15\n")
    with pytest.raises(ConfigError, match="sensor_to_bit"):
        load_log_map(p)
    p.write_text("fields: {md: DEPT, wob: {column: WOB, unit: parsec}}\n")
    with pytest.raises(InvalidInputError, match="parsec"):
        load_log_map(p)


def test_cli_steer_ratio_uses_the_params_force_limit(tmp_path: Path) -> None:
    log = tmp_path / "ratio.csv"
    log.write_text("MD [m],WOB [kN],ROP [m/h],RSS [%]\n500,100,20,50\n500.5,110,20,-25\n")
    lmap = tmp_path / "m.yaml"
    lmap.write_text("header_units: brackets\nfields: {md: MD, wob: WOB, rop: ROP, steer_ratio: RSS}\n")
    base = ["import", "--surveys", str(XML), "--log", str(log), "--log-map", str(lmap)]
    res = run_cli(*base, "--out", str(tmp_path / "a.mcap"))
    assert res.returncode == 2 and "actuator.force_max_n" in res.stderr and "Traceback" not in res.stderr
    params = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
    res = run_cli(*base, "--params", str(params), "--out", str(tmp_path / "b.mcap"))
    assert res.returncode == 0, res.stderr
    forces = [m.decode().force_n for m in read_all(tmp_path / "b.mcap")[0] if m.topic == "/rss_command"]
    from bha_advisor.params.table import build_from_params, params_from_yaml

    f_max = build_from_params(params_from_yaml(params))[0].force_max_n
    assert forces == [pytest.approx(0.5 * f_max), pytest.approx(-0.25 * f_max)]


def test_cli_malformed_map_is_exit_2(tmp_path: Path) -> None:
    lmap = tmp_path / "m.yaml"
    lmap.write_text("fields: {md: MD, wob: WOB}\nsteer_period_s: -5\n")
    res = run_cli(
        "import",
        "--surveys",
        str(XML),
        "--log",
        str(USROP),
        "--log-map",
        str(lmap),
        "--out",
        str(tmp_path / "o.mcap"),
    )
    assert res.returncode == 2 and "steer_period_s" in res.stderr and "Traceback" not in res.stderr


def test_cli_named_formats_override_detection(tmp_path: Path) -> None:
    """--log-format las on a CSV is read as LAS (and refused clearly); --surveys-format csv on
    the WITSML file is read as CSV (no md column)."""
    base = ["import", "--log-map", str(VOLVE_MAP), "--out", str(tmp_path / "o.mcap")]
    res = run_cli(*base, "--surveys", str(XML), "--log", str(USROP), "--log-format", "las")
    assert res.returncode == 2 and "USROP_A_0_F-9A_depth_md_wob_rop.csv LAS" in res.stderr
    res = run_cli(*base, "--surveys", str(XML), "--surveys-format", "csv", "--log", str(USROP))
    assert res.returncode == 2 and "F-9A_trajectory_witsml141.xml column 'md'" in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "o.mcap").exists()
