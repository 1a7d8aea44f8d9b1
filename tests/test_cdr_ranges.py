"""The CDR encoder's range checks: a value that does not fit its field is a named error."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.bag.bags import decode, encode
from bha_advisor.msgs.cdr import EncodeError
from bha_advisor.msgs.messages import WOB_TYPE

INT32 = (-(2**31), 2**31 - 1)
UINT32 = (0, 2**32 - 1)


def _wob(sec: int, nanosec: int, frame: str = "") -> dict[str, object]:
    return {"header": {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame}, "wob_n": 1.0,
            "bit_depth_m": 2.0}


@pytest.mark.parametrize(("sec", "nanosec", "field"), [
    (2**31, 0, "header.stamp.sec"),
    (-(2**31) - 1, 0, "header.stamp.sec"),
    (0, -1, "header.stamp.nanosec"),
    (0, 2**32, "header.stamp.nanosec"),
])
def test_out_of_range_time_fields_name_the_field(sec: int, nanosec: int, field: str) -> None:
    with pytest.raises(EncodeError, match=rf"field {field} = -?\d+: does not fit"):
        encode(WOB_TYPE, _wob(sec, nanosec))


def test_a_string_that_is_not_utf8_encodable_names_the_field() -> None:
    with pytest.raises(EncodeError, match=r"field header\.frame_id"):
        encode(WOB_TYPE, _wob(0, 0, "bad \udcff surrogate"))


@settings(max_examples=300, deadline=None)
@given(sec=st.integers(-(2**33), 2**33), nanosec=st.integers(-(2**33), 2**33))
def test_generated_stamps_encode_exactly_when_they_fit(sec: int, nanosec: int) -> None:
    fits = INT32[0] <= sec <= INT32[1] and UINT32[0] <= nanosec <= UINT32[1]
    if fits:
        m = decode(WOB_TYPE, encode(WOB_TYPE, _wob(sec, nanosec)))
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (sec, nanosec)
    else:
        with pytest.raises(EncodeError) as info:
            encode(WOB_TYPE, _wob(sec, nanosec))
        bad = "header.stamp.sec" if not INT32[0] <= sec <= INT32[1] else "header.stamp.nanosec"
        assert info.value.path == bad
