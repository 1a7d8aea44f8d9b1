"""The WITS0 codec: framing, nulls, time, garbled frames, bounds, and hypothesis properties."""

from __future__ import annotations

import calendar
import math
import os

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.rig.wits import (
    MAX_FRAME_ITEMS,
    MAX_LINE_BYTES,
    NS_PER_S,
    Garbled,
    WitsFrame,
    WitsItem,
    WitsParser,
    format_value,
    parse_all,
    parse_value,
    serialize,
    time_values,
    wits_time_ns,
)

RECV_NS = 123 * NS_PER_S  # the receive time handed to the parser


def frames_of(events: list[WitsFrame | Garbled]) -> list[WitsFrame]:
    return [e for e in events if isinstance(e, WitsFrame)]


def garbled_of(events: list[WitsFrame | Garbled]) -> list[Garbled]:
    return [e for e in events if isinstance(e, Garbled)]


# -- examples -------------------------------------------------------------------------------------

def test_spec_example_frame_crlf() -> None:
    data = b"&&\r\n01083650.40\r\n01160012.5\r\n!!\r\n"
    p = WitsParser()
    ev = p.feed(data, RECV_NS)
    assert ev == [WitsFrame((WitsItem("0108", 3650.40), WitsItem("0116", 12.5)), RECV_NS, False)]
    assert p.stats.frames == 1 and p.stats.items == 2 and p.stats.garbled == 0


def test_lf_only_blank_lines_and_whitespace_are_accepted() -> None:
    data = b"\n\n&&\n\n01083650.40  \n\r\n0110 3651\n!!\n\n"
    (f,) = parse_all(data)
    assert f.items == (WitsItem("0108", 3650.40), WitsItem("0110", 3651.0))


@pytest.mark.parametrize("text", ["-9999", "-9999.00", "-9999.0", "-8888", "-8888.00"])
def test_null_values_are_missing_not_numbers(text: str) -> None:
    (f,) = parse_all(f"&&\r\n0116{text}\r\n!!\r\n".encode())
    assert f.items == (WitsItem("0116", None),)
    assert f.get("0116") is None
    assert parse_value(text) is None


def test_time_from_date_and_time_items() -> None:
    data = b"&&\r\n0105261213\r\n0106203015.25\r\n01083650\r\n!!\r\n"
    (f,) = parse_all(data, receive_ns=RECV_NS)
    expect = calendar.timegm((2026, 12, 13, 20, 30, 15, 0, 0, 0)) * NS_PER_S + NS_PER_S // 4
    assert f.time_from_wits and f.stamp_ns == expect


def test_two_digit_years_pivot_at_70() -> None:
    assert wits_time_ns(700101.0, 0.0) == 0
    assert wits_time_ns(691231.0, 235959.0) == calendar.timegm((2069, 12, 31, 23, 59, 59, 0, 0, 0)) * NS_PER_S


@pytest.mark.parametrize("date,time", [(261332.0, 0.0), (260230.0, 0.0), (261213.0, 246000.0),
                                       (261213.0, 126000.0), (-1.0, 0.0), (2612131.0, 0.0), (261213.5, 0.0)])
def test_invalid_time_falls_back_to_receive_time_counted(date: float, time: float) -> None:
    assert wits_time_ns(date, time) is None
    p = WitsParser()
    (f,) = p.feed(serialize([WitsItem("0105", date), WitsItem("0106", time), WitsItem("0108", 1.0)]), RECV_NS)
    assert isinstance(f, WitsFrame) and not f.time_from_wits and f.stamp_ns == RECV_NS
    assert p.stats.bad_times == 1


def test_time_without_date_uses_receive_time() -> None:
    (f,) = parse_all(b"&&\r\n0106120000\r\n!!\r\n", receive_ns=RECV_NS)
    assert f.stamp_ns == RECV_NS and not f.time_from_wits


@settings(deadline=None)  # the machine is shared: no per-example time limit
@given(st.integers(0, calendar.timegm((2069, 12, 31, 23, 59, 59, 0, 0, 0)) * NS_PER_S))
def test_time_values_round_trip_to_the_microsecond(stamp_ns: int) -> None:
    d, t = time_values(stamp_ns)
    back = wits_time_ns(parse_value(format_value(d)), parse_value(format_value(t)))
    assert back is not None and abs(back - stamp_ns) <= 500


def test_unknown_codes_are_skipped_and_counted_vendor_header_too() -> None:
    p = WitsParser(known={"0108"})
    data = b"1984PASON/EDR\r\n&&\r\n1984PASON/EDR\r\n01083650\r\n0199abc\r\n!!\r\n"
    (f,) = p.feed(data)
    assert isinstance(f, WitsFrame) and f.items == (WitsItem("0108", 3650.0),)
    assert p.stats.unknown_items == 2 and p.stats.unknown_codes == {"1984", "0199"}
    assert p.stats.stray_lines == 1  # the header line before the frame


GOOD = b"&&\r\n01081.5\r\n!!\r\n"


@pytest.mark.parametrize("bad,reason", [
    (b"&&\r\n01081\r\n", "'&&' before"),  # no '!!' before the next '&&'
    (b"&&\r\nAB081\r\n!!\r\n", "bad item line"),
    (b"&&\r\n01\r\n!!\r\n", "bad item line"),
    (b"&&\r\n0108abc\r\n!!\r\n", "code 0108: value 'abc'"),
    (b"&&\r\n0108nan\r\n!!\r\n", "not a finite number"),
    (b"&&\r\n0108inf\r\n!!\r\n", "not a finite number"),
    (b"&&\r\n0108\r\n!!\r\n", "not a finite number"),
    (b"&&\r\n0108\xff\xfe\r\n!!\r\n", "code 0108"),
    (b"&&\r\n0108" + b"1" * 400 + b"\r\n!!\r\n", "longer than"),
    (b"&&\r\n" + b"01081\r\n" * (MAX_FRAME_ITEMS + 1) + b"!!\r\n", "more than"),
])
def test_garbled_frame_is_reported_and_the_next_frame_recovers(bad: bytes, reason: str) -> None:
    p = WitsParser()
    ev = p.feed(bad + GOOD, RECV_NS)
    (g,) = garbled_of(ev)
    assert reason in g.reason
    assert frames_of(ev) == [WitsFrame((WitsItem("0108", 1.5),), RECV_NS, False)]
    assert p.stats.garbled == 1


def test_reset_reports_an_unfinished_frame() -> None:
    p = WitsParser()
    assert p.feed(b"&&\r\n01081\r\n0110") == []
    (g,) = p.reset()
    assert "no '!!'" in g.reason and p.buffered_bytes == 0 and not p.in_frame
    assert frames_of(p.feed(GOOD)) != []


def test_serialize_refuses_bad_codes_and_values() -> None:
    for items in ([WitsItem("108", 1.0)], [WitsItem("01a8", 1.0)], [WitsItem("0108", math.nan)],
                  [WitsItem("0108", -9999.0)], [WitsItem("0108", math.inf)]):
        with pytest.raises(ValueError):
            serialize(items)


def test_format_value_is_positional_and_exact() -> None:
    assert format_value(3650.4) == "3650.4"
    assert format_value(12.0) == "12"
    assert format_value(1e-7) == "0.0000001"
    assert format_value(None) == "-9999"
    assert format_value(8.4e-292) == "8.4e-292" and parse_value("8.4e-292") == 8.4e-292
    assert format_value(-1.7976931348623157e308) == "-1.7976931348623157e+308"


# -- bounds -------------------------------------------------------------------------------------

def test_stream_without_newline_keeps_memory_bounded_then_recovers() -> None:
    p = WitsParser()
    chunk = b"0" * 65536
    for _ in range(160):  # 10 MiB without a newline
        p.feed(chunk)
        assert p.buffered_bytes <= MAX_LINE_BYTES
    assert p.stats.oversized_lines == 1  # one long line, reported once
    ev = p.feed(b"\r\n" + GOOD)
    assert len(frames_of(ev)) == 1


def test_stream_without_end_marker_keeps_memory_bounded_then_recovers() -> None:
    p = WitsParser()
    p.feed(b"&&\r\n")
    chunk = b"01081.25\r\n" * 4096
    for _ in range(250):  # 10 MiB of items and no '!!'
        p.feed(chunk)
        assert p.pending_items <= MAX_FRAME_ITEMS and p.buffered_bytes <= MAX_LINE_BYTES
    ev = p.feed(b"!!\r\n" + GOOD)
    assert len(garbled_of(ev)) == 1 and len(frames_of(ev)) == 1


def test_binary_garbage_never_raises_and_stays_bounded() -> None:
    p = WitsParser()
    for _ in range(64):
        ev = p.feed(os.urandom(16384), RECV_NS)
        assert all(isinstance(e, (WitsFrame, Garbled)) for e in ev)
        assert p.buffered_bytes <= MAX_LINE_BYTES and p.pending_items <= MAX_FRAME_ITEMS
    assert frames_of(p.feed(b"\r\n" + GOOD)) != []


# -- properties -----------------------------------------------------------------------------------

NULLS = (-9999.0, -8888.0)
codes = st.from_regex(r"\A[0-9]{4}\Z", fullmatch=True)
values = st.one_of(
    st.none(),
    st.floats(allow_nan=False, allow_infinity=False).filter(lambda x: x not in NULLS),
    st.floats(-1e9, 1e9).map(lambda x: round(x, 6)).filter(lambda x: x not in NULLS),
    st.integers(-10**9, 10**9).map(float).filter(lambda x: x not in NULLS),
)
items = st.builds(WitsItem, codes, values)
frame_items = st.lists(items, min_size=0, max_size=30)


def _expected(its: list[WitsItem]) -> WitsFrame:
    """The frame a parser makes of these items (the time rule applied independently)."""
    return parse_all(serialize(its), receive_ns=RECV_NS)[0]


@settings(deadline=None)  # the machine is shared: no per-example time limit
@given(frame_items)
def test_frame_text_frame_is_identity(its: list[WitsItem]) -> None:
    (f,) = parse_all(serialize(its), receive_ns=RECV_NS)
    assert list(f.items) == its
    again = parse_all(serialize(f), receive_ns=RECV_NS)
    assert again == [f]


@settings(max_examples=200, deadline=None)
@given(st.lists(frame_items, min_size=1, max_size=8), st.data(), st.booleans(), st.booleans())
def test_any_cut_of_a_valid_stream_parses_to_the_same_frames(
        frames: list[list[WitsItem]], data: st.DataObject, lf_only: bool, blank_lines: bool) -> None:
    nl = b"\n" if lf_only else b"\r\n"
    stream = b"".join((nl if blank_lines else b"") + serialize(its, newline=nl) for its in frames)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=20)))
    p = WitsParser()
    out: list[WitsFrame | Garbled] = []
    prev = 0
    for c in [*cuts, len(stream)]:
        out += p.feed(stream[prev:c], RECV_NS)
        prev = c
    assert out == [_expected(its) for its in frames]
    assert [list(f.items) for f in frames_of(out)] == frames
    assert p.stats.garbled == 0 and p.buffered_bytes == 0


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=4096), st.lists(st.integers(1, 512), max_size=16))
def test_random_bytes_never_raise(blob: bytes, sizes: list[int]) -> None:
    p = WitsParser(known={"0108", "0116"}, max_line_bytes=64, max_frame_items=8)
    pos = 0
    for n in [*sizes, len(blob)]:
        ev = p.feed(blob[pos:pos + n], RECV_NS)
        pos += n
        assert all(isinstance(e, (WitsFrame, Garbled)) for e in ev)
        assert p.buffered_bytes <= 64 and p.pending_items <= 8
    p.reset()


@settings(max_examples=200, deadline=None)
@given(st.lists(frame_items, min_size=1, max_size=5), st.binary(max_size=200).filter(lambda b: b"&&" not in b
                                                                                     and b"!!" not in b))
def test_garbage_between_frames_does_not_lose_frames(frames: list[list[WitsItem]], junk: bytes) -> None:
    stream = b"".join(b"\r\n" + junk.replace(b"\n", b" ") + b"\r\n" + serialize(its) for its in frames)
    out = parse_all(stream, receive_ns=RECV_NS)
    assert [list(f.items) for f in out] == frames


# -- values: plain decimal only ---------------------------------------------------------------------

@pytest.mark.parametrize("text", ["1_5", "1_000.5", "inf", "-Infinity", "nan", "0x10", "1e5_0", "１５", "+-1",
                                  "1.2.3", "", " ", ".", "e5", "1e", "15kN", "1,5", "1e999"])
def test_values_in_python_float_syntax_are_refused(text: str) -> None:
    with pytest.raises(ValueError):
        parse_value(text)
    data = b"&&\r\n0116" + text.encode("utf-8") + b"\r\n!!\r\n"
    p = WitsParser()
    (g,) = garbled_of(p.feed(data, RECV_NS))
    assert "code 0116" in g.reason and p.stats.frames == 0


@pytest.mark.parametrize(("text", "value"), [("15", 15.0), ("-3.5", -3.5), (".5", 0.5), ("5.", 5.0),
                                             ("+7", 7.0), ("1E3", 1000.0), ("8.4e-292", 8.4e-292),
                                             (" 12.5\t", 12.5), ("-9999.00", None), ("-8888", None)])
def test_plain_decimals_are_read(text: str, value: float | None) -> None:
    assert parse_value(text) == value


PLAIN = set("0123456789+-.eE \t")


@settings(max_examples=2000, deadline=None)
@given(st.text(max_size=24))
def test_a_value_is_read_only_if_it_is_plain_decimal(text: str) -> None:
    try:
        v = parse_value(text)
    except ValueError:
        return
    assert set(text) <= PLAIN and "_" not in text
    assert v is None or (math.isfinite(v) and v == float(text))


@settings(max_examples=1000, deadline=None)
@given(st.from_regex(r"\A[+-]?[0-9]{1,12}(\.[0-9]{0,8})?\Z"), st.integers(0, 11))
def test_an_underscore_anywhere_in_a_decimal_is_refused(text: str, at: int) -> None:
    assert parse_value(text) == (None if float(text) in (-9999.0, -8888.0) else float(text))
    k = min(at, len(text) - 1) + 1 if len(text) > 1 else 1
    with pytest.raises(ValueError):
        parse_value(text[:k] + "_" + text[k:])


@settings(max_examples=500, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False).filter(lambda x: x not in (-9999.0, -8888.0)))
def test_every_finite_value_is_written_as_a_plain_decimal_that_reads_back(x: float) -> None:
    assert parse_value(format_value(x)) == x
