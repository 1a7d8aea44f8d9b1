"""MWD continuous inclination: the message and topic, its import from real-time logs, the bags, replay.

The real files are the Volve F-9 A real-time WITSML depth logs (reduced to five curves in
tests/data/volve, cells unchanged); the checks of the readings are tested against counts
made independently from the file, against the gyro survey, and by property.
"""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from bha_advisor.bag.bags import BagWriter, decode, read_all, schema_text
from bha_advisor.errors import ConfigError
from bha_advisor.importers import continuous as cont
from bha_advisor.importers.importer import import_well, read_surveys
from bha_advisor.importers.mapping import load_log_map, parse_log_map
from bha_advisor.jobs.replay import replay
from bha_advisor.msgs.cdr import compile_encoder
from bha_advisor.msgs.messages import CONTINUOUS_TYPE, INPUT_TOPICS, continuous_from_msg, sample_to_dict
from bha_advisor.msgs.qos import offered_qos, sensor_input
from bha_advisor.msgs.typehash import rihs01
from bha_advisor.params.table import params_from_yaml
from bha_advisor.twin.samples_continuous import ContinuousInclinationSample
from bha_advisor.units import RAD_PER_DEG

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data" / "volve"
BAGS = REPO / "bags"
MSG = REPO / "msg_defs" / "bha_advisor_msgs" / "msg" / "ContinuousInclination.msg"
TRAJECTORY = DATA / "F-9A_trajectory_witsml141.xml"
RT_MAP = BAGS / "volve_f9a_rt_map.yaml"
CLI = Path(sys.executable).with_name("bha-advisor")
TOPIC = INPUT_TOPICS[CONTINUOUS_TYPE]
SECTIONS = {  # bag: (reduced real-time log, md from, md to), as tools/make_bags.py builds them
    "volve_f9a_12in_rt.mcap": ("F-9A_12.25in_depth_log_witsml141_rt_curves.xml", 491.0, 883.0),
    "volve_f9a_8in_rt.mcap": ("F-9A_8.5in_depth_log_witsml141_rt_curves.xml", 900.0, math.inf),
}
ORIGINALS = REPO.parent / "shared" / "data" / "real" / "volve-f9a-realtime"
FAST = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# -- the message ------------------------------------------------------------------------------

def test_schema_is_the_msg_text_and_cdr_equals_rclpy() -> None:
    from bha_advisor_msgs.msg import ContinuousInclination

    text = schema_text(CONTINUOUS_TYPE)
    own = text.split("=" * 80 + "\n")[0]
    assert own.rstrip("\n") == MSG.read_text().rstrip("\n")
    s = ContinuousInclinationSample(1_700_000_000_123_456_789, 1234.5, 0.9, math.nan)
    type_name, d = sample_to_dict(s)
    assert type_name == CONTINUOUS_TYPE
    ours = compile_encoder(CONTINUOUS_TYPE, text)(d)
    m = ContinuousInclination(md_m=1234.5, inclination_rad=0.9, azimuth_rad=math.nan)
    m.header.stamp.sec, m.header.stamp.nanosec = 1_700_000_000, 123_456_789
    theirs = serialize_message(m)  # Fast-CDR leaves the alignment padding uninitialized
    assert len(ours) == len(theirs)
    padding = [k for k, (a, b) in enumerate(zip(ours, theirs, strict=True)) if a != b]
    assert all(ours[k] == 0 and 16 <= k < 20 for k in padding)  # after the empty frame_id, before md_m
    assert repr(decode(CONTINUOUS_TYPE, ours)) == repr(decode(CONTINUOUS_TYPE, theirs))
    back = continuous_from_msg(m)
    assert (back.stamp_ns, back.md_m, back.inclination_rad) == (s.stamp_ns, 1234.5, 0.9)
    assert math.isnan(back.azimuth_rad) and back.stamp_problem == ""


def test_type_hash_equals_rosidl_and_rosbags() -> None:
    written = Path(sys.prefix) / "share" / "bha_advisor_msgs" / "msg" / "ContinuousInclination.json"
    hashes = {h["type_name"]: h["hash_string"] for h in json.loads(written.read_text())["type_hashes"]}
    ours = rihs01(CONTINUOUS_TYPE, schema_text(CONTINUOUS_TYPE))
    assert hashes[CONTINUOUS_TYPE] == ours
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(schema_text(CONTINUOUS_TYPE), CONTINUOUS_TYPE))
    assert store.hash_rihs01(CONTINUOUS_TYPE) == ours


def test_topic_is_a_volatile_sensor_input() -> None:
    q = offered_qos(CONTINUOUS_TYPE)
    assert q == sensor_input() and q.durability == "volatile" and q.reliability == "reliable"
    assert TOPIC == "/continuous_inclination"


# -- the checks of the readings ---------------------------------------------------------------

def _clean(md: list[float], inc_deg: list[float], azi_deg: list[float] | None = None,
           spacing: float = 0.1, spike_deg: float = 5.0) -> cont.ContinuousReadings:
    n = len(md)
    return cont.clean_continuous(np.array(md, dtype=float), np.arange(n, dtype=np.int64) * 10**9,
                                 np.array(inc_deg, dtype=float) * RAD_PER_DEG,
                                 None if azi_deg is None else np.array(azi_deg, dtype=float) * RAD_PER_DEG,
                                 sensor_to_bit_m=2.0, min_spacing_m=spacing,
                                 spike_rad=spike_deg * RAD_PER_DEG)


def test_a_30_degree_spike_nan_inf_and_out_of_range_are_named_and_left_out() -> None:
    md = [100.0 + k for k in range(12)]
    inc = [10.0, 10.1, 10.2, 40.3, 10.4, math.nan, math.inf, 200.0, -1.0, 10.9, 11.0, 11.1]
    azi = [90.0, 90.0, 90.0, 90.0, 90.0, 45.0, 90.0, 90.0, 90.0, 1e9, math.nan, 450.0]
    r = _clean(md, inc, azi)
    assert np.isfinite(r.inclination_rad).all() and np.isfinite(r.md_m).all()
    np.testing.assert_allclose(r.md_m, [98.0, 99.0, 100.0, 102.0, 107.0, 108.0, 109.0])  # 2 m behind
    np.testing.assert_allclose(r.inclination_rad / RAD_PER_DEG, [10.0, 10.1, 10.2, 10.4, 10.9, 11.0, 11.1])
    assert math.isnan(r.azimuth_rad[4]) and math.isnan(r.azimuth_rad[5])  # 1e9 deg; none given
    assert r.azimuth_rad[6] == pytest.approx(90.0 * RAD_PER_DEG)  # 450 deg wrapped
    assert r.skipped == {cont.R_INC_SPIKE: 1, cont.R_AZI_ONLY: 1, cont.R_INC_RANGE: 3, cont.R_AZI_RANGE: 1}


def test_a_1_khz_stream_keeps_one_reading_per_depth_bin_and_held_values_once() -> None:
    n = 100_000  # 100 s at 1 kHz while drilling 60 m/h: 1.67 m of hole
    md = 1000.0 + np.arange(n) * (60.0 / 3600.0 / 1000.0)
    inc = np.round(30.0 + np.arange(n) * 1e-5, 2)  # quantised to 0.01 deg: long runs of one value
    r = cont.clean_continuous(md, np.arange(n, dtype=np.int64) * 10**6, inc * RAD_PER_DEG, None,
                              sensor_to_bit_m=0.0, min_spacing_m=0.1, spike_rad=5.0 * RAD_PER_DEG)
    bins = np.floor(md / 0.1)
    assert len(r) + r.skipped.get(cont.R_REPEAT, 0) == len(np.unique(bins))
    assert r.skipped[cont.R_DENSE] == n - len(np.unique(bins))
    assert np.all(np.diff(r.md_m) > 0) and np.all(np.diff(r.inclination_rad) != 0)


finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=64)


@FAST
@given(st.lists(st.tuples(st.floats(-1e3, 1e5), finite_or_not, finite_or_not), max_size=60),
       st.floats(0.01, 10.0), st.floats(0.1, 90.0))
def test_readings_are_finite_in_range_and_every_left_out_one_is_counted(
        rows: list[tuple[float, float, float]], spacing: float, spike_deg: float) -> None:
    md = sorted(r[0] for r in rows)
    inc = [r[1] for r in rows]
    azi = [r[2] for r in rows]
    r = _clean(md, inc, azi, spacing, spike_deg)
    assert np.isfinite(r.md_m).all() and np.isfinite(r.inclination_rad).all()
    assert ((r.inclination_rad >= 0) & (r.inclination_rad <= math.pi)).all()
    a = r.azimuth_rad[~np.isnan(r.azimuth_rad)]
    assert ((a >= 0) & (a < 2 * math.pi)).all()
    assert np.all(np.diff(r.md_m) > 0) and len(np.unique(np.floor(r.md_m / spacing))) == len(r)
    left_out = sum(v for k, v in r.skipped.items() if "left out (NaN)" not in k)
    readings = sum(not math.isnan(x) or not math.isnan(y) for x, y in zip(inc, azi, strict=True))
    assert len(r) + left_out == readings


@FAST
@given(st.floats(5.0, 150.0), st.floats(0.1, 3.0), st.sampled_from([-1.0, 1.0]), st.integers(0, 40),
       st.floats(6.0, 60.0))
def test_a_smooth_hole_is_kept_whole_and_one_spike_in_it_is_found(
        start_deg: float, rate_deg_per_30m: float, sign: float, at: int, size_deg: float) -> None:
    """A steady build or drop (a changing value: an unchanged one is a held value) keeps every
    reading; a spike of 6-60 deg at any place is the one reading left out."""
    rate_deg_per_30m *= sign
    md = 500.0 + 0.5 * np.arange(41)
    inc = start_deg + rate_deg_per_30m * (md - 500.0) / 30.0
    assert len(_clean(list(md), list(inc))) == 41  # no false spike on a 3 deg/30 m build
    spiked = inc.copy()
    spiked[at] += size_deg if spiked[at] + size_deg <= 180.0 else -size_deg
    r = _clean(list(md), list(spiked))
    assert len(r) == 40 and r.skipped == {cont.R_INC_SPIKE: 1}
    assert (md[at] - 2.0) not in set(r.md_m.tolist())


@FAST
@given(st.sampled_from(["continuous_sensor_to_bit_m", "continuous_min_spacing_m", "continuous_spike_deg"]),
       st.one_of(finite_or_not, st.integers(-10**400, 10**400), st.text(max_size=4), st.booleans(),
                 st.none()))
def test_map_keys_of_the_continuous_readings_are_valid_or_refused_by_name(key: str, value: object) -> None:
    raw = {"fields": {"md": "DEPTH", "wob": "SWOB", "continuous_inclination": "INCL_CONT_RT"}, key: value}
    try:
        m = parse_log_map(raw, "m.yaml")
    except ConfigError as exc:
        assert key in str(exc)
        return
    assert 0.0 <= m.continuous_offset_m < math.inf and 0.0 < m.continuous_min_spacing_m < math.inf
    assert 0.0 < m.continuous_spike_rad <= math.pi


def test_an_azimuth_without_an_inclination_field_is_refused() -> None:
    with pytest.raises(ConfigError, match="continuous_azimuth"):
        parse_log_map({"fields": {"md": "DEPTH", "wob": "SWOB", "continuous_azimuth": "AZIM_CONT_RT"}},
                      "m.yaml")


# -- the real-time logs, the bundled bags -----------------------------------------------------

def _rows(path: Path) -> dict[str, np.ndarray]:
    """The curves of a WITSML log by mnemonic, parsed here with ElementTree (not the importer)."""
    root = ET.parse(path).getroot()
    ns = {"w": "http://www.witsml.org/schemas/1series"}
    names = root.find(".//w:mnemonicList", ns).text.split(",")  # type: ignore[union-attr]
    rows = [d.text.split(",") for d in root.iterfind(".//w:data", ns)]  # type: ignore[union-attr]
    return {n: np.array([float(r[k]) if r[k] else math.nan for r in rows]) for k, n in enumerate(names)}


@pytest.mark.parametrize("bag", sorted(SECTIONS))
def test_bundled_real_time_bags_are_the_import_and_every_reading_is_the_file_s(
        tmp_path: Path, bag: str) -> None:
    log, md_from, md_to = SECTIONS[bag]
    out = tmp_path / bag
    rep = import_well(TRAJECTORY, DATA / log, out, log_map=RT_MAP, md_from_m=md_from, md_to_m=md_to)
    assert out.read_bytes() == (BAGS / bag).read_bytes()
    original = ORIGINALS / log.replace("_rt_curves", "")
    if original.is_file():  # the reduced copy imports to the same bag as the original file
        full = tmp_path / "full.mcap"
        import_well(TRAJECTORY, original, full, log_map=RT_MAP, md_from_m=md_from, md_to_m=md_to)
        assert full.read_bytes() == out.read_bytes()
    msgs, _ = read_all(out)
    got = [m.decode() for m in msgs if m.topic == TOPIC]
    assert rep.continuous_messages == len(got) > 100
    c = _rows(DATA / log)
    sel = (c["DEPTH"] >= md_from) & (c["DEPTH"] < md_to)
    readings = int((sel & (np.isfinite(c["INCL_CONT_RT"]) | np.isfinite(c["AZIM_CONT_RT"]))).sum())
    left_out = sum(v for k, v in rep.skipped.items() if k.startswith("continuous:") and "(NaN)" not in k)
    assert readings == len(got) + left_out  # every reading is kept or counted under a reason
    lmap = load_log_map(RT_MAP)
    by_md = {round(float(d), 3): (i, a) for d, i, a in
             zip(c["DEPTH"], c["INCL_CONT_RT"], c["AZIM_CONT_RT"], strict=True)}
    for m in got:
        inc, azi = by_md[round(m.md_m + lmap.continuous_offset_m, 3)]
        assert m.inclination_rad == pytest.approx(inc * RAD_PER_DEG, rel=1e-15)
        assert math.isnan(m.azimuth_rad) or m.azimuth_rad == pytest.approx(azi * RAD_PER_DEG % (2 * math.pi))
    assert all(b.md_m > a.md_m for a, b in itertools.pairwise(got))
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got]
    assert stamps == sorted(stamps)


def test_the_12in_readings_follow_the_gyro_survey_2_4_m_behind_the_bit() -> None:
    """The sensor offset of the map, checked: against the survey interpolated at the reading's
    depth the median difference is within 0.3 deg and the RMS under 1.2 deg (1.0 measured)."""
    msgs, _ = read_all(BAGS / "volve_f9a_12in_rt.mcap")
    got = [m.decode() for m in msgs if m.topic == TOPIC]
    md = np.array([m.md_m for m in got])
    inc = np.array([m.inclination_rad for m in got])
    s = read_surveys(TRAJECTORY).stations
    survey_inc = np.interp(md, [x.md_m for x in s], [x.inclination_rad for x in s])
    diff_deg = (inc - survey_inc) / RAD_PER_DEG
    assert abs(float(np.median(diff_deg))) < 0.3
    assert float(np.sqrt(np.mean(diff_deg**2))) < 1.2


@pytest.mark.parametrize("bag", sorted(SECTIONS))
def test_rosbags_reads_the_real_time_bags(bag: str) -> None:
    ours = [m.decode() for m in read_all(BAGS / bag)[0] if m.topic == TOPIC]
    with AnyReader([BAGS / bag]) as reader:
        conns = [c for c in reader.connections if c.topic == TOPIC]
        assert [c.msgtype for c in conns] == [CONTINUOUS_TYPE]
        theirs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
    assert [(m.md_m, m.inclination_rad) for m in theirs] == [(m.md_m, m.inclination_rad) for m in ours]


def test_replay_reads_a_bag_with_continuous_inclination_and_counts_it(tmp_path: Path) -> None:
    bag = BAGS / "volve_f9a_8in_rt.mcap"
    params = params_from_yaml(BAGS / "volve_f9a_8in_params.yaml")
    result = replay(bag, tmp_path / "out", params, progress=False)
    n = sum(m.topic == TOPIC for m in read_all(bag)[0])
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["messages"][TOPIC] == result.messages[TOPIC] == n > 0
    assert summary["skipped_messages"] == 0 and summary["warnings"] == []
    assert result.advisories > 0


# -- the command line on crafted input --------------------------------------------------------

def test_cli_import_of_a_bad_continuous_stream_names_the_reasons(tmp_path: Path) -> None:
    """A time-indexed CSV at 1 kHz with a 30 deg spike, NaN and out-of-range values: exit 0,
    the reasons counted in the report, and no NaN inclination in the bag."""
    lines = ["time,md,wob,inc,azi"]
    for k in range(5000):
        inc: object = 20.0 + k * 1e-4
        if 2500 <= k < 2560:  # 30 deg above the hole over more than one 0.1 m depth bin
            inc = 50.0
        elif k == 3000:
            inc = "nan"
        elif k == 3500:
            inc = 190.0
        azi = {4000: "1e9", 4100: "inf"}.get(k, "45.0")
        lines.append(f"{k * 0.001:.3f},{1000.0 + k * 0.002:.3f},100,{inc},{azi}")
    log = tmp_path / "log.csv"
    log.write_text("\n".join(lines) + "\n")
    lmap = tmp_path / "map.yaml"
    lmap.write_text("index: time\nstart_utc: '2020-01-01T00:00:00Z'\ncontinuous_sensor_to_bit_m: 10\n"
                    "fields:\n  time: {column: time, unit: s}\n  md: {column: md, unit: m}\n"
                    "  wob: {column: wob, unit: kN}\n  continuous_inclination: {column: inc, unit: deg}\n"
                    "  continuous_azimuth: {column: azi, unit: deg}\n")
    surveys = tmp_path / "surveys.csv"  # a hole at 20 deg: the readings agree with it
    surveys.write_text("md_m,inc_deg,azi_true_deg\n0,0,0\n500,20,45\n980,20,45\n")
    out = tmp_path / "o.mcap"
    res = subprocess.run([str(CLI), "import", "--surveys", str(surveys), "--log", str(log),
                          "--log-map", str(lmap), "--out", str(out)], capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    for reason in (cont.R_INC_RANGE, cont.R_DENSE, cont.R_AZI_RANGE, cont.R_AZI_ONLY, cont.R_INC_SPIKE):
        assert reason in res.stdout
    assert "1 continuous_azimuth: infinite value" in res.stdout  # named where the column is read
    got = [m.decode() for m in read_all(out)[0] if m.topic == TOPIC]
    assert got and all(math.isfinite(m.inclination_rad) and m.inclination_rad < 0.5 for m in got)
    assert len(got) <= 10 / 0.1 + 1  # 10 m of hole, one reading per 0.1 m
    rows_md = {round(1000.0 + k * 0.002, 3) for k in range(5000)}
    assert all(round(m.md_m + 10.0, 3) in rows_md for m in got)  # the row's md, 10 m behind the bit


def test_writer_and_reader_round_trip_a_continuous_sample(tmp_path: Path) -> None:
    s = ContinuousInclinationSample(5 * 10**9, 812.25, 0.61, 3.3)
    with BagWriter(tmp_path / "c.mcap") as w:
        type_name, d = sample_to_dict(s)
        w.write(INPUT_TOPICS[type_name], type_name, d, s.stamp_ns)
    (m,), rep = read_all(tmp_path / "c.mcap")
    assert rep.complete and m.topic == TOPIC and continuous_from_msg(m.decode()) == s


def test_rerun_draws_every_reading_on_the_inclination_track(tmp_path: Path) -> None:
    from test_rerun import column, read_rrd

    from bha_advisor.view import rerun_sink as rs

    bag = BAGS / "volve_f9a_12in_rt.mcap"
    replay(bag, tmp_path, params_from_yaml(BAGS / "volve_f9a_12in_params.yaml"), progress=False,
           rerun_path=tmp_path / "r.rrd")
    want = [m.decode() for m in read_all(bag)[0] if m.topic == TOPIC]
    chunks = read_rrd(tmp_path / "r.rrd")[rs.INC_CONTINUOUS]
    md_cm = column(chunks, rs.MD_TIMELINE)
    got = [v[0] for v in column(chunks, "Scalars:scalars")]  # type: ignore[index]
    assert md_cm == [round(m.md_m * 100) for m in want]
    assert got == pytest.approx([m.inclination_rad / RAD_PER_DEG for m in want], rel=1e-12)


def test_a_reading_is_judged_only_against_surveys_published_before_it() -> None:
    """Station at 1000 m (inc 30, azi 90 deg), published at 10 s; a second one (inc 60) at 100 s.
    With 5 deg + 10 deg/30 m: 20 m past the station the allowance is 11.67 deg."""
    deg = RAD_PER_DEG
    r = cont.ContinuousReadings(np.array([5, 20, 30, 40, 50], dtype=np.int64) * 10**9,
                                np.array([990.0, 1020.0, 1020.1, 1020.2, 1020.3]),
                                np.array([50.0, 41.0, 42.0, 30.5, 30.5]) * deg,
                                np.array([90.0, 90.0, 90.0, 90.0, 120.0]) * deg)
    survey = np.array([[1000.0, 30 * deg, 90 * deg], [1100.0, 60 * deg, 90 * deg]])
    out = cont.check_against_surveys(r, survey, np.array([10, 100], dtype=np.int64) * 10**9,
                                     gate_rad=5 * deg, max_dls_rad_per_m=10 * deg / 30.0)
    # 990 m: before any station, not judged; 41 deg is 11 from 30 (kept), 42 deg is 12 (left out);
    # azimuth 120 at 30.5 deg is a 15 deg dogleg: its azimuth is left out
    np.testing.assert_array_equal(out.md_m, [990.0, 1020.0, 1020.2, 1020.3])
    assert math.isnan(out.azimuth_rad[3]) and np.isfinite(out.azimuth_rad[:3]).all()
    assert out.skipped == {cont.R_INC_SURVEY: 1, cont.R_AZI_SURVEY: 1}


@FAST
@given(st.lists(st.tuples(st.floats(0.0, 1e4), st.floats(0.0, math.pi), st.floats(0.0, 2 * math.pi),
                          st.integers(0, 10**6)), min_size=1, max_size=8),
       st.lists(st.tuples(st.floats(0.0, math.pi), st.one_of(st.floats(0.0, 2 * math.pi), st.just(math.nan))),
                max_size=30))
def test_the_survey_check_only_removes_and_counts(stations: list[tuple[float, float, float, int]],
                                                  readings: list[tuple[float, float]]) -> None:
    n = len(readings)
    r = cont.ContinuousReadings(np.arange(n, dtype=np.int64) * 10**5, 500.0 + np.arange(n, dtype=float),
                                np.array([x[0] for x in readings], dtype=float).reshape(n),
                                np.array([x[1] for x in readings], dtype=float).reshape(n))
    survey = np.array([s[:3] for s in sorted(stations)], dtype=float)
    stamps = np.array([s[3] for s in sorted(stations)], dtype=np.int64)
    out = cont.check_against_surveys(r, survey, stamps, gate_rad=0.05, max_dls_rad_per_m=0.005)
    assert len(out) + out.skipped.get(cont.R_INC_SURVEY, 0) == n
    assert set(out.md_m.tolist()) <= set(r.md_m.tolist()) and np.isfinite(out.inclination_rad).all()
    had_none = int(np.isnan(r.azimuth_rad[np.isin(r.md_m, out.md_m)]).sum())
    assert int(np.isnan(out.azimuth_rad).sum()) == had_none + out.skipped.get(cont.R_AZI_SURVEY, 0)


def test_without_a_map_the_witsml_index_curve_is_the_md(tmp_path: Path) -> None:
    """The real-time logs also hold a sparse DEPT curve (209 of 10,000 rows in the 12 1/4 in):
    without a map, the declared index curve DEPTH is the md, so every row with WOB is kept."""
    log = DATA / SECTIONS["volve_f9a_12in_rt.mcap"][0]
    rep = import_well(TRAJECTORY, log, tmp_path / "d.mcap", md_to_m=883.0)
    c = _rows(log)
    assert rep.used["md"] == "DEPTH [m]" and rep.used["continuous_inclination"] == "INCL_CONT_RT [dega]"
    assert rep.wob_messages == int(np.isfinite(c["SWOB"]).sum()) > 3000
    assert rep.continuous_messages > 700


def test_a_las_log_with_a_continuous_inclination_curve_imports_it(tmp_path: Path) -> None:
    """The map's fields are generic: a LAS 2.0 log (ft, DEGA) gives the same readings."""
    rows = "\n".join(f"{3000.0 + k:.1f} 20.0 50.0 {30.0 + 0.05 * k:.2f} {100.0 + 0.02 * k:.2f}"
                     for k in range(60))
    las = tmp_path / "w.las"
    las.write_text("~Version\n VERS. 2.0 :\n WRAP. NO :\n~Well\n NULL. -999.25 :\n~Curve\n DEPT.F : depth\n"
                   " WOB.KLB : wob\n ROP.F/HR : rop\n INCL.DEGA : continuous inclination\n"
                   " AZIM.DEGA : continuous azimuth\n~A\n" + rows + "\n")
    lmap = tmp_path / "m.yaml"
    lmap.write_text("continuous_sensor_to_bit_m: 0\ncontinuous_max_dls_deg_per_30m: 180\n"
                    "fields:\n  md: DEPT\n  wob: WOB\n  rop: ROP\n  continuous_inclination: INCL\n"
                    "  continuous_azimuth: AZIM\n")
    rep = import_well(TRAJECTORY, las, tmp_path / "l.mcap", log_map=lmap)
    got = [m.decode() for m in read_all(tmp_path / "l.mcap")[0] if m.topic == TOPIC]
    assert rep.continuous_messages == len(got) == 60
    np.testing.assert_allclose([m.md_m for m in got], (3000.0 + np.arange(60)) * 0.3048, rtol=1e-12)
    np.testing.assert_allclose([m.inclination_rad / RAD_PER_DEG for m in got], 30.0 + 0.05 * np.arange(60),
                               atol=1e-9)
    np.testing.assert_allclose([m.azimuth_rad / RAD_PER_DEG for m in got], 100.0 + 0.02 * np.arange(60),
                               atol=1e-9)
