"""The field tables generated from msg_defs/: against rosbags' parser, the twin's record, generated texts."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.typesys import get_types_from_msg
from rosbags.typesys.base import Nodetype

from bha_advisor.msgs.fields import (
    BOUNDED,
    FIXED,
    SCALAR,
    SEPARATOR,
    SEQUENCE,
    Field,
    MessageDefinitionError,
    leaves,
    message_fields,
    schema_text,
    short_type,
)
from bha_advisor.msgs.messages import ADVISORY_TYPE, advisory_fields
from bha_advisor.twin import columns
from bha_advisor.twin.columns import AdvisoryRecord

MSG_DIR = Path(__file__).resolve().parents[1] / "msg_defs"
TYPES = sorted(f"{p.parents[1].name}/msg/{p.stem}" for p in MSG_DIR.rglob("*.msg"))


def _rosbags_fields(type_name: str) -> list[tuple[str, str, str, int | None]]:
    """(name, element type, array kind, length) of a type's fields as rosbags parses the schema."""
    types: dict[str, Any] = {}
    text = schema_text(type_name)
    for k, section in enumerate(text.split(SEPARATOR + "\n")):
        name = type_name if k == 0 else section.splitlines()[0].removeprefix("MSG: ").strip()
        body = section if k == 0 else "\n".join(section.splitlines()[1:])
        types.update(get_types_from_msg(body, name if "/msg/" in name else name.replace("/", "/msg/")))
    out = []
    for fname, (node, detail) in types[type_name][1]:
        array, length = SCALAR, None
        if node == Nodetype.ARRAY:
            (node, detail), length = detail
            array = FIXED
        elif node == Nodetype.SEQUENCE:
            (node, detail), bound = detail
            array, length = (BOUNDED, bound) if bound else (SEQUENCE, None)
        elem = detail[0] if node == Nodetype.BASE else short_type(detail)
        out.append((fname, elem, array, length))
    return out


@pytest.mark.parametrize("type_name", TYPES)
def test_every_message_table_equals_rosbags_parse(type_name: str) -> None:
    """Each .msg of msg_defs/: our field names, element types and array kinds equal rosbags'."""
    ours = [(f.name, f.type, f.array, f.length) for f in message_fields(type_name)]
    assert ours and ours == _rosbags_fields(type_name)


_TYPE_OF = {"float64": "float", "uint8": "UInt8", "uint32": "UInt32", "bool": "bool", "string": "str"}


def test_the_twins_advisory_record_is_the_messages_fields_name_by_name_and_type_by_type() -> None:
    fields = message_fields(ADVISORY_TYPE)
    want = []
    for f in fields:
        if f.name == "header":
            want.append(("stamp_ns", "StampNs"))
        elif f.type == "builtin_interfaces/Time":
            want.append((f.name, "StampNs"))
        elif f.array == SEQUENCE and f.type == "string":
            want.append((f.name, "tuple[str, ...]"))
        else:
            assert f.array == SCALAR, f
            want.append((f.name, _TYPE_OF[f.type]))
    assert [(f.name, f.type) for f in dataclasses.fields(AdvisoryRecord)] == want
    # the column groups are the record's fields: every message field but the header, once
    grouped = (*columns.ADVISORY_FLOAT, *columns.ADVISORY_UINT8, *columns.ADVISORY_UINT32,
               *columns.ADVISORY_BOOL, *columns.ADVISORY_STAMPS, *columns.ADVISORY_STRINGS)
    assert sorted(grouped) == sorted(f.name for f in fields if f.name not in ("header", "reasons"))


def test_advisory_fields_name_every_message_field_in_order() -> None:
    from bha_advisor.twin.advisor import Advisory, AdvisoryFlag, InputsUsed, Status

    a = Advisory(stamp_ns=5, status=Status.WARN, flags=AdvisoryFlag.NO_PREDICTION, reasons=("x",),
                 formulation="f", upper="u", target_build_rate_deg_per_30m=1.0, actuator_force_max_n=2.0,
                 inputs=InputsUsed(None, None, None))
    d = advisory_fields(a)
    assert list(d) == [f.name for f in message_fields(ADVISORY_TYPE)]
    assert d["header"] == {"stamp": {"sec": 0, "nanosec": 5}, "frame_id": ""}
    assert d["status"] == 1 and d["validity_mask"] == int(AdvisoryFlag.NO_PREDICTION)
    assert d["reasons"] == ["x"]
    assert d["wob_stamp"] == {"sec": 0, "nanosec": 0} and math.isnan(d["wob_n"])
    assert d["calibration_mode"] == "off" and math.isnan(d["calibration_steering_gain_sigma"])
    floats = [f.name for f in message_fields(ADVISORY_TYPE) if f.type == "float64"]
    assert all(type(d[n]) is float for n in floats)


def test_leaves_flatten_nested_messages_and_refuse_arrays_of_messages() -> None:
    wob = leaves(message_fields("bha_advisor_msgs/msg/WeightOnBit"))
    assert [lf.name for lf in wob] == ["header.stamp.sec", "header.stamp.nanosec", "header.frame_id", "wob_n",
                                       "bit_depth_m"]
    assert [lf.type for lf in wob] == ["int32", "uint32", "string", "float64", "float64"]
    text = "pkg/Inner[] items\n" + SEPARATOR + "\nMSG: pkg/Inner\nfloat64 x\n"
    assert message_fields("pkg/msg/Outer", text)[0].fields == (Field("x", "float64"),)
    with pytest.raises(MessageDefinitionError, match="array of pkg/Inner"):
        leaves(message_fields("pkg/msg/Outer", text))
    with pytest.raises(MessageDefinitionError, match="no definition of pkg/Missing"):
        message_fields("pkg/msg/Outer", "Missing m\n")
    with pytest.raises(MessageDefinitionError, match="contains itself"):
        message_fields("pkg/msg/Loop", "Loop inner\n" + SEPARATOR + "\nMSG: pkg/Loop\nLoop inner\n")


_PRIMS = ["bool", "byte", "uint8", "int16", "uint32", "int64", "float32", "float64", "string"]
_name = st.from_regex(r"[a-z][a-z0-9_]{0,8}", fullmatch=True)
_array = st.sampled_from([(SCALAR, None), (FIXED, 3), (BOUNDED, 5), (SEQUENCE, None)])


def _suffix(array: str, n: int | None) -> str:
    return {SCALAR: "", FIXED: f"[{n}]", BOUNDED: f"[<={n}]", SEQUENCE: "[]"}[array]


@settings(max_examples=60, deadline=None)
@given(outer=st.lists(st.tuples(_name, st.sampled_from([*_PRIMS, "Inner"]), _array), min_size=1, max_size=8,
                      unique_by=lambda t: t[0]),
       inner=st.lists(st.tuples(_name, st.sampled_from(_PRIMS)), min_size=1, max_size=4,
                      unique_by=lambda t: t[0]))
def test_generated_schemas_give_the_fields_written(outer: list[tuple[str, str, tuple[str, int | None]]],
                                                   inner: list[tuple[str, str]]) -> None:
    """A generated schema text (fields, arrays, a nested type, a constant): the table is what was written."""
    body = "\n".join(f"{t}{_suffix(*a)} {n}" for n, t, a in outer)
    inner_body = "\n".join(f"{t} {n}" for n, t in inner) + "\nint32 LIMIT=3  # a constant is not a field"
    text = f"# a comment\n{body}\n{SEPARATOR}\nMSG: gen/Inner\n{inner_body}\n"
    got = message_fields("gen/msg/Outer", text)
    inner_fields = tuple(Field(n, t) for n, t in inner)
    want = tuple(Field(n, "gen/Inner" if t == "Inner" else t, a, ln, inner_fields if t == "Inner" else ())
                 for n, t, (a, ln) in outer)
    assert got == want
    if all(a == SCALAR or t != "Inner" for _, t, (a, _) in outer):
        flat = leaves(got)
        assert len(flat) == sum(len(inner) if t == "Inner" else 1 for _, t, _ in outer)
