"""Property tests (hypothesis) of every importer parser: garbage and truncations raise only the
project's InvalidInputError (or parse), and written files read back to what was written."""

from __future__ import annotations

import io
import math
import tempfile
from collections.abc import Callable
from pathlib import Path

import lasio
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bha_advisor.bag.bags import read_all
from bha_advisor.errors import InvalidInputError
from bha_advisor.importers.common import decode_text
from bha_advisor.importers.csv_log import parse_csv_log
from bha_advisor.importers.importer import import_well
from bha_advisor.importers.las import parse_las
from bha_advisor.importers.mapping import DEFAULT_MAP, LogMap, load_log_map, map_log
from bha_advisor.importers.surveys_csv import parse_surveys_csv
from bha_advisor.importers.unit_table import ANGLE, FORCE, LENGTH, UNITS, factor_to_si
from bha_advisor.importers.witsml import parse_log, parse_trajectory

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data" / "volve"
XML_TEXT = (DATA / "F-9A_trajectory_witsml141.xml").read_text()
SURVEY_TEXT = (DATA / "F-9A_trajectory.csv").read_text()
USROP_HEAD = "".join(
    (DATA / "USROP_A_0_F-9A_depth_md_wob_rop.csv").read_text().splitlines(keepends=True)[:200]
)
VOLVE_MAP = load_log_map(REPO / "bags" / "volve_usrop_map.yaml")
LAS_TEXT = """~Version
 VERS. 2.0 : LAS 2.0
 WRAP. NO :
~Well
 NULL. -999.25 :
~Curve
 DEPT.M : depth
 WOB.KN : weight on bit
 ROP.M/H : rate of penetration
~A
100.0 120.0 30.0
100.5 125.0 31.0
101.0 -999.25 32.0
"""
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def only_project_errors(fn: Callable[..., object], *args: object) -> None:
    try:
        fn(*args)
    except InvalidInputError:
        pass


def survey_pipeline(data: bytes) -> None:
    text = decode_text(data, "f", "survey file")
    if text.lstrip().startswith("<"):
        parse_trajectory(text, "f")
    else:
        parse_surveys_csv(text, "f")


def log_pipeline(data: bytes, lmap: LogMap = DEFAULT_MAP) -> None:
    text = decode_text(data, "f", "drilling log")
    if text.lstrip().startswith("<"):
        table = parse_log(text, "f")
    elif text.lstrip().startswith("~"):
        table = parse_las(text, "f")
    else:
        table = parse_csv_log(text, "f", lmap.delimiter, lmap.null_values)
    map_log(table, lmap)


@FAST
@given(st.binary(max_size=2000))
def test_random_bytes_raise_only_project_errors(data: bytes) -> None:
    only_project_errors(survey_pipeline, data)
    only_project_errors(log_pipeline, data)
    only_project_errors(log_pipeline, b"<" + data)
    only_project_errors(log_pipeline, b"~V" + data)


@FAST
@given(
    st.text(alphabet=st.sampled_from(list('~VERSWAPNULLCurveADPTOBM.:- 0123456789\n#<>/="&;')), max_size=600)
)
def test_random_structured_text_raises_only_project_errors(text: str) -> None:
    data = text.encode()
    only_project_errors(survey_pipeline, data)
    only_project_errors(log_pipeline, data)


@FAST
@given(st.data())
def test_truncated_and_mutated_real_files_raise_only_project_errors(data: st.DataObject) -> None:
    for text, pipe in ((XML_TEXT, survey_pipeline), (SURVEY_TEXT, survey_pipeline), (LAS_TEXT, log_pipeline)):
        raw = text.encode()
        cut = data.draw(st.integers(0, len(raw)))
        only_project_errors(pipe, raw[:cut])
        pos = data.draw(st.integers(0, max(len(raw) - 1, 0)))
        junk = data.draw(st.binary(min_size=1, max_size=8))
        only_project_errors(pipe, raw[:pos] + junk + raw[pos + len(junk) :])
    raw = USROP_HEAD.encode()
    cut = data.draw(st.integers(0, len(raw)))
    only_project_errors(log_pipeline, raw[:cut], VOLVE_MAP)


stations_st = st.lists(
    st.tuples(st.floats(0.0, 9000.0), st.floats(0.0, math.pi), st.floats(0.0, 6.28)),
    min_size=1,
    max_size=30,
    unique_by=lambda t: round(t[0], 6),  # depths 1 um apart: distinct in any length unit (5e-324 m is 0 km)
)
# units as written in a "name [unit]" header (a unit with brackets of its own cannot be)
LENGTH_UNITS = sorted(u for u in UNITS[LENGTH] if "[" not in u)
ANGLE_UNITS = sorted(u for u in UNITS[ANGLE] if "[" not in u)


@FAST
@given(stations_st, st.sampled_from(LENGTH_UNITS), st.sampled_from(ANGLE_UNITS))
def test_survey_csv_round_trip(stations: list[tuple[float, float, float]], lu: str, au: str) -> None:
    fl, fa = factor_to_si(lu, LENGTH, "t"), factor_to_si(au, ANGLE, "t")
    text = f"md [{lu}],inc [{au}],azi [{au}]\n" + "".join(
        f"{md / fl!r},{inc / fa!r},{azi / fa!r}\n" for md, inc, azi in stations
    )
    got = parse_surveys_csv(text, "t.csv").stations
    want = sorted(stations)
    assert len(got) == len(want)
    for g, (md, inc, azi) in zip(got, want, strict=True):
        assert math.isclose(g.md_m, md, rel_tol=1e-12, abs_tol=1e-12)
        assert math.isclose(g.inclination_rad, min(inc, math.pi), rel_tol=1e-12, abs_tol=1e-12)
        assert math.isclose(g.azimuth_rad, azi % (2 * math.pi), rel_tol=1e-12, abs_tol=1e-12)


@FAST
@given(stations_st, st.sampled_from(LENGTH_UNITS), st.sampled_from(ANGLE_UNITS))
def test_witsml_trajectory_round_trip(stations: list[tuple[float, float, float]], lu: str, au: str) -> None:
    fl, fa = factor_to_si(lu, LENGTH, "t"), factor_to_si(au, ANGLE, "t")
    body = "".join(
        f'<trajectoryStation uid="s{k}"><md uom="{lu}">{md / fl!r}</md><incl uom="{au}">{inc / fa!r}'
        f'</incl><azi uom="{au}">{azi / fa!r}</azi></trajectoryStation>'
        for k, (md, inc, azi) in enumerate(stations)
    )
    text = (
        '<trajectorys xmlns="http://www.witsml.org/schemas/1series" version="1.4.1.1"><trajectory>'
        f"<aziRef>grid north</aziRef>{body}</trajectory></trajectorys>"
    )
    got = parse_trajectory(text.replace("&", "&amp;"), "t.xml")
    assert got.azimuth_reference == "grid north"
    for g, (md, inc, _) in zip(got.stations, sorted(stations), strict=True):
        assert math.isclose(g.md_m, md, rel_tol=1e-12, abs_tol=1e-12)
        assert math.isclose(g.inclination_rad, min(inc, math.pi), rel_tol=1e-12, abs_tol=1e-12)


rows_st = st.lists(
    st.tuples(st.floats(0.0, 1e4), st.one_of(st.none(), st.floats(-1e6, 1e6)), st.floats(0.1, 500.0)),
    min_size=1,
    max_size=40,
)
FORCE_UNITS = sorted(u for u in UNITS[FORCE] if "[" not in u)


@FAST
@given(rows_st, st.sampled_from(FORCE_UNITS))
def test_csv_and_witsml_log_round_trip(rows: list[tuple[float, float | None, float]], fu: str) -> None:
    if all(w is None for _, w, _ in rows):
        rows = [(rows[0][0], 1.0, rows[0][2]), *rows[1:]]
    ff = factor_to_si(fu, FORCE, "t")
    cells = [[repr(md), "" if w is None else repr(w / ff), repr(r)] for md, w, r in rows]
    csv_text = f"MD [m],WOB [{fu}],ROP [m/h]\n" + "".join(",".join(c) + "\n" for c in cells)
    lmap = LogMap(
        "t",
        {"md": DEFAULT_MAP.fields["md"], "wob": DEFAULT_MAP.fields["wob"], "rop": DEFAULT_MAP.fields["rop"]},
        header_units="brackets",
    )
    xml = (
        '<logs version="1.4.1.1"><log><indexType>measured depth</indexType><indexCurve>MD</indexCurve>'
        f"<logData><mnemonicList>MD,WOB,ROP</mnemonicList><unitList>m,{fu},m/h</unitList>"
        + "".join(f"<data>{','.join(c)}</data>" for c in cells)
        + "</logData></log></logs>"
    )
    want_w = np.array([math.nan if w is None else w for _, w, _ in rows])
    for table, m in (
        (parse_csv_log(csv_text, "t.csv", null_values=lmap.null_values), lmap),
        (parse_log(xml, "t.xml"), DEFAULT_MAP),
    ):
        ch = map_log(table, m)
        np.testing.assert_allclose(ch.md_m, [r[0] for r in rows], rtol=1e-15)
        np.testing.assert_allclose(ch.wob_n, want_w, rtol=1e-12, atol=1e-9)
        assert ch.rop_m_per_s is not None
        np.testing.assert_allclose(ch.rop_m_per_s * 3600.0, [r[2] for r in rows], rtol=1e-12)


@FAST
@given(st.lists(st.tuples(st.floats(0.0, 1e4), st.floats(-1e5, 1e5)), min_size=1, max_size=40))
def test_las_round_trip_through_lasio(rows: list[tuple[float, float]]) -> None:
    las = lasio.LASFile()
    las.append_curve("DEPT", np.array([r[0] for r in rows]), unit="ft")
    las.append_curve("WOB", np.array([r[1] for r in rows]), unit="klbf")
    buf = io.StringIO()
    las.write(buf, version=2.0, fmt="%.17g")
    table = parse_las(buf.getvalue(), "t.las")
    assert table.index_kind == "depth" and table.rows == len(rows)
    dept, wob = table.columns["DEPT"], table.columns["WOB"]
    assert dept.numbers is not None and wob.numbers is not None
    np.testing.assert_allclose(
        dept.numbers * factor_to_si(dept.unit or "", LENGTH, "t"), [r[0] * 0.3048 for r in rows], rtol=1e-15
    )
    np.testing.assert_allclose(
        wob.numbers * factor_to_si(wob.unit or "", FORCE, "t"),
        [r[1] * 4448.2216152605 for r in rows],
        rtol=1e-12,
    )


@given(st.sampled_from([(d, u) for d, t in UNITS.items() for u in t]), st.sampled_from(sorted(UNITS)))
def test_every_unit_is_found_in_any_case_and_refused_for_another_dimension(
    du: tuple[str, str], other: str
) -> None:
    dim, unit = du
    f = factor_to_si(f"  {unit.upper()} ", dim, "t")
    assert f > 0 and math.isfinite(f) and f == factor_to_si(unit, dim, "t")
    if other != dim and unit not in UNITS[other]:
        with pytest.raises(InvalidInputError, match=f"is a {dim} unit"):
            factor_to_si(unit, other, "t")


extreme = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e4, 1e5), st.just(math.nan))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.tuples(extreme, extreme, extreme, extreme), min_size=1, max_size=25),
    st.booleans(),
    st.booleans(),
)
def test_any_numeric_log_imports_or_raises_a_project_error(
    rows: list[tuple[float, float, float, float]], time_indexed: bool, sort_rows: bool
) -> None:
    """Whole pipeline (map, time base, samples, bag): NaN, inf, huge and disordered values give a
    bag with ordered stamps and non-negative WOB, or an InvalidInputError; never anything else."""
    head = "TIME [s],MD [m],WOB [kN],ROP [m/h]\n" if time_indexed else "MD [m],WOB [kN],ROP [m/h],X [m]\n"
    body = "".join(",".join(repr(v) for v in r) + "\n" for r in rows)
    fields = "{time: TIME, md: MD, wob: WOB}" if time_indexed else "{md: MD, wob: WOB, rop: ROP}"
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "log.csv").write_text(head + body)
        (d / "map.yaml").write_text(
            f"header_units: brackets\nsort_rows: {str(sort_rows).lower()}\n"
            f"steer_period_s: 1000000.0\nfields: {fields}\n"
        )
        try:
            rep = import_well(
                DATA / "F-9A_trajectory.csv", d / "log.csv", d / "o.mcap", log_map=d / "map.yaml"
            )
        except InvalidInputError:
            assert not (d / "o.mcap").exists()
            return
        msgs, info = read_all(d / "o.mcap")
        assert info.complete
        stamps = [m.log_time_ns for m in msgs]
        assert stamps == sorted(stamps)
        wob = [m.decode().wob_n for m in msgs if m.topic == "/wob"]
        assert len(wob) == rep.wob_messages <= len(rows) and all(w >= 0 and math.isfinite(w) for w in wob)
