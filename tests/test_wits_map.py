"""The WITS mapping file and the frame <-> sample conversion (units, steering ratio, surveys)."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.errors import ConfigError
from bha_advisor.rig.wits import NS_PER_S, WitsFrame, WitsItem, parse_all, serialize
from bha_advisor.rig.wits_map import DEFAULT_MAP_FILE, FIELDS, WitsDecoder, encode_sample, load_map, parse_map
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.twin.limits import steering_problem, survey_problem, wob_problem

FORCE_MAX_N = 7500.0
T0_NS = 1_765_000_000 * NS_PER_S  # December 2025


def test_default_map_loads_with_the_spec_codes_and_marked_custom_codes() -> None:
    m = load_map()
    assert m.code_of("wob") == "0116" and m.channels["0116"].unit == "KDN"
    assert m.code_of("bit_depth") == "0108" and m.code_of("survey_md") == "0708"
    assert m.code_of("inclination") == "0713" and m.code_of("azimuth") == "0715"
    assert m.code_of("steering_ratio") == "8010"
    text = DEFAULT_MAP_FILE.read_text(encoding="utf-8")
    assert "CUSTOM CODES" in text and "CHANGE THESE" in text


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "map.yaml"
    p.write_text(text, encoding="utf-8")
    return p


@pytest.mark.parametrize("text,key,words", [
    ('codes:\n  "0116": {field: wob, unit: KDN}\n  "0116": {field: wob, unit: KLB}\n', "0116",
     "duplicate key"),
    ('codes:\n  "0116": {field: wob, unit: TONNES}\n', "codes.0116.unit", "unknown unit for wob"),
    ('codes:\n  "0713": {field: inclination, unit: GRAD}\n', "codes.0713.unit", "DEG, RAD"),
    ('codes:\n  "0116": {field: weight, unit: KDN}\n', "codes.0116.field", "unknown field"),
    ('codes:\n  0116: {field: wob, unit: KDN}\n', "codes.78", "quoted"),  # YAML 1.1 octal
    ('codes:\n  "0116": {field: wob, unit: KDN, scale: 0}\n', "codes.0116.scale", "non-zero"),
    ('codes:\n  "0116": {field: wob, unit: KDN}\n  "0117": {field: wob, unit: KDN}\n', "codes.0117.field",
     "already mapped"),
    ('codes:\n  "0107": {field: date, unit: YYMMDD}\n', "codes.0107", "item 05"),
    ('codes:\n  "0105": {field: wob, unit: KDN}\n', "codes.0105.field",
     "item 05 of every record is its date"),
    ('codes:\n  "0706": {field: inclination, unit: DEG}\n', "codes.0706.field", "is its time"),
    ('codes:\n  "8010": {field: steering_ratio, unit: PCT}\n  "8012": {field: steering_force, unit: KN}\n',
     "codes", "not both"),
    ("- just\n- a list\n", "<document>", "one key 'codes'"),
    ("codes: [\n", "line 2, column 1", "not valid YAML"),
])
def test_bad_maps_are_refused_by_name(tmp_path: Path, text: str, key: str, words: str) -> None:
    with pytest.raises(ConfigError) as ei:
        load_map(_write(tmp_path, text))
    assert ei.value.key == key and words in str(ei.value)


def test_unreadable_map_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot be read"):
        load_map(tmp_path / "missing.yaml")
    bin_file = tmp_path / "bin.yaml"
    bin_file.write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ConfigError):
        load_map(bin_file)


def _frame(*items: tuple[str, float | None], stamp_ns: int = T0_NS) -> WitsFrame:
    return WitsFrame(tuple(WitsItem(c, v) for c, v in items), stamp_ns, True)


def test_units_convert_to_si() -> None:
    dec = WitsDecoder(load_map(), FORCE_MAX_N)
    (w,) = dec.decode(_frame(("0108", 3650.4), ("0116", 12.5)))
    assert w == WobSample(T0_NS, 125_000.0, 3650.4)  # 12.5 kDN = 125 kN
    (s,) = dec.decode(_frame(("8010", 40.0), ("8011", 90.0)))
    assert isinstance(s, SteeringSample)
    assert s.force_n == pytest.approx(0.4 * FORCE_MAX_N, rel=1e-15)
    assert s.toolface_rad == pytest.approx(math.pi / 2, rel=1e-15)
    imperial = parse_map({"codes": {"0116": {"field": "wob", "unit": "klb"},
                                    "0108": {"field": "bit_depth", "unit": "F"},
                                    "8010": {"field": "steering_force", "unit": "KN", "scale": 0.5}}})
    dec2 = WitsDecoder(imperial, FORCE_MAX_N)
    (w2,) = dec2.decode(_frame(("0116", 10.0), ("0108", 1000.0)))
    assert w2.wob_n == pytest.approx(44_482.216152605, rel=1e-12)
    assert w2.bit_depth_m == pytest.approx(304.8, rel=1e-15)
    (s2,) = dec2.decode(_frame(("8010", 4.0)))
    assert isinstance(s2, SteeringSample) and s2.force_n == pytest.approx(2000.0)
    assert math.isnan(s2.toolface_rad)


def test_nulls_give_no_sample_and_are_counted() -> None:
    dec = WitsDecoder(load_map(), FORCE_MAX_N)
    assert dec.decode(_frame(("0108", 100.0), ("0116", None))) == []
    assert dec.decode(_frame(("8010", None))) == []
    (w,) = dec.decode(_frame(("0108", None), ("0116", 10.0)))
    assert isinstance(w, WobSample) and math.isnan(w.bit_depth_m)
    assert dec.stats.missing == {"wob": 1, "steering": 1}


def test_surveys_are_event_driven_on_a_new_depth() -> None:
    dec = WitsDecoder(load_map(), FORCE_MAX_N)
    f1 = _frame(("0708", 1000.0), ("0713", 30.0), ("0715", 45.0))
    (s,) = dec.decode(f1)
    assert s == SurveySample(T0_NS, 1000.0, math.radians(30.0), math.radians(45.0))
    assert dec.decode(f1) == []  # the same survey repeated
    assert dec.decode(_frame(("0708", 1030.0), ("0713", None), ("0715", 45.0))) == []  # incomplete
    (s2,) = dec.decode(_frame(("0708", 1030.0), ("0713", 31.0), ("0715", 45.0)))
    assert isinstance(s2, SurveySample) and s2.md_m == 1030.0
    assert dec.stats.survey == 2 and dec.stats.survey_repeats == 1 and dec.stats.missing == {"survey": 1}


def test_bad_force_max_is_refused() -> None:
    with pytest.raises(ConfigError, match="force_max_n"):
        WitsDecoder(load_map(), 0.0)


finite = st.floats(-1e6, 1e6, allow_nan=False)
stamps = st.integers(T0_NS, T0_NS + 10**9 * NS_PER_S)
samples = st.one_of(
    st.builds(WobSample, stamps, st.floats(0, 1e6), st.one_of(st.just(math.nan), st.floats(0, 1e4))),
    st.builds(SteeringSample, stamps, st.floats(-FORCE_MAX_N, FORCE_MAX_N),
              st.one_of(st.just(math.nan), st.floats(-math.pi, math.pi))),
    st.builds(SurveySample, stamps, st.floats(0, 1e4), st.floats(0, math.pi), st.floats(0, 2 * math.pi)),
)


def _close(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 1e-12 * max(1.0, abs(b))


@settings(deadline=None)  # the machine is shared: no per-example time limit
@given(samples)
def test_sample_to_wire_to_sample_round_trips(s: WobSample | SteeringSample | SurveySample) -> None:
    m = load_map()
    wire = serialize(encode_sample(s, m, FORCE_MAX_N))
    (f,) = parse_all(wire, known=m.known, receive_ns=0)
    assert f.time_from_wits and abs(f.stamp_ns - s.stamp_ns) <= 500  # to the microsecond
    (back,) = WitsDecoder(m, FORCE_MAX_N).decode(f)
    assert type(back) is type(s)
    for name in type(s).__dataclass_fields__:
        if name not in ("stamp_ns", "stamp_problem"):  # the stamp is checked above
            x, y = getattr(back, name), getattr(s, name)
            assert _close(x, y), (name, x, y)


codes4 = st.from_regex(r"\A[0-9]{4}\Z", fullmatch=True)
yaml_scalars = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=8))
docs = st.recursive(
    yaml_scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=12)
spec_like = st.dictionaries(
    st.sampled_from(["field", "unit", "scale", "other"]),
    st.one_of(st.sampled_from([*FIELDS, "KDN", "DEG", "M", "PCT", "PSI", "deg"]), docs), max_size=4)
code_maps = st.dictionaries(st.one_of(codes4, st.integers()), st.one_of(spec_like, docs), max_size=6)


@settings(max_examples=500, deadline=None)
@given(st.one_of(docs, st.fixed_dictionaries({"codes": code_maps})))
def test_any_document_is_a_map_or_a_config_error(raw: object) -> None:
    try:
        m = parse_map(raw)
    except ConfigError as exc:
        assert exc.source == "<memory>" and str(exc)  # this error class, never another exception
        return
    for ch in m.channels.values():
        assert ch.field in FIELDS and math.isfinite(ch.scale * ch.factor) and ch.scale != 0.0


@settings(max_examples=300, deadline=None)
@given(st.lists(st.builds(WitsItem, st.sampled_from([*sorted(load_map().known), "9999"]),
                          st.one_of(st.none(), st.floats(allow_nan=False, allow_infinity=False))),
                max_size=12))
def test_decoding_any_frame_never_raises_and_gives_typed_samples(items: list[WitsItem]) -> None:
    dec = WitsDecoder(load_map(), FORCE_MAX_N)
    samples, drops = dec.decode_frame(WitsFrame(tuple(items), T0_NS, True))
    for s in samples:
        assert isinstance(s, (WobSample, SteeringSample, SurveySample)) and s.stamp_ns == T0_NS
        assert _problem(s) == ""  # never a sample the advisor would reject on its values
    for d in drops:
        assert d.kind in ("wob", "steering", "survey")
        assert "sample dropped" in d.reason and "code " in d.reason
    assert sum(dec.stats.dropped.values()) == len(drops)


def _problem(s: WobSample | SteeringSample | SurveySample) -> str:
    if isinstance(s, WobSample):
        return wob_problem(s.wob_n, s.bit_depth_m)
    if isinstance(s, SteeringSample):
        return steering_problem(s.force_n, s.toolface_rad)
    return survey_problem(s.md_m, s.inclination_rad, s.azimuth_rad)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(sorted(FIELDS.keys() - {"date", "time"})), st.integers(0, 99),
       st.sampled_from(["05", "06"]))
def test_no_physical_quantity_maps_to_a_date_or_time_item(name: str, record: int, item: str) -> None:
    unit = next(iter(FIELDS[name][0]))
    code = f"{record:02d}{item}"
    with pytest.raises(ConfigError) as ei:
        parse_map({"codes": {code: {"field": name, "unit": unit}}})
    assert ei.value.key == f"codes.{code}.field" and name in str(ei.value)


@pytest.mark.parametrize(("items", "kind", "words"), [
    ((("0116", 1e308), ("0108", 3650.4)), "wob", "wob_n=inf is not finite (from code 0116 = 1e+308 KDN"),
    ((("0116", 12.0), ("0108", -50.0)), "wob", "bit_depth_m=-50 m is invalid"),
    ((("0116", -3.0),), "wob", "wob_n=-30000 N is negative"),
    ((("8010", 1e308),), "steering", "force_n=inf is not finite (from code 8010 = 1e+308 PCT)"),
    ((("0708", 1e308), ("0713", 30.0), ("0715", 45.0)), "survey", "survey.md_m=1e+308 m"),
    ((("0708", -50.0), ("0713", 30.0), ("0715", 45.0)), "survey", "survey.md_m=-50 m is negative"),
    ((("0708", 900.0), ("0713", 200.0), ("0715", 45.0)), "survey", "survey.inclination_rad=3.49066"),
    ((("0708", 900.0), ("0713", 20.0), ("0715", 400.0)), "survey", "survey.azimuth_rad=6.98132"),
])
def test_out_of_range_samples_are_dropped_by_name(items: tuple[tuple[str, float], ...], kind: str,
                                                  words: str) -> None:
    dec = WitsDecoder(load_map(), FORCE_MAX_N)
    samples, (d,) = dec.decode_frame(_frame(*items))
    assert samples == [] and d.kind == kind and words in d.reason, d.reason
    assert dec.stats.dropped == {kind: 1} and dec.stats.last_dropped == d.reason


def test_a_dropped_survey_does_not_become_the_last_depth() -> None:
    dec = WitsDecoder(load_map(), FORCE_MAX_N)
    assert dec.decode(_frame(("0708", 900.0), ("0713", 200.0), ("0715", 45.0))) == []
    (s,) = dec.decode(_frame(("0708", 900.0), ("0713", 20.0), ("0715", 45.0)))  # same md, now good
    assert s.md_m == 900.0 and dec.stats.survey_repeats == 0


def test_a_fifo_as_map_is_refused_by_name(tmp_path: Path) -> None:
    fifo = tmp_path / "map.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="FIFO"):
        load_map(fifo)
