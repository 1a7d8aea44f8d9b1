"""The bulk reader and encoder (bag/bulk.py) and the MCAP writer against references, on real MCAP files.

The bulk reader must give exactly what ``jobs.replay.load_inputs`` gives (samples bit for
bit, counts, and the read report with its offsets and texts) on every bundled bag, and on
generated bags: random samples (NaN, inf, -0.0, out-of-range nanosec), odd frame_ids, random
chunk sizes and compressions, crafted records, truncated and bit-flipped files. The writer's
files equal, byte for byte, what the mcap library's own Writer writes for the same calls.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.writer import CompressionType
from test_bag_damage import CRAFTED, _write_crafted

from bha_advisor.bag import bulk
from bha_advisor.bag.bags import BagError, BagReadReport, BagWriter, schema_text
from bha_advisor.bag.bulk import read_input_columns
from bha_advisor.jobs.replay import load_inputs
from bha_advisor.msgs.messages import INPUT_TOPICS, STEERING_TYPE, SURVEY_TYPE, WOB_TYPE
from bha_advisor.twin.columns import InputColumns

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
BUNDLED = sorted(p.name for p in BAGS.glob("*.mcap"))
SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, np.float64).view(np.uint64)


def assert_same_read(path: Path) -> tuple[InputColumns, BagReadReport]:
    """The bulk read of ``path`` equals load_inputs': columns bit for bit, counts, report."""
    ref_rep = BagReadReport(str(path))
    ref_err: BagError | None = None
    try:
        samples, ref_counts = load_inputs(path, ref_rep)
    except BagError as exc:
        ref_err = exc
    rep = BagReadReport(str(path))
    if ref_err is not None:
        with pytest.raises(BagError) as got:
            read_input_columns(path, rep)
        assert str(got.value) == str(ref_err)
        assert rep == ref_rep
        return InputColumns.from_samples([]), rep
    cols, counts = read_input_columns(path, rep)
    ref = InputColumns.from_samples(samples)
    assert counts == ref_counts
    assert rep == ref_rep, (rep, ref_rep)
    assert rep.warnings() == ref_rep.warnings()
    assert len(cols) == len(ref)
    assert cols.kind.dtype == np.int8 and cols.stamp_ns.dtype == np.int64
    assert np.array_equal(cols.kind, ref.kind)
    assert np.array_equal(cols.stamp_ns, ref.stamp_ns)
    for a, b in ((cols.value0, ref.value0), (cols.value1, ref.value1), (cols.value2, ref.value2)):
        assert np.array_equal(_bits(a), _bits(b))  # NaN payloads and -0.0 included
    assert cols.stamp_problems == ref.stamp_problems
    return cols, rep


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_bags_read_in_bulk_equal_load_inputs(name: str) -> None:
    cols, rep = assert_same_read(BAGS / name)
    assert len(cols) > 1000
    assert (rep.damage is not None) == (name == "damaged.mcap")


def test_a_regular_bag_takes_the_bulk_path_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """No message of an intact bag goes through the per-message code (else the bulk path is idle)."""

    def refuse(*_a: Any) -> None:
        raise AssertionError("the per-message path was used")

    monkeypatch.setattr(bulk._State, "messages_slow", refuse)
    rep = BagReadReport("x")
    cols, _ = read_input_columns(BAGS / "synthetic.mcap", rep)
    assert rep.complete and len(cols) > 1000


_finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
_any_float = st.one_of(_finite, st.sampled_from([math.nan, math.inf, -math.inf, -0.0, 0.0, 5e-324,
                                                 float.fromhex("0x1.8p1023")]),
                       st.floats(width=64))
_frame = st.one_of(st.just(""), st.text(max_size=12), st.sampled_from(["map", "base_link", "ñ\x00x", "日本"]))
_sample = st.tuples(
    st.sampled_from([WOB_TYPE, STEERING_TYPE, SURVEY_TYPE]),
    st.integers(-(2**31), 2**31 - 1),  # sec
    st.one_of(st.integers(0, 10**9 - 1), st.integers(10**9, 2**32 - 1)),  # nanosec, incl. invalid
    _frame, _any_float, _any_float, _any_float)


def _message(t: str, sec: int, nsec: int, frame: str, a: float, b: float, c: float) -> dict[str, Any]:
    head = {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame}
    if t == WOB_TYPE:
        return {"header": head, "wob_n": a, "bit_depth_m": b}
    if t == STEERING_TYPE:
        return {"header": head, "force_n": a, "toolface_rad": b}
    return {"header": head, "md_m": a, "inclination_rad": b, "azimuth_rad": c}


def _write_bag(path: Path, msgs: list[tuple[Any, ...]], chunk_bytes: int, compression: str,
               extra_topic: bool) -> None:
    with BagWriter(path, chunk_bytes=chunk_bytes, compression=compression) as w:
        for k, m in enumerate(msgs):
            w.write(INPUT_TOPICS[m[0]], m[0], _message(*m), 1000 + k)
            if extra_topic and k % 3 == 0:  # the same type on another topic: decoded too
                w.write("/wob_copy", m[0], _message(*m), 1000 + k)
            if extra_topic and k % 4 == 1:  # a type that is not an input: counted only
                w.write("/header", "std_msgs/msg/Header", _message(*m)["header"], 1000 + k)


@SETTINGS
@given(msgs=st.lists(_sample, max_size=60), chunk_bytes=st.sampled_from([64, 300, 4096, 1 << 20]),
       compression=st.sampled_from(["zstd", "lz4", "none"]), extra=st.booleans())
def test_generated_bags_read_in_bulk_equal_load_inputs(tmp_path_factory: pytest.TempPathFactory,
                                                       msgs: list[tuple[Any, ...]], chunk_bytes: int,
                                                       compression: str, extra: bool) -> None:
    d = tmp_path_factory.mktemp("gen")
    _write_bag(d / "g.mcap", msgs, chunk_bytes, compression, extra)
    cols, rep = assert_same_read(d / "g.mcap")
    assert rep.complete and len(cols) == len(msgs) + (-(-len(msgs) // 3) if extra else 0)


@SETTINGS
@given(msgs=st.lists(_sample, min_size=1, max_size=40), chunk_bytes=st.sampled_from([64, 500, 1 << 20]),
       compression=st.sampled_from(["zstd", "lz4", "none"]), cut=st.floats(0.0, 1.0),
       flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), max_size=3))
def test_generated_damaged_bags_read_in_bulk_equal_load_inputs(
        tmp_path_factory: pytest.TempPathFactory, msgs: list[tuple[Any, ...]], chunk_bytes: int,
        compression: str, cut: float, flips: list[tuple[float, int]]) -> None:
    """Truncated and bit-flipped files: the same samples and the same report (damage, offsets)."""
    d = tmp_path_factory.mktemp("dmg")
    good = d / "g.mcap"
    _write_bag(good, msgs, chunk_bytes, compression, extra_topic=True)
    data = bytearray(good.read_bytes())
    data = data[:max(1, int(cut * len(data)) if cut < 0.9 else len(data))]
    for f, mask in flips:
        pos = int(f * (len(data) - 1))
        data[pos] ^= mask
    bad = d / "bad.mcap"
    bad.write_bytes(bytes(data))
    assert_same_read(bad)


@pytest.mark.parametrize("name", ["volve_f9a_8in.mcap", "synthetic.mcap"])
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.floats(0.0, 1.0), flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)),
                                               max_size=2))
def test_damaged_bundled_bags_read_in_bulk_equal_load_inputs(
        tmp_path_factory: pytest.TempPathFactory, name: str, cut: float,
        flips: list[tuple[float, int]]) -> None:
    data = bytearray((BAGS / name).read_bytes())
    data = data[:max(1, int(cut * len(data)) if cut < 0.8 else len(data))]
    for f, mask in flips:
        data[int(f * (len(data) - 1))] ^= mask
    bad = tmp_path_factory.mktemp("bb") / "bad.mcap"
    bad.write_bytes(bytes(data))
    assert_same_read(bad)


@SETTINGS
@given(kinds=st.lists(st.sampled_from(sorted(CRAFTED)), max_size=10),
       compression=st.sampled_from([CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE]))
def test_crafted_records_read_in_bulk_equal_load_inputs(
        tmp_path_factory: pytest.TempPathFactory, kinds: list[str], compression: CompressionType) -> None:
    """Unknown channels and schemas, other encodings, crafted payloads: same skips, same order."""
    bag = tmp_path_factory.mktemp("cr") / "c.mcap"
    _write_crafted(bag, kinds, compression=compression)
    _, rep = assert_same_read(bag)
    assert rep.skipped == len(kinds)


def test_other_layouts_of_an_input_type_are_decoded_as_load_inputs(tmp_path: Path) -> None:
    """A WOB schema with float32 fields, one with an extra field: not the bulk layout, same result."""
    from mcap.writer import Writer as McapWriter

    from bha_advisor.msgs.cdr import compile_encoder

    wob32 = schema_text(WOB_TYPE).replace("float64 wob_n", "float32 wob_n")
    wide = schema_text(SURVEY_TYPE).replace("float64 azimuth_rad", "float64 azimuth_rad\nfloat64 extra")
    assert wob32 != schema_text(WOB_TYPE) and wide != schema_text(SURVEY_TYPE)
    bag = tmp_path / "v.mcap"
    with open(bag, "wb") as fh:
        w = McapWriter(fh, chunk_size=200)
        w.start(profile="ros2", library="test")
        c1 = w.register_channel("/wob", "cdr", w.register_schema(WOB_TYPE, "ros2msg", wob32.encode()))
        c2 = w.register_channel("/survey", "cdr", w.register_schema(SURVEY_TYPE, "ros2msg", wide.encode()))
        c3 = w.register_channel("/wob64", "cdr", w.register_schema(
            WOB_TYPE + "", "ros2msg", schema_text(WOB_TYPE).encode()))
        e1, e2 = compile_encoder(WOB_TYPE, wob32), compile_encoder(SURVEY_TYPE, wide)
        e3 = compile_encoder(WOB_TYPE, schema_text(WOB_TYPE))
        for k in range(30):
            head = {"stamp": {"sec": 30 - k, "nanosec": k}, "frame_id": "f" * (k % 5)}
            w.add_message(c1, k, e1({"header": head, "wob_n": 1.5 * k, "bit_depth_m": 2.0}), k)
            w.add_message(c2, k, e2({"header": head, "md_m": 1.0 * k, "inclination_rad": 0.1,
                                     "azimuth_rad": 0.2, "extra": 9.0}), k)
            w.add_message(c3, k, e3({"header": head, "wob_n": -0.0, "bit_depth_m": math.nan}), k)
        w.finish()
    cols, rep = assert_same_read(bag)
    assert len(cols) == 90 and rep.complete


def test_not_an_mcap_file_is_the_same_error(tmp_path: Path) -> None:
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        read_input_columns(bad, BagReadReport(str(bad)))
    with pytest.raises(BagError, match="cannot be opened"):
        read_input_columns(tmp_path / "missing.mcap", BagReadReport("m"))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), min_size=1, max_size=3),
       compression=st.sampled_from(["zstd", "lz4", "none"]))
def test_flips_inside_chunks_are_read_in_bulk_with_the_same_damage(
        tmp_path_factory: pytest.TempPathFactory, flips: list[tuple[float, int]], compression: str) -> None:
    """Bytes flipped inside chunk data (the framing intact): corrupt chunks, the rest read in bulk."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    d = tmp_path_factory.mktemp("fl")
    good = d / "g.mcap"
    msgs = [(WOB_TYPE, k, 0, "", 1.0 * k, 2.0, 0.0) for k in range(400)]
    _write_bag(good, msgs, 2000, compression, extra_topic=True)
    original = good.read_bytes()
    data = bytearray(original)
    spans: list[tuple[int, int]] = []  # the data of each chunk: (start, length)
    with open(good, "rb") as fh:
        for r in StreamReader(fh, emit_chunks=True).records:
            if isinstance(r, Chunk):
                spans.append((data.find(r.data), len(r.data)))
    assert len(spans) > 5
    for f, mask in flips:
        start, n = spans[int(f * (len(spans) - 1))]
        data[start + int(f * 7919) % n] ^= mask
    bad = d / "bad.mcap"
    bad.write_bytes(bytes(data))
    _, rep = assert_same_read(bad)
    # damage exactly when a chunk's records changed (two flips of one byte may cancel, and a
    # flip in compressed data may decompress to the same records)
    changed = [_records_of(compression, bytes(data[a:a + n])) != _records_of(compression, original[a:a + n])
               for a, n in spans]
    assert (rep.damage is not None) == any(changed)
    if rep.damage is not None:
        assert "corrupt chunk" in rep.damage.reason and rep.damaged_regions == sum(changed)


def _records_of(compression: str, data: bytes) -> bytes | None:
    """A chunk's records as the compression library gives them (None: it refuses the data)."""
    import lz4.frame  # type: ignore[import-untyped]
    import zstandard

    try:
        if compression == "zstd":
            return bytes(zstandard.ZstdDecompressor().decompress(data, max_output_size=1 << 20))
        if compression == "lz4":
            return bytes(lz4.frame.decompress(data))
    except Exception:  # whatever the library raises on damaged data
        return None
    return data


def test_an_unchunked_bag_is_read_as_load_inputs(tmp_path: Path) -> None:
    from mcap.writer import Writer as McapWriter

    from bha_advisor.bag.bags import encode

    bag = tmp_path / "u.mcap"
    with open(bag, "wb") as fh:
        w = McapWriter(fh, use_chunking=False)
        w.start(profile="ros2", library="test")
        c = w.register_channel("/wob", "cdr", w.register_schema(WOB_TYPE, "ros2msg",
                                                                 schema_text(WOB_TYPE).encode()))
        for k in range(20):
            w.add_message(c, k, encode(WOB_TYPE, _message(WOB_TYPE, 5 - k, 7, "", k, 1.0, 0.0)), k)
        w.finish()
    cols, rep = assert_same_read(bag)
    assert len(cols) == 20 and rep.complete and list(cols.stamp_ns) == sorted(cols.stamp_ns)


# -- the bulk encoder ------------------------------------------------------------------------

from bha_advisor.bag.bags import decode, encode, read_messages  # noqa: E402
from bha_advisor.bag.bulk import encode_advisories  # noqa: E402
from bha_advisor.msgs.cdr import EncodeError  # noqa: E402
from bha_advisor.msgs.messages import ADVISORY_TYPE  # noqa: E402
from bha_advisor.twin.columns import (  # noqa: E402
    ADVISORY_BOOL,
    ADVISORY_STAMPS,
    ADVISORY_STRINGS,
    ADVISORY_UINT8,
    ADVISORY_UINT32,
    AdvisoryColumns,
)

_ADVISORY_TEXT = (REPO / "msg_defs" / "bha_advisor_msgs" / "msg" / "Advisory.msg").read_text()


def _advisory_numeric_fields() -> list[str]:
    """The numeric fields of Advisory.msg (from the .msg text, not from the module under test)."""
    from bha_advisor.msgs.msgdef import parse_msg

    return [f.name for f in parse_msg(_ADVISORY_TEXT).fields
            if f.name not in ("header", "reasons") and f.name not in ADVISORY_STRINGS]


def _columns_of(dicts: list[dict[str, Any]]) -> AdvisoryColumns:
    """AdvisoryColumns of field dicts as advisory_fields makes them (the test's own mapping)."""
    def ns(t: dict[str, int]) -> int:
        return t["sec"] * 10**9 + t["nanosec"]

    numbers: dict[str, np.ndarray] = {}
    for name in _advisory_numeric_fields():
        vals = [d[name] for d in dicts]
        if name in ADVISORY_STAMPS:
            numbers[name] = np.array([ns(v) for v in vals], np.int64)
        elif name in ADVISORY_UINT8:
            numbers[name] = np.array(vals, np.uint8)
        elif name in ADVISORY_UINT32:
            numbers[name] = np.array(vals, np.uint32)
        elif name in ADVISORY_BOOL:
            numbers[name] = np.array(vals, bool)
        else:
            numbers[name] = np.array(vals, np.float64)
    return AdvisoryColumns(np.array([ns(d["header"]["stamp"]) for d in dicts], np.int64), numbers,
                           {s: [d[s] for d in dicts] for s in ADVISORY_STRINGS},
                           [tuple(d["reasons"]) for d in dicts])


def _time(ns: int) -> dict[str, int]:
    sec, nsec = divmod(ns, 10**9)
    return {"sec": sec, "nanosec": nsec}


_text = st.one_of(st.text(max_size=8), st.sampled_from(["", "off", "online", "ñandú", "日本語", "a\x00b",
                                                        "🛢️ 7.5°/100 ft"]))
_stamp_ns = st.one_of(st.integers(-(2**31) * 10**9, (2**31 - 1) * 10**9 + 999_999_999),
                      st.integers(-(2**63), 2**63 - 1))  # the second: mostly beyond int32 seconds


@st.composite
def _advisory_dict(draw: st.DrawFn, stamps: st.SearchStrategy[int]) -> dict[str, Any]:
    d: dict[str, Any] = {"header": {"stamp": _time(draw(stamps)), "frame_id": ""}}
    for name in _advisory_numeric_fields():
        if name in ADVISORY_STAMPS:
            d[name] = _time(draw(stamps))
        elif name in ADVISORY_UINT8:
            d[name] = draw(st.integers(0, 255))
        elif name in ADVISORY_UINT32:
            d[name] = draw(st.integers(0, 2**32 - 1))
        elif name in ADVISORY_BOOL:
            d[name] = draw(st.booleans())
        else:
            d[name] = draw(_any_float)
    for name in ADVISORY_STRINGS:
        d[name] = draw(_text)
    d["reasons"] = draw(st.lists(_text, max_size=4))
    return d


@SETTINGS
@given(dicts=st.lists(_advisory_dict(st.integers(-(2**31) * 10**9, (2**31 - 1) * 10**9 + 999_999_999)),
                      max_size=25))
def test_generated_advisories_encode_in_bulk_byte_identical(dicts: list[dict[str, Any]]) -> None:
    cols = _columns_of(dicts)
    got = encode_advisories(cols)
    assert got == [encode(ADVISORY_TYPE, d) for d in dicts]


@settings(max_examples=30, deadline=None)
@given(dicts=st.lists(_advisory_dict(_stamp_ns), min_size=1, max_size=6))
def test_huge_stamps_raise_the_per_message_encoders_error(dicts: list[dict[str, Any]]) -> None:
    cols = _columns_of(dicts)
    ref: list[bytes] = []
    ref_err: EncodeError | None = None
    for d in dicts:
        try:
            ref.append(encode(ADVISORY_TYPE, d))
        except EncodeError as exc:
            ref_err = exc
            break
    if ref_err is None:
        assert encode_advisories(cols) == ref
    else:
        with pytest.raises(EncodeError) as got:
            encode_advisories(cols)
        assert str(got.value) == str(ref_err)


@settings(max_examples=5, deadline=None)
@given(d=_advisory_dict(st.just(5)))
def test_a_string_that_is_not_utf8_is_the_per_message_encoders_error(d: dict[str, Any]) -> None:
    good = dict(d)
    d["reasons"] = ["ok", "\ud800"]
    with pytest.raises(EncodeError) as ref:
        encode(ADVISORY_TYPE, d)
    with pytest.raises(EncodeError) as got:
        encode_advisories(_columns_of([good, d]))
    assert str(got.value) == str(ref.value) and "reasons" in str(got.value)


def test_replayed_advisories_encode_in_bulk_as_the_bag_holds_them(tmp_path: Path) -> None:
    """The advisories.mcap of a real replay: decoded into columns, re-encoded: the same bytes."""
    from bha_advisor.jobs.replay import replay

    replay(BAGS / "volve_f9a_8in.mcap", tmp_path / "out", {}, progress=False)
    msgs = [m for m in read_messages(tmp_path / "out" / "advisories.mcap") if m.type_name == ADVISORY_TYPE]
    assert len(msgs) > 100
    dicts = []
    for m in msgs:
        o = decode(ADVISORY_TYPE, m.data, m.schema)
        d = {name: getattr(o, name) for name in _advisory_numeric_fields() + list(ADVISORY_STRINGS)}
        for name in ADVISORY_STAMPS:
            d[name] = {"sec": d[name].sec, "nanosec": d[name].nanosec}
        d["header"] = {"stamp": {"sec": o.header.stamp.sec, "nanosec": o.header.stamp.nanosec},
                       "frame_id": o.header.frame_id}
        d["reasons"] = list(o.reasons)
        dicts.append(d)
    assert len({tuple(d["reasons"]) for d in dicts}) > 1
    assert encode_advisories(_columns_of(dicts)) == [m.data for m in msgs]


# -- the MCAP writer -------------------------------------------------------------------------

_op = st.one_of(
    st.tuples(st.just("one"), st.sampled_from(["/a", "/b", "/c"]), st.binary(max_size=90),
              st.integers(0, 2**40)),
    st.tuples(st.just("many"), st.sampled_from(["/a", "/b", "/c"]),
              st.lists(st.tuples(st.binary(max_size=90), st.integers(0, 2**40)), max_size=40),
              st.booleans()),
    st.tuples(st.just("flush")))
_TYPES = {"/a": WOB_TYPE, "/b": SURVEY_TYPE, "/c": WOB_TYPE}


def _run_ops(path: Path, ops: list[tuple[Any, ...]], chunk_bytes: int, compression: str, many: bool) -> None:
    """Write ``ops`` into a bag; ``many``: batches through write_raw_many, else message by message."""
    with BagWriter(path, chunk_bytes=chunk_bytes, compression=compression) as w:
        for op in ops:
            if op[0] == "one":
                w.write_raw(op[1], _TYPES[op[1]], op[2], op[3])
            elif op[0] == "flush":
                w.flush_chunk()
            elif many:
                datas = [d for d, _ in op[2]]
                logs = [t for _, t in op[2]]
                w.write_raw_many(op[1], _TYPES[op[1]], datas, np.array(logs, np.int64) if op[3] else logs,
                                 [t + 7 for t in logs])
            else:
                for d, t in op[2]:
                    w.write_raw(op[1], _TYPES[op[1]], d, t, t + 7)


def _run_ops_mcap(path: Path, ops: list[tuple[Any, ...]], chunk_bytes: int, compression: str) -> None:
    """The same ``ops`` through the mcap library's public Writer: the reference file."""
    from mcap.writer import Writer as McapWriter

    from bha_advisor.bag.bags import LIBRARY, MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING, channel_metadata
    from bha_advisor.msgs.qos import offered_qos

    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
    with path.open("wb") as fh:
        w = McapWriter(fh, chunk_size=chunk_bytes, compression=comp[compression])
        w.start(profile=PROFILE, library=LIBRARY)
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        seq: dict[int, int] = {}

        def add(topic: str, data: bytes, log: int, pub: int) -> None:
            t = _TYPES[topic]
            if topic not in channels:
                if t not in schemas:
                    schemas[t] = w.register_schema(t, SCHEMA_ENCODING, schema_text(t).encode())
                meta = channel_metadata(t, schema_text(t), (offered_qos(t),))
                channels[topic] = w.register_channel(topic, MESSAGE_ENCODING, schemas[t], meta)
                seq[channels[topic]] = 0
            cid = channels[topic]
            seq[cid] += 1
            w.add_message(cid, log_time=log, data=data, publish_time=pub, sequence=seq[cid])

        for op in ops:
            if op[0] == "one":
                add(op[1], op[2], op[3], op[3])
            elif op[0] == "flush":
                w.flush()  # type: ignore[no-untyped-call, unused-ignore]
            else:
                for d, t in op[2]:
                    add(op[1], d, t, t + 7)
        w.finish()  # type: ignore[no-untyped-call, unused-ignore]


@SETTINGS
@given(ops=st.lists(_op, max_size=12), chunk_bytes=st.sampled_from([1, 50, 400, 3000, 1 << 20]),
       compression=st.sampled_from(["zstd", "lz4", "none"]))
def test_written_bags_equal_the_mcap_librarys_byte_for_byte(
        tmp_path_factory: pytest.TempPathFactory, ops: list[tuple[Any, ...]], chunk_bytes: int,
        compression: str) -> None:
    """write_raw_many and write_raw of each == the mcap library's Writer given the same calls."""
    d = tmp_path_factory.mktemp("wr")
    _run_ops_mcap(d / "ref.mcap", ops, chunk_bytes, compression)
    _run_ops(d / "one.mcap", ops, chunk_bytes, compression, many=False)
    _run_ops(d / "many.mcap", ops, chunk_bytes, compression, many=True)
    ref = (d / "ref.mcap").read_bytes()
    assert (d / "one.mcap").read_bytes() == ref
    assert (d / "many.mcap").read_bytes() == ref


def test_advisories_written_in_bulk_open_in_rosbags_and_our_reader(tmp_path: Path) -> None:
    """A replay's advisories, re-encoded and written in bulk: rosbags and read_messages read them."""
    from rosbags.highlevel import AnyReader

    from bha_advisor.jobs.replay import replay

    replay(BAGS / "synthetic.mcap", tmp_path / "out", {}, progress=False)
    ref_bag = tmp_path / "out" / "advisories.mcap"
    msgs = list(read_messages(ref_bag))
    assert len(msgs) > 1000
    out = tmp_path / "bulk.mcap"
    with BagWriter(out) as w:
        w.write_raw_many("/advisory", ADVISORY_TYPE, [m.data for m in msgs],
                         np.array([m.log_time_ns for m in msgs], np.int64))
    assert out.read_bytes() == ref_bag.read_bytes()  # the replay's own writer: the same file
    rep = BagReadReport(str(out))
    again = list(read_messages(out, rep))
    assert rep.complete and [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in again] == \
        [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in msgs]
    with AnyReader([out]) as reader:
        got = []
        for conn, t, raw in reader.messages():
            got.append((conn.topic, t, reader.deserialize(raw, conn.msgtype).header.stamp.sec))
    assert len(got) == len(msgs) and got[0][0] == "/advisory"
    assert [t for _, t, _ in got] == [m.log_time_ns for m in msgs]


def test_write_raw_many_refuses_mismatched_lengths(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "x.mcap") as w, pytest.raises(BagError, match="3 messages, 2 log"):
        w.write_raw_many("/a", WOB_TYPE, [b"a", b"b", b"c"], [1, 2])


@pytest.mark.parametrize("many", [False, True])
def test_a_negative_log_time_is_refused_and_nothing_written(tmp_path: Path, many: bool) -> None:
    import struct

    with pytest.raises(struct.error), BagWriter(tmp_path / "x.mcap") as w:
        if many:
            w.write_raw_many("/a", WOB_TYPE, [b"a", b"b"], [5, -1])
        else:
            w.write_raw("/a", WOB_TYPE, b"a", -1)
    assert not (tmp_path / "x.mcap").exists()  # the writer was aborted: nothing half-written


@pytest.mark.parametrize("flip", [None, 0.3, 0.7])
def test_long_frame_ids_trailing_bytes_and_data_crcs_read_as_load_inputs(tmp_path: Path,
                                                                         flip: float | None) -> None:
    """A 5000-byte frame_id (decoded one by one: bounded gathers), payloads with trailing bytes
    (ignored by both decoders), a data-section CRC (checked by both readers, also when flipped)."""
    from mcap.writer import Writer as McapWriter

    from bha_advisor.bag.bags import encode

    bag = tmp_path / "t.mcap"
    with open(bag, "wb") as fh:
        w = McapWriter(fh, chunk_size=2000, enable_data_crcs=True)
        w.start(profile="ros2", library="test")
        c = w.register_channel("/wob", "cdr", w.register_schema(WOB_TYPE, "ros2msg",
                                                                 schema_text(WOB_TYPE).encode()))
        for k in range(60):
            frame = "x" * 5000 if k % 7 == 0 else "map"
            data = encode(WOB_TYPE, _message(WOB_TYPE, 100 - k, 3, frame, 1.0 * k, -0.0, 0.0))
            w.add_message(c, k, data + (b"junk" if k % 3 == 0 else b""), k)
        w.finish()
    if flip is not None:
        data = bytearray(bag.read_bytes())
        data[int(flip * len(data))] ^= 0x10
        bag.write_bytes(bytes(data))
    cols, rep = assert_same_read(bag)
    if flip is None:
        assert rep.complete and len(cols) == 60


@settings(max_examples=5, deadline=None)
@given(dicts=st.lists(_advisory_dict(st.just(5)), min_size=3, max_size=3))
def test_integer_fields_of_another_dtype_must_fit(dicts: list[dict[str, Any]]) -> None:
    cols = _columns_of(dicts)
    wide = {**cols.numbers, "status": cols.numbers["status"].astype(np.int64)}
    ok = AdvisoryColumns(cols.stamp_ns, wide, cols.strings, cols.reasons)
    assert encode_advisories(ok) == [encode(ADVISORY_TYPE, d) for d in dicts]
    wide["status"] = np.array([1, 300, 2], np.int64)
    dicts[1]["status"] = 300
    with pytest.raises(EncodeError) as ref:
        encode(ADVISORY_TYPE, dicts[1])
    with pytest.raises(EncodeError) as got:
        encode_advisories(AdvisoryColumns(cols.stamp_ns, wide, cols.strings, cols.reasons))
    assert str(got.value) == str(ref.value) and "status" in str(got.value)
