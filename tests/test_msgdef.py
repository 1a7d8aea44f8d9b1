"""The one .msg parser: real message files, the flags tied to Advisory.msg, and generated texts."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.bag.bags import schema_text
from bha_advisor.msgs.fields import parse_schema
from bha_advisor.msgs.msgdef import (
    MsgConstant,
    MsgDefinitionError,
    MsgField,
    base_type,
    is_primitive,
    parse_msg,
)
from bha_advisor.twin.advisor import AdvisoryFlag, Status

MSG_DIR = Path(__file__).resolve().parents[1] / "msg_defs"
ADVISORY_MSG = MSG_DIR / "bha_advisor_msgs" / "msg" / "Advisory.msg"
ALL_MSGS = sorted(MSG_DIR.rglob("*.msg"))


def test_advisory_flag_equals_the_flag_constants_of_advisory_msg() -> None:
    """Every FLAG_X of Advisory.msg is AdvisoryFlag.X with the same value, and the other way round."""
    consts = parse_msg(ADVISORY_MSG.read_text(encoding="utf-8")).constant_values()
    flags = {name.removeprefix("FLAG_"): v for name, v in consts.items() if name.startswith("FLAG_")}
    python = {f.name: int(f.value) for f in AdvisoryFlag if f.value}
    assert flags == python
    assert len(set(flags.values())) == len(flags)  # one bit each
    assert all(v & (v - 1) == 0 for v in flags.values() if isinstance(v, int))


def test_status_equals_the_status_constants_of_advisory_msg() -> None:
    consts = parse_msg(ADVISORY_MSG.read_text(encoding="utf-8")).constant_values()
    status = {name.removeprefix("STATUS_"): v for name, v in consts.items() if name.startswith("STATUS_")}
    assert status == {s.name: int(s.value) for s in Status}


@pytest.mark.parametrize("path", ALL_MSGS, ids=lambda p: f"{p.parent.parent.name}/{p.stem}")
def test_every_shipped_msg_parses(path: Path) -> None:
    d = parse_msg(path.read_text(encoding="utf-8"))
    assert d.fields or d.constants
    assert len({f.name for f in d.fields}) == len(d.fields)


def test_cdr_and_bag_schema_read_the_same_fields() -> None:
    """The CDR encoder's view of a bag schema is the parser's fields of each section."""
    for type_name in ("bha_advisor_msgs/msg/Advisory", "bha_advisor_msgs/msg/WeightOnBit"):
        schema = parse_schema(type_name, schema_text(type_name))
        own = parse_msg((MSG_DIR / "bha_advisor_msgs" / "msg" / f"{type_name.rsplit('/', 1)[1]}.msg")
                        .read_text(encoding="utf-8"))
        assert schema[type_name.replace("/msg/", "/")] == [(f.type, f.name) for f in own.fields]
        assert "std_msgs/Header" in schema and "builtin_interfaces/Time" in schema


@pytest.mark.parametrize(("line", "want"), [
    ("float64 x", MsgField("float64", "x")),
    ("string<=8[<=3] names  # comment", MsgField("string<=8[<=3]", "names")),
    ("int32 count 7", MsgField("int32", "count", "7")),
    ('string s "a=b"', MsgField("string", "s", '"a=b"')),
    ("builtin_interfaces/Time stamp", MsgField("builtin_interfaces/Time", "stamp")),
    ("uint32 FLAG_A=65536", MsgConstant("uint32", "FLAG_A", "65536")),
    ("int8 NEG = -3", MsgConstant("int8", "NEG", "-3")),
    ("string HASH='a#b'  # comment", MsgConstant("string", "HASH", "'a#b'  # comment")),
])
def test_lines(line: str, want: MsgField | MsgConstant) -> None:
    d = parse_msg(line)
    assert (d.fields + d.constants) == (want,)  # type: ignore[operator]


def test_parsed_constant_values() -> None:
    d = parse_msg("uint32 A=0x10\nint8 B=-3\nfloat64 C=2.5\nbool D=true\nstring E='hi'\n")
    assert d.constant_values() == {"A": 16, "B": -3, "C": 2.5, "D": True, "E": "hi"}


@pytest.mark.parametrize("bad", ["float64", "float64 1x", "float64 X=", "[] x", "int32 X-1=3"])
def test_bad_lines_name_the_line(bad: str) -> None:
    with pytest.raises(MsgDefinitionError, match="line 2"):
        parse_msg("# header\n" + bad)


def test_types() -> None:
    assert base_type("string<=8[<=3]") == "string" and base_type("Time[]") == "Time"
    assert is_primitive("uint8[16]") and not is_primitive("std_msgs/Header")


NAMES = st.from_regex(r"[a-z][a-z0-9_]{0,10}", fullmatch=True)
TYPES = st.sampled_from(["bool", "float64", "int32", "uint8[]", "string", "string<=8", "float32[3]",
                         "builtin_interfaces/Time", "Header", "int64[<=4]"])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(TYPES, NAMES, st.sampled_from(["", "  # a note", " # x=1"])), max_size=12,
                unique_by=lambda t: t[1]),
       st.lists(st.tuples(st.sampled_from(["uint32", "int8", "float64"]),
                          st.from_regex(r"[A-Z][A-Z0-9_]{0,10}", fullmatch=True), st.integers(0, 100)),
                max_size=5, unique_by=lambda t: t[1]))
def test_generated_definitions_round_trip(fields: list[tuple[str, str, str]],
                                          consts: list[tuple[str, str, int]]) -> None:
    lines = [f"{t} {n}{c}" for t, n, c in fields] + [f"{t} {n}={v}" for t, n, v in consts]
    d = parse_msg("\n".join(lines))
    assert [(f.type, f.name) for f in d.fields] == [(t, n) for t, n, _ in fields]
    assert d.constant_values() == {n: (float(v) if t == "float64" else v) for t, n, v in consts}


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=200))
def test_any_text_parses_or_names_the_line(text: str) -> None:
    try:
        parse_msg(text)
    except MsgDefinitionError as exc:
        assert str(exc).startswith("line ")
