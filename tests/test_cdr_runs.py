"""The struct-run encoder and the flat decoder against mcap-ros2-support, by property.

The encoder packs runs of primitive fields with one struct call per start phase; strings
before a run move the phase, so the properties vary the strings. The flat decoder (the
replay's fast path for input messages) must decode exactly what mcap-ros2-support decodes,
and on malformed bytes raise only ``struct.error``/``UnicodeDecodeError`` (the replay then
falls back to the generic decoder).
"""

from __future__ import annotations

import struct
import types
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from bha_advisor.bag.bags import schema_text
from bha_advisor.msgs.cdr import compile_encoder, compile_flat_decoder
from bha_advisor.msgs.messages import (
    ADVISORY_TYPE,
    CONTINUOUS_TYPE,
    INPUT_TOPICS,
    STEERING_TYPE,
    SURVEY_TYPE,
    WOB_TYPE,
    continuous_from_msg,
    sample_decoder,
    steering_from_msg,
    survey_from_msg,
    wob_from_msg,
)

FROM_MSG = {WOB_TYPE: wob_from_msg, STEERING_TYPE: steering_from_msg, SURVEY_TYPE: survey_from_msg,
            CONTINUOUS_TYPE: continuous_from_msg}
FIELDS = {WOB_TYPE: ("wob_n", "bit_depth_m"), STEERING_TYPE: ("force_n", "toolface_rad"),
          SURVEY_TYPE: ("md_m", "inclination_rad", "azimuth_rad"),
          CONTINUOUS_TYPE: ("md_m", "inclination_rad", "azimuth_rad")}
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
texts = st.text(max_size=12)  # unicode, so the byte length (and the phase after it) varies
secs = st.integers(-(2**31), 2**31 - 1)
nsecs = st.integers(0, 2**32 - 1)


def _bits(x: Any) -> Any:
    """Floats compared by their bits (NaN equals NaN), other values as they are."""
    return struct.pack("<d", x) if isinstance(x, float) else x


def _key(sample: Any) -> tuple[Any, ...]:
    return tuple(_bits(getattr(sample, f)) for f in sample.__slots__)


@st.composite
def input_messages(draw: st.DrawFn) -> tuple[str, dict[str, Any]]:
    type_name = draw(st.sampled_from(sorted(INPUT_TOPICS)))
    d: dict[str, Any] = {"header": {"stamp": {"sec": draw(secs), "nanosec": draw(nsecs)},
                                    "frame_id": draw(texts)}}
    for f in FIELDS[type_name]:
        d[f] = draw(floats)
    return type_name, d


@settings(max_examples=300, deadline=None)
@given(input_messages())
def test_fast_sample_decoder_equals_the_generic_decoder(msg: tuple[str, dict[str, Any]]) -> None:
    type_name, d = msg
    text = schema_text(type_name)
    data = compile_encoder(type_name, text)(d)
    assert data == serialize_dynamic(type_name, text)[type_name](d)
    fast = sample_decoder(type_name, text)
    assert fast is not None
    generic = FROM_MSG[type_name](generate_dynamic(type_name, text)[type_name](data))
    assert _key(fast(data)) == _key(generic)


@settings(max_examples=300, deadline=None)
@given(input_messages(), st.data())
def test_fast_decoder_on_damaged_bytes_raises_cleanly_or_agrees(msg: tuple[str, dict[str, Any]],
                                                                data: st.DataObject) -> None:
    type_name, d = msg
    text = schema_text(type_name)
    good = bytearray(compile_encoder(type_name, text)(d))
    cut = data.draw(st.integers(0, len(good)))
    flips = data.draw(st.lists(st.tuples(st.integers(0, max(len(good) - 1, 0)), st.integers(0, 255)),
                               max_size=3))
    bad = good[:cut]
    for i, b in flips:
        if i < len(bad):
            bad[i] = b
    fast = sample_decoder(type_name, text)
    assert fast is not None
    try:
        got = fast(bytes(bad))
    except (struct.error, UnicodeDecodeError):
        return  # the replay falls back to the generic decoder, whose behaviour stays
    want = FROM_MSG[type_name](generate_dynamic(type_name, text)[type_name](bytes(bad)))
    assert _key(got) == _key(want)


def test_flat_decoder_refuses_arrays_and_unexpected_layouts() -> None:
    assert compile_flat_decoder(ADVISORY_TYPE, schema_text(ADVISORY_TYPE)) is None  # string[] reasons
    extra = schema_text(WOB_TYPE).replace("float64 bit_depth_m", "float64 bit_depth_m\nfloat64 extra_n")
    assert "extra_n" in extra and sample_decoder(WOB_TYPE, extra) is None
    assert sample_decoder("std_msgs/msg/String", "string data\n") is None


@st.composite
def advisory_like(draw: st.DrawFn) -> dict[str, Any]:
    """Every field of an Advisory with random values of its type, strings of random length."""
    d: dict[str, Any] = {"header": {"stamp": {"sec": draw(secs), "nanosec": draw(nsecs)},
                                    "frame_id": draw(texts)}}
    for line in schema_text(ADVISORY_TYPE).split("=" * 80)[0].splitlines():
        parts = line.split("#", 1)[0].split()
        if len(parts) != 2 or "=" in parts[1] or parts[1] == "header":
            continue
        ftype, name = parts
        if ftype == "float64":
            d[name] = draw(floats)
        elif ftype == "string":
            d[name] = draw(texts)
        elif ftype == "string[]":
            d[name] = draw(st.lists(texts, max_size=4))
        elif ftype == "bool":
            d[name] = draw(st.booleans())
        elif ftype == "uint8":
            d[name] = draw(st.integers(0, 255))
        elif ftype == "uint32":
            d[name] = draw(st.integers(0, 2**32 - 1))
        elif ftype == "builtin_interfaces/Time":
            d[name] = {"sec": draw(secs), "nanosec": draw(nsecs)}
        else:
            raise AssertionError(f"field type {ftype} not covered by the strategy")
    return d


def _as_object(v: Any) -> Any:
    if isinstance(v, dict):
        return types.SimpleNamespace(**{k: _as_object(x) for k, x in v.items()})
    return v


@settings(max_examples=200, deadline=None)
@given(advisory_like(), st.sampled_from(["dict", "object", "mixed"]), st.booleans())
def test_struct_run_encoder_equals_mcap_ros2(d: dict[str, Any], shape: str, int_as_float: bool) -> None:
    text = schema_text(ADVISORY_TYPE)
    ref = serialize_dynamic(ADVISORY_TYPE, text)[ADVISORY_TYPE](d)
    if int_as_float:  # an int field given as a float: converted as the field-by-field writer did
        d = {**d, "status": float(d["status"]), "region": float(d["region"])}
    value: Any = d
    if shape == "object":
        value = _as_object(d)
    elif shape == "mixed":
        value = {**d, "header": _as_object(d["header"])}
    assert compile_encoder(ADVISORY_TYPE, text)(value) == ref
