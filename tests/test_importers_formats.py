"""bha-advisor import: LAS 2.0 (lasio round trip, hand-written), WITSML logs, bad input, import -> replay."""

from __future__ import annotations

import csv
import math
from datetime import UTC, datetime
from pathlib import Path

import lasio
import numpy as np
import pytest

from bha_advisor.bag.bags import read_all
from bha_advisor.errors import InvalidInputError
from bha_advisor.importers.importer import import_well, read_log, read_surveys
from bha_advisor.importers.mapping import DEFAULT_MAP, map_log
from bha_advisor.io.atomic import OutputError
from bha_advisor.jobs.replay import replay
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.twin.simulate import START_STAMP_S, SimulationSpec, simulate
from bha_advisor.units import DEG_PER_RAD, M_PER_FT, N_PER_KN

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data" / "volve"
XML = DATA / "F-9A_trajectory_witsml141.xml"
SURVEY_CSV = DATA / "F-9A_trajectory.csv"
USROP = DATA / "USROP_A_0_F-9A_depth_md_wob_rop.csv"
VOLVE_MAP = REPO / "bags" / "volve_usrop_map.yaml"
PARAMS = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
KKGF_N = 9806.65
N_PER_LBF = 0.45359237 * 9.80665  # the definition of the pound-force (lb x standard gravity)
NS = 1_000_000_000


def usrop_rows(md_to: float = 883.0) -> list[tuple[float, float, float]]:
    with USROP.open(newline="") as fh:
        return [
            (
                float(r["Measured Depth m"]),
                float(r["Weight on Bit kkgf"]),
                float(r["Rate of Penetration m/h"]),
            )
            for r in csv.DictReader(fh)
            if float(r["Measured Depth m"]) < md_to
        ]


def wob_msgs(bag: Path) -> list[tuple[int, float, float]]:
    out = []
    for m in read_all(bag)[0]:
        if m.topic == "/wob":
            d = m.decode()
            out.append((m.log_time_ns, d.wob_n, d.bit_depth_m))
    return out


# ---------------------------------------------------------------- LAS 2.0


def test_las_written_by_lasio_reads_back_to_the_same_inputs(tmp_path: Path) -> None:
    rows = usrop_rows()
    las = lasio.LASFile()
    las.append_curve("DEPT", np.array([r[0] for r in rows]), unit="M", descr="measured depth")
    las.append_curve("WOB", np.array([r[1] for r in rows]), unit="kkgf", descr="weight on bit")
    las.append_curve("ROP", np.array([r[2] for r in rows]), unit="m/h", descr="rate of penetration")
    path = tmp_path / "f9a.las"
    with path.open("w") as fh:
        las.write(fh, version=2.0, fmt="%.12g")
    table = read_log(path)
    assert table.index_kind == "depth" and table.rows == len(rows)
    ch = map_log(table, DEFAULT_MAP)
    np.testing.assert_allclose(ch.wob_n, [r[1] * KKGF_N for r in rows], rtol=1e-11)
    # the bag equals the one from the CSV the LAS was made from (same map settings)
    a, b = tmp_path / "las.mcap", tmp_path / "csv.mcap"
    lmap = tmp_path / "las_map.yaml"
    lmap.write_text("start_utc: '2016-09-29T00:00:00Z'\nfields: {md: DEPT, wob: WOB, rop: ROP}\n")
    import_well(XML, path, a, log_map=lmap)
    import_well(XML, USROP, b, log_map=VOLVE_MAP, md_to_m=883.0)
    wa, wb = wob_msgs(a), wob_msgs(b)
    assert len(wa) == len(wb) == 7802
    for x, y in zip(wa, wb, strict=True):
        assert (
            abs(x[0] - y[0]) <= 1000
            and x[1] == pytest.approx(y[1], rel=1e-11)
            and x[2] == pytest.approx(y[2])
        )


HAND_LAS = """~VERSION INFORMATION
 VERS.                  2.0 :   CWLS LOG ASCII STANDARD - VERSION 2.0
 WRAP.                   NO :   ONE LINE PER DEPTH STEP
~WELL INFORMATION
 STRT.F              5000.0 :   START DEPTH
 STOP.F              5002.0 :   STOP DEPTH
 STEP.F                 1.0 :   STEP
 NULL.              -999.25 :   NULL VALUE
 WELL.       HAND WRITTEN 1 :   WELL
~CURVE INFORMATION
 DEPT.F                     :   1  MEASURED DEPTH
 SWOB.KLB                   :   2  SURFACE WEIGHT ON BIT
 ROPA.F/HR                  :   3  AVERAGE RATE OF PENETRATION
~PARAMETER INFORMATION
~A  DEPT     SWOB     ROPA
5000.0   25.0     100.0
5001.0   -999.25  100.0
5002.0   30.5     50.0
"""


def test_hand_written_las_converts_feet_klb_and_nulls(tmp_path: Path) -> None:
    path = tmp_path / "hand.las"
    path.write_text(HAND_LAS)
    ch = map_log(read_log(path), DEFAULT_MAP)
    assert ch.index == "depth" and ch.used["wob"] == "SWOB [KLB]"
    np.testing.assert_array_equal(ch.md_m, np.array([5000.0, 5001.0, 5002.0]) * M_PER_FT)
    assert ch.wob_n[0] == pytest.approx(25.0 * 1000 * N_PER_LBF, rel=1e-15) and math.isnan(ch.wob_n[1])
    assert ch.rop_m_per_s is not None and ch.rop_m_per_s[2] == pytest.approx(50.0 * M_PER_FT / 3600.0)
    out = tmp_path / "hand.mcap"
    rep = import_well(SURVEY_CSV, path, out)
    assert rep.wob_messages == 2 and rep.skipped["row without WOB"] == 1
    (t0, _, _), (t1, w1, d1) = wob_msgs(out)
    # each step uses the ROP of the row it ends at: 1 ft at 100 ft/h + 1 ft at 50 ft/h = 36 s + 72 s
    assert (t1 - t0) / NS == pytest.approx(108.0, abs=1e-6)
    assert w1 == pytest.approx(30.5 * 1000 * N_PER_LBF) and d1 == pytest.approx(5002.0 * M_PER_FT)


def test_las_with_an_unknown_unit_or_version_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "bad.las"
    path.write_text(HAND_LAS.replace("SWOB.KLB", "SWOB.STONE"))
    with pytest.raises(InvalidInputError, match=r"bad.las column 'SWOB' \(wob\) unit.*STONE"):
        map_log(read_log(path), DEFAULT_MAP)
    path.write_text(HAND_LAS.replace("VERS.                  2.0", "VERS.                  3.0"))
    with pytest.raises(InvalidInputError, match="VERS"):
        read_log(path)


# ---------------------------------------------------------------- WITSML log


def witsml_log(
    mnemonics: list[str],
    units: list[str],
    rows: list[list[str]],
    index_type: str,
    index_curve: str,
    null: str = "-999.25",
) -> str:
    infos = "".join(
        f'<logCurveInfo uid="{m}"><mnemonic>{m}</mnemonic><unit>{u}</unit>'
        f"<typeLogData>double</typeLogData></logCurveInfo>"
        for m, u in zip(mnemonics, units, strict=True)
    )
    data = "".join(f"<data>{','.join(r)}</data>" for r in rows)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>'
        '<logs xmlns="http://www.witsml.org/schemas/1series" version="1.4.1.1">'
        '<log uidWell="w1" uidWellbore="b1" uid="l1"><nameWell>W</nameWell><nameWellbore>B</nameWellbore>'
        f"<name>test log</name><indexType>{index_type}</indexType><direction>increasing</direction>"
        f"<indexCurve>{index_curve}</indexCurve><nullValue>{null}</nullValue>{infos}"
        f"<logData><mnemonicList>{','.join(mnemonics)}</mnemonicList><unitList>{','.join(units)}</unitList>"
        f"{data}</logData></log></logs>"
    )


def test_witsml_depth_log_made_from_the_volve_rows_gives_the_csv_bag(tmp_path: Path) -> None:
    rows = usrop_rows()
    text = witsml_log(
        ["DEPT", "SWOB", "ROPA"],
        ["m", "kN", "m/h"],
        [[repr(md), repr(w * KKGF_N / N_PER_KN), repr(r)] for md, w, r in rows],
        "measured depth",
        "DEPT",
    )
    path = tmp_path / "f9a_log.xml"
    path.write_text(text)
    lmap = tmp_path / "m.yaml"
    lmap.write_text("start_utc: '2016-09-29T00:00:00Z'\nfields: {md: DEPT, wob: SWOB, rop: ROPA}\n")
    a, b = tmp_path / "xml.mcap", tmp_path / "csv.mcap"
    import_well(XML, path, a, log_map=lmap, md_to_m=883.0)
    import_well(XML, USROP, b, log_map=VOLVE_MAP, md_to_m=883.0)
    ma, mb = read_all(a)[0], read_all(b)[0]
    assert [(m.topic, m.log_time_ns) for m in ma] == [(m.topic, m.log_time_ns) for m in mb]
    for x, y in zip(wob_msgs(a), wob_msgs(b), strict=True):
        assert x[1] == pytest.approx(y[1], rel=1e-12)


def test_witsml_time_log_keeps_its_stamps_and_skips_repeats(tmp_path: Path) -> None:
    rows = [
        ["2016-09-29T01:00:00.000Z", "500.0", "100.0", "", "10"],
        ["2016-09-29T01:00:10.000Z", "500.2", "-999.25", "", "20"],
        ["2016-09-29T01:00:10.000Z", "500.3", "105.0", "", "30"],  # same time: skipped
        ["2016-09-29T01:00:20.500+01:00", "500.4", "110.0", "", "-999.25"],
    ]  # earlier: skipped
    path = tmp_path / "t.xml"
    path.write_text(
        witsml_log(
            ["TIME", "BITDEP", "SWOB", "ROPA", "RSS_RATIO"],
            ["", "m", "kN", "m/h", "%"],
            rows,
            "date time",
            "TIME",
        )
    )
    with pytest.raises(InvalidInputError, match="params file"):
        import_well(XML, path, tmp_path / "no.mcap")
    out = tmp_path / "t.mcap"
    rep = import_well(XML, path, out, force_max_n=8000.0)
    assert rep.skipped["non-monotonic time (row not after the previous one)"] == 2
    assert rep.skipped["row without WOB"] == 1 and "the log's own time" in rep.time_base
    assert rep.skipped["rop: column 'ROPA' all missing, ignored"] == 4
    msgs = read_all(out)[0]
    t0 = int(datetime(2016, 9, 29, 1, tzinfo=UTC).timestamp()) * NS
    assert [(m.log_time_ns - t0, round(m.decode().wob_n)) for m in msgs if m.topic == "/wob"] == [
        (0, 100_000)
    ]
    steer = [(m.log_time_ns - t0, m.decode().force_n) for m in msgs if m.topic == "/rss_command"]
    assert steer == [(1, pytest.approx(800.0)), (10 * NS + 1, pytest.approx(1600.0))]


# ---------------------------------------------------------------- XML attacks

BOMB = (
    '<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol">'
    + "".join(f'<!ENTITY lol{k + 1} "{("&lol" + (str(k) if k else "") + ";") * 10}">' for k in range(9))
    + ']><trajectory><trajectoryStation><md uom="m">&lol9;</md></trajectoryStation></trajectory>'
)
EXTERNAL = (
    '<?xml version="1.0"?><!DOCTYPE t [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
    '<trajectory><trajectoryStation><md uom="m">&x;</md></trajectoryStation></trajectory>'
)


@pytest.mark.parametrize("text", [BOMB, EXTERNAL], ids=["billion-laughs", "external-entity"])
def test_xml_entity_attacks_are_refused(tmp_path: Path, text: str) -> None:
    path = tmp_path / "evil.xml"
    path.write_text(text)
    with pytest.raises(InvalidInputError, match=r"evil\.xml XML.*refused by defusedxml"):
        read_surveys(path)
    with pytest.raises(InvalidInputError, match="refused by defusedxml"):
        read_log(path)


# ---------------------------------------------------------------- bad input


def test_truncated_files(tmp_path: Path) -> None:
    text = USROP.read_text()
    cut = text.index("\n", len(text) // 2) + 12  # inside the first cells of a row
    log = tmp_path / "cut.csv"
    log.write_text(text[:cut])
    rep = import_well(XML, log, tmp_path / "a.mcap", log_map=VOLVE_MAP)
    assert rep.skipped == {"short row (truncated?)": 1}
    xml = tmp_path / "cut.xml"
    xml.write_text(XML.read_text()[:20000])
    with pytest.raises(InvalidInputError, match=r"cut.xml XML.*well-formed XML"):
        read_surveys(xml)


def test_binary_and_empty_files_are_refused(tmp_path: Path) -> None:
    b = tmp_path / "x.mcap"
    b.write_bytes((REPO / "bags" / "synthetic.mcap").read_bytes()[:4096])
    with pytest.raises(InvalidInputError, match=r"x.mcap content.*NUL byte.*binary file"):
        import_well(XML, b, tmp_path / "o.mcap")
    e = tmp_path / "e.csv"
    e.write_text("\n \n")
    with pytest.raises(InvalidInputError, match=r"e\.csv content = 'empty'"):
        read_surveys(e)
    assert not (tmp_path / "o.mcap").exists()


def test_non_monotonic_depth_is_a_counted_skip(tmp_path: Path) -> None:
    lines = USROP.read_text().splitlines(keepends=True)
    lines[101], lines[102] = lines[102], lines[101]  # one row shallower than the one before it
    log = tmp_path / "swap.csv"
    log.write_text("".join(lines))
    rep = import_well(XML, log, tmp_path / "a.mcap", log_map=VOLVE_MAP, md_to_m=883.0)
    assert rep.skipped == {"non-monotonic depth (row shallower than a previous one; see sort_rows)": 1}
    assert rep.wob_messages == 7801


def test_all_nan_column_is_an_error_naming_it(tmp_path: Path) -> None:
    rows = list(csv.reader(USROP.open(newline="")))
    for r in rows[1:]:
        r[2] = "nan"
    log = tmp_path / "nan.csv"
    with log.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    with pytest.raises(
        InvalidInputError, match=r"nan.csv column 'Weight on Bit kkgf' \(wob\) = 'all missing'"
    ):
        import_well(XML, log, tmp_path / "a.mcap", log_map=VOLVE_MAP)


def test_non_numeric_cell_names_row_and_column(tmp_path: Path) -> None:
    text = USROP.read_text().replace("0,491.033,5.8422697256", "0,491.033,5.84x", 1)
    log = tmp_path / "txt.csv"
    log.write_text(text)
    with pytest.raises(
        InvalidInputError, match=r"txt.csv row 1 column 'Weight on Bit kkgf' \(wob\) = '5.84x'"
    ):
        import_well(XML, log, tmp_path / "a.mcap", log_map=VOLVE_MAP)


def test_survey_csv_without_units_or_out_of_range_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "s.csv"
    p.write_text("md,inc,azi\n100,1,2\n")
    with pytest.raises(InvalidInputError, match=r"s.csv column 'md' unit"):
        read_surveys(p)
    p.write_text("MD,Inc,Azi\nft,deg,deg\n100,1,2\n200,2,370\n")
    s = read_surveys(p)
    assert s.stations[1].md_m == pytest.approx(200 * M_PER_FT) and s.stations[
        1
    ].azimuth_rad * DEG_PER_RAD == (pytest.approx(10.0))
    p.write_text("md [m];inc [deg];azi [deg]\n100;190;2\n")
    with pytest.raises(InvalidInputError, match="inclination_rad"):
        read_surveys(p)


# ---------------------------------------------------------------- import -> replay


def test_import_of_a_generated_las_log_replays_like_the_simulated_bag(tmp_path: Path) -> None:
    """The synthetic well's inputs written as a time-indexed LAS log and a survey CSV, imported
    and replayed, score against the survey build like the directly simulated bag."""
    params = params_from_yaml(PARAMS)
    model, _ = build_from_params(params)
    sim = simulate(model, SimulationSpec())
    wob = [s for s in sim.samples if isinstance(s, WobSample)]
    steer = {s.stamp_ns - 1_000_000: s.force_n for s in sim.samples if isinstance(s, SteeringSample)}
    surveys = [s for s in sim.samples if isinstance(s, SurveySample)]
    t0 = START_STAMP_S * NS
    las = lasio.LASFile()
    las.append_curve("TIME", np.array([(s.stamp_ns - t0) / NS for s in wob]), unit="s")
    las.append_curve("BITDEP", np.array([s.bit_depth_m for s in wob]), unit="m")
    las.append_curve("WOB", np.array([s.wob_n / N_PER_KN for s in wob]), unit="kN")
    las.append_curve("RSS_FORCE", np.array([steer[s.stamp_ns] / N_PER_KN for s in wob]), unit="kN")
    log = tmp_path / "synthetic.las"
    with log.open("w") as fh:
        las.write(fh, version=2.0, fmt="%.12g")
    srv = tmp_path / "synthetic_surveys.csv"
    srv.write_text(
        "md_m,inc_deg,azi_deg\n"
        + "".join(
            f"{s.md_m!r},{s.inclination_rad * DEG_PER_RAD!r},{s.azimuth_rad * DEG_PER_RAD!r}\n"
            for s in surveys
        )
    )
    lmap = tmp_path / "map.yaml"
    lmap.write_text(
        "start_utc: '2027-01-15T08:00:00Z'\nsensor_to_bit_m: 0\n"
        "fields: {time: TIME, md: BITDEP, wob: WOB, steer_force: RSS_FORCE}\n"
    )
    assert START_STAMP_S == 1_800_000_000  # = 2027-01-15T08:00:00Z
    bag = tmp_path / "imported.mcap"
    rep = import_well(srv, log, bag, log_map=lmap)
    assert rep.wob_messages == len(wob) and rep.survey_messages == len(surveys) and not rep.skipped
    assert rep.steering.startswith("from the log")
    got = replay(bag, tmp_path / "r_imp", params, progress=False).to_json()["scores"]
    want = replay(REPO / "bags" / "synthetic.mcap", tmp_path / "r_sim", params, progress=False).to_json()[
        "scores"
    ]
    for section in ("all", "force +", "neutral", "force -"):
        if section not in want:
            continue
        assert got[section]["intervals"] == want[section]["intervals"]
        for key in ("mean_measured_deg_per_30m", "mean_predicted_deg_per_30m", "mae_deg_per_30m"):
            assert got[section][key] == pytest.approx(want[section][key], abs=2e-3), (section, key)
    assert got["all"]["mae_deg_per_30m"] < 0.02  # against the survey-measured truth of the simulation


def test_sort_rows_merges_a_concatenated_depth_log(tmp_path: Path) -> None:
    """A file holding the deeper log first (like Volve's raw F-9 file): skipped rows are counted
    without sort_rows; with it the bag equals the import of the ordered file."""
    header, *rows = USROP.read_text().splitlines(keepends=True)
    half = len(rows) // 2
    log = tmp_path / "concatenated.csv"
    log.write_text(header + "".join(rows[half:] + rows[:half]))
    rep = import_well(XML, log, tmp_path / "a.mcap", log_map=VOLVE_MAP)
    assert rep.skipped == {"non-monotonic depth (row shallower than a previous one; see sort_rows)": half}
    lmap = tmp_path / "sorted.yaml"
    lmap.write_text(VOLVE_MAP.read_text() + "sort_rows: true\n")
    rep = import_well(XML, log, tmp_path / "b.mcap", log_map=lmap)
    assert rep.skipped == {"row out of depth order, sorted (sort_rows; not skipped)": half}
    import_well(XML, USROP, tmp_path / "c.mcap", log_map=VOLVE_MAP)
    assert (tmp_path / "b.mcap").read_bytes() == (tmp_path / "c.mcap").read_bytes()


def test_time_csv_with_steering_force_and_toolface(tmp_path: Path) -> None:
    log = tmp_path / "rig.csv"
    log.write_text(
        "Time;Bit Depth (ft);WOB (klbf);RSS force (kN);RSS TF (deg)\n"
        "2024-03-01T10:00:00;3000.0;20;2.5;90\n"
        "2024-03-01T10:00:05;3000.5;21;-1.0;180\n"
    )
    lmap = tmp_path / "rig.yaml"
    lmap.write_text(
        "delimiter: ';'\nheader_units: brackets\n"
        "fields: {time: Time, md: Bit Depth, wob: WOB, steer_force: RSS force, toolface: RSS TF}\n"
    )
    with pytest.raises(InvalidInputError, match="UTC offset"):
        import_well(SURVEY_CSV, log, tmp_path / "a.mcap", log_map=lmap)
    lmap.write_text(lmap.read_text() + "time_assume_utc: true\n")
    out = tmp_path / "a.mcap"
    rep = import_well(SURVEY_CSV, log, out, log_map=lmap)
    assert rep.steering == "from the log (RSS force (kN) [kN])" and rep.wob_messages == 2
    t0 = int(datetime(2024, 3, 1, 10, tzinfo=UTC).timestamp()) * NS
    steer = [(m.log_time_ns - t0, m.decode()) for m in read_all(out)[0] if m.topic == "/rss_command"]
    assert [(t, d.force_n, d.toolface_rad * DEG_PER_RAD) for t, d in steer] == [
        (1, pytest.approx(2500.0), pytest.approx(90.0)),
        (5 * NS + 1, pytest.approx(-1000.0), pytest.approx(180.0)),
    ]
    (_, w0, d0), _ = wob_msgs(out)
    assert w0 == pytest.approx(20 * 1000 * N_PER_LBF) and d0 == pytest.approx(3000.0 * M_PER_FT)


def test_a_time_base_of_years_is_refused_not_written(tmp_path: Path) -> None:
    """7 km at the 1 m/h ROP floor is 2.9 years: 5 million zero steering messages are refused."""
    log = tmp_path / "slow.csv"
    log.write_text("MD [m],WOB [kN],ROP [m/h]\n0,100,\n7000,100,0.5\n")
    lmap = tmp_path / "m.yaml"
    lmap.write_text("header_units: brackets\nfields: {md: MD, wob: WOB, rop: ROP}\n")
    with pytest.raises(InvalidInputError, match=r"steer_period_s.*the time base spans 7000 h"):
        import_well(XML, log, tmp_path / "o.mcap", log_map=lmap)
    assert not (tmp_path / "o.mcap").exists()


def test_out_folder_or_unwritable_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match="is a directory"):
        import_well(XML, USROP, tmp_path, log_map=VOLVE_MAP)
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="cannot"):
        import_well(XML, USROP, tmp_path / "file" / "o.mcap", log_map=VOLVE_MAP)
