"""The OPC UA mapping file, node ids, and the values -> samples assembly (pure, no socket)."""

from __future__ import annotations

import math
import random
from pathlib import Path

import pytest
from asyncua import ua
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.errors import ConfigError
from bha_advisor.rig.opcua_map import (
    DEFAULT_MAP_FILE,
    FIELDS,
    Assembler,
    check_value,
    load_map,
    parse_map,
    parse_node_id,
    sample_writes,
    wire_stamp_ns,
)
from bha_advisor.rig.opcua_sim import Faults, build_writes, expected_samples
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.units import N_PER_KN, NS_PER_S, RAD_PER_DEG

FORCE_MAX_N = 7500.0
T0_NS = 1_765_000_000 * NS_PER_S  # December 2025


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "map.yaml"
    p.write_text(text, encoding="utf-8")
    return p


def test_default_map_loads_with_example_node_ids_marked_to_change() -> None:
    m = load_map()
    assert m.channels["wob"].node.text == "ns=2;s=Rig.SurfaceWOB" and m.channels["wob"].unit == "KN"
    assert m.channels["wob"].factor == N_PER_KN and m.main_of("steering") == "steering_ratio"
    assert {"bit_depth", "toolface", "survey_md", "inclination", "azimuth"} <= set(m.channels)
    assert "CHANGE THEM" in DEFAULT_MAP_FILE.read_text(encoding="utf-8")


@pytest.mark.parametrize("text,key,words", [
    ('nodes:\n  wob: {node: "ns=2;s=A", unit: TONNES}\n', "nodes.wob.unit", "unknown unit for wob"),
    ('nodes:\n  wob: {node: "ns=2;s=A", unit: KN}\n  toolface: {node: "ns=2;s=B", unit: GRAD}\n',
     "nodes.toolface.unit", "DEG, RAD"),
    ('nodes:\n  weight: {node: "ns=2;s=A", unit: KN}\n', "nodes.weight", "unknown field"),
    ('nodes:\n  wob: {node: "ns=2;x=A", unit: KN}\n', "nodes.wob.node", "identifier must be"),
    ('nodes:\n  wob: {node: "ns=70000;s=A", unit: KN}\n', "nodes.wob.node", "above 65535"),
    ('nodes:\n  wob: {node: "ns=2;i=12x", unit: KN}\n', "nodes.wob.node", "numeric identifier"),
    ('nodes:\n  wob: {node: "ns=2;g=not-a-guid", unit: KN}\n', "nodes.wob.node", "not a GUID"),
    ('nodes:\n  wob: {node: 17, unit: KN}\n', "nodes.wob.node", "node id string"),
    ('nodes:\n  wob: {node: "ns=2;s=A", unit: KN, scale: 0}\n', "nodes.wob.scale", "non-zero"),
    ('nodes:\n  wob: {node: "ns=2;s=A", unit: KN}\n  bit_depth: {node: "ns=2;s=A", unit: M}\n',
     "nodes.bit_depth.node", "already the node of wob"),
    ('nodes:\n  steering_ratio: {node: "ns=2;s=A", unit: PCT}\n'
     '  steering_force: {node: "ns=2;s=B", unit: KN}\n', "nodes", "not both"),
    ('nodes:\n  bit_depth: {node: "ns=2;s=A", unit: M}\n', "nodes.bit_depth", "needs wob"),
    ('nodes:\n  survey_md: {node: "ns=2;s=A", unit: M}\n', "nodes.survey_md", "inclination and azimuth"),
    ('nodes:\n  wob: {node: "ns=2;s=A", unit: KN}\n  wob: {node: "ns=2;s=B", unit: KN}\n', "wob",
     "duplicate key"),
    ("nodes: {}\n", "nodes", "maps no wob"),
    ("- just\n- a list\n", "<document>", "one key 'nodes'"),
])
def test_bad_maps_are_refused_by_name(tmp_path: Path, text: str, key: str, words: str) -> None:
    with pytest.raises(ConfigError) as ei:
        load_map(_write(tmp_path, text))
    assert ei.value.key == key and words in str(ei.value)


_STRING_IDS = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), min_size=1, max_size=30)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 65535), st.one_of(
    st.tuples(st.just("i"), st.integers(0, 2**32 - 1).map(str)),
    st.tuples(st.just("s"), _STRING_IDS),
    st.tuples(st.just("g"), st.uuids().map(str))))
def test_node_ids_parse_as_asyncua_parses_them(ns: int, kind_ident: tuple[str, str]) -> None:
    """Our validation and asyncua's parser (an independent reader) agree on index, kind and identifier."""
    kind, ident = kind_ident
    text = f"ns={ns};{kind}={ident}"
    ref = parse_node_id(text)
    theirs = ua.NodeId.from_string(text)
    assert (ref.namespace_index, ref.kind) == (ns, kind) and theirs.NamespaceIndex == ns
    assert str(theirs.Identifier).lower() == ident.lower()  # asyncua: int, str or UUID


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=40))
def test_any_text_is_a_node_id_or_a_value_error(text: str) -> None:
    try:
        ref = parse_node_id(text)
    except ValueError as exc:
        assert str(exc)
    else:
        assert ref.kind in "isgb" and ref.identifier and text.endswith(ref.identifier)


_UNIT_CHOICES = st.sampled_from([(f, u) for f, (units, _) in FIELDS.items() for u in units])


@settings(max_examples=200, deadline=None)
@given(st.lists(_UNIT_CHOICES, min_size=1, max_size=9, unique_by=lambda fu: fu[0]),
       st.floats(0.001, 1000.0), st.floats(-1e6, 1e6, allow_nan=False))
def test_parsed_maps_convert_with_the_units_factor_and_scale(choices: list[tuple[str, str]], scale: float,
                                                           raw: float) -> None:
    fields = dict(choices)
    if "steering_force" in fields and "steering_ratio" in fields:
        del fields["steering_ratio"]
    fields.setdefault("wob", "N")
    if "toolface" in fields and "steering_ratio" not in fields:
        fields.setdefault("steering_force", "KN")
    if {"survey_md", "inclination", "azimuth"} & set(fields):
        fields.setdefault("survey_md", "M")
        fields.setdefault("inclination", "DEG")
        fields.setdefault("azimuth", "DEG")
    doc = {"nodes": {f: {"node": f"ns=2;s=Rig.{f}", "unit": u.lower(), "scale": scale}
                     for f, u in fields.items()}}
    m = parse_map(doc)
    for f, u in fields.items():
        ch = m.channels[f]
        assert ch.unit == u and ch.factor == FIELDS[f][0][u]
        assert ch.to_si(raw) == raw * scale * FIELDS[f][0][u]
        assert math.isclose(ch.from_si(ch.to_si(raw)), raw, rel_tol=1e-12, abs_tol=1e-9)


@pytest.mark.parametrize("raw,words", [
    ("12.5", "wrong type str"), (True, "wrong type bool"), (None, "wrong type NoneType"),
    ([1.0], "wrong type list"), (math.nan, "not a finite"), (math.inf, "not a finite"),
])
def test_values_that_are_not_finite_reals_are_refused_by_reason(raw: object, words: str) -> None:
    r = check_value(raw)
    assert isinstance(r, str) and words in r


def _samples(n: int, rng: random.Random) -> list[WobSample | SteeringSample | SurveySample]:
    out: list[WobSample | SteeringSample | SurveySample] = []
    md = 1000.0
    for k in range(n):
        t = T0_NS + k * 10 * NS_PER_S + rng.randrange(1000)  # sub-microsecond parts too
        md += rng.uniform(0.0, 1.0)
        kind = rng.randrange(3)
        if kind == 0:
            out.append(WobSample(t, rng.uniform(0.0, 2e5), md))
        elif kind == 1:
            out.append(SteeringSample(t, rng.uniform(-FORCE_MAX_N, FORCE_MAX_N), rng.uniform(-3.0, 3.0)))
        else:
            out.append(SurveySample(t, md, rng.uniform(0.0, 1.5), rng.uniform(0.0, 6.0)))
    return out


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 60))
def test_writes_in_any_order_across_variables_give_the_samples_back(seed: int, n: int) -> None:
    """The values of each variable keep their order, those of different variables interleave
    at random (as monitored items list them in a publish response): the samples are those of
    the writes, stamped to the microsecond, in SI to a round trip of the units."""
    rng = random.Random(seed)
    m = load_map()
    samples = _samples(n, rng)
    writes = build_writes(samples, m, FORCE_MAX_N)
    by_field: dict[str, list[tuple[str, object, int]]] = {}
    for w in writes:
        by_field.setdefault(w.field, []).append((w.field, w.value, w.stamp_ns))
    shuffled: list[tuple[str, object, int]] = []
    queues = [list(reversed(v)) for v in by_field.values()]
    while queues:
        q = rng.choice(queues)
        shuffled.append(q.pop())
        queues = [q for q in queues if q]
    asm = Assembler(m, FORCE_MAX_N, hold_s=1.0)
    got = []
    for name, value, stamp in shuffled:
        got += asm.feed(name, value, stamp, 0.0)
    got += asm.flush_due(math.inf)
    assert sorted(got, key=lambda s: (s.stamp_ns, type(s).__name__)) == sorted(
        expected_samples(writes, m, FORCE_MAX_N), key=lambda s: (s.stamp_ns, type(s).__name__))
    assert len(got) == n
    for s, o in zip(sorted(got, key=lambda s: s.stamp_ns), samples, strict=True):
        assert type(s) is type(o) and s.stamp_ns == wire_stamp_ns(o.stamp_ns)
        for name in type(o).__dataclass_fields__:
            if name not in ("stamp_ns", "stamp_problem"):
                assert math.isclose(getattr(s, name), getattr(o, name), rel_tol=1e-12, abs_tol=1e-9), name


def test_a_main_value_waits_for_its_companion_then_the_hold() -> None:
    m = load_map()
    asm = Assembler(m, FORCE_MAX_N, hold_s=1.0)
    assert asm.feed("wob", 100.0, T0_NS, now_s=0.0) == []  # bit depth at T0 not there yet
    [s] = asm.feed("bit_depth", 1500.0, T0_NS, now_s=0.1)
    assert s == WobSample(T0_NS, 100.0 * N_PER_KN, 1500.0)
    assert asm.feed("wob", 110.0, T0_NS + NS_PER_S, now_s=0.2) == []
    assert asm.flush_due(now_s=0.5) == []
    [s] = asm.flush_due(now_s=1.2)  # held 1 s: the latest bit depth before it
    assert s == WobSample(T0_NS + NS_PER_S, 110.0 * N_PER_KN, 1500.0)


def test_an_absent_companion_is_not_waited_for() -> None:
    asm = Assembler(load_map(), FORCE_MAX_N, hold_s=60.0)
    asm.set_absent(frozenset({"toolface"}))
    [s] = asm.feed("steering_ratio", 50.0, T0_NS, now_s=0.0)
    assert isinstance(s, SteeringSample) and s.force_n == 0.5 * FORCE_MAX_N and math.isnan(s.toolface_rad)


@pytest.mark.parametrize("bad", ["junk", math.nan, True])
def test_a_refused_value_is_counted_by_field_and_drops_only_what_it_must(bad: object) -> None:
    asm = Assembler(load_map(), FORCE_MAX_N)
    assert asm.feed("bit_depth", bad, T0_NS, 0.0) == []
    [s] = asm.feed("wob", 100.0, T0_NS, 0.0)
    assert isinstance(s, WobSample) and math.isnan(s.bit_depth_m)  # refused (or NaN) bit depth: NaN
    nan_ok = isinstance(bad, float)  # a NaN bit depth is "not given", not refused
    assert asm.feed("bit_depth", 1500.0, T0_NS + 1000, 0.0) == []
    assert asm.feed("wob", bad, T0_NS + 1000, 0.0) == []  # refused WOB: no sample
    asm.feed("inclination", 10.0, T0_NS + 2000, 0.0)
    asm.feed("azimuth", bad, T0_NS + 2000, 0.0)
    assert asm.feed("survey_md", 1500.0, T0_NS + 2000, 0.0) == []  # a survey needs both angles
    st_ = asm.stats
    assert st_.refused == {"wob": 1, "azimuth": 1} | ({} if nan_ok else {"bit_depth": 1})
    assert st_.incomplete_surveys == 1
    assert st_.last_refusal.startswith("azimuth: ")
    assert asm.feed("wob", 120.0, T0_NS + 3000, 0.0, good=False, status="BadSensorFailure") == []
    assert st_.refused["wob"] == 2 and "BadSensorFailure" in st_.last_refusal


def test_repeated_values_and_survey_depths_are_not_published_twice() -> None:
    asm = Assembler(load_map(), FORCE_MAX_N)
    asm.feed("inclination", 10.0, T0_NS, 0.0)
    asm.feed("azimuth", 20.0, T0_NS, 0.0)
    [s] = asm.feed("survey_md", 1500.0, T0_NS, 0.0)
    assert s == SurveySample(T0_NS, 1500.0, 10.0 * RAD_PER_DEG, 20.0 * RAD_PER_DEG)
    assert asm.feed("survey_md", 1500.0, T0_NS, 0.0) == []  # the value re-sent on a new subscription
    assert asm.stats.repeats == 1
    asm.feed("inclination", 10.0, T0_NS + 1000, 0.0)
    asm.feed("azimuth", 20.0, T0_NS + 1000, 0.0)
    assert asm.feed("survey_md", 1500.0, T0_NS + 1000, 0.0) == []  # same depth, new stamp
    assert asm.stats.survey_repeats == 1 and asm.stats.published["survey"] == 1


def test_sample_writes_put_companions_first_in_the_map_units() -> None:
    m = load_map()
    w = sample_writes(SteeringSample(T0_NS, 0.25 * FORCE_MAX_N, math.pi), m, FORCE_MAX_N)
    assert w == [("toolface", pytest.approx(180.0)), ("steering_ratio", pytest.approx(25.0))]


def test_value_faults_are_deterministic_and_hit_one_value_of_the_sample() -> None:
    m = load_map()
    samples = _samples(100, random.Random(3))
    f = Faults(nan_every=5, bad_type_every=7, bad_status_every=11, seed=4)
    a, b = build_writes(samples, m, FORCE_MAX_N, f), build_writes(samples, m, FORCE_MAX_N, f)
    assert [(w.field, repr(w.value), w.good) for w in a] == [(w.field, repr(w.value), w.good) for w in b]
    nan = {w.sample for w in a if isinstance(w.value, float) and math.isnan(w.value)}
    assert {k for k in range(1, 101) if k % 5 == 0} <= nan
    assert {w.sample for w in a if isinstance(w.value, str)} == {k for k in range(1, 101)
                                                                 if k % 7 == 0 and k % 5}
    assert {w.sample for w in a if not w.good} == {k for k in range(1, 101)  # the string's clearing too
                                                   if (k % 11 == 0 or k % 7 == 0) and k % 5}
    got = expected_samples(a, m, FORCE_MAX_N)
    assert 0 < len(got) < 100  # some samples lost their main value


def test_remove_node_must_name_a_mapped_field() -> None:
    from bha_advisor.rig.opcua_sim import OpcuaServeError

    with pytest.raises(OpcuaServeError, match="--remove-node weight"):
        build_writes(_samples(3, random.Random(1)), load_map(), FORCE_MAX_N, Faults(remove_node="weight"))
    w = build_writes(_samples(30, random.Random(1)), load_map(), FORCE_MAX_N, Faults(remove_node="toolface"))
    assert w and all(x.field != "toolface" for x in w)
