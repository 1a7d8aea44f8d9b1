"""Duck-typed message -> sample conversions, shared by the node and the bag reader.

They read attributes only, so they take rclpy messages and the objects decoded from MCAP
alike, and import nothing from ROS.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
from collections.abc import Callable
from typing import Any

from bha_advisor.msgs.cdr import compile_flat_decoder
from bha_advisor.msgs.fields import SCALAR, leaves, message_fields
from bha_advisor.twin.advisor import Advisory, SteeringSample, SurveySample, WobSample
from bha_advisor.twin.calibration_names import PARAMETER_NAMES
from bha_advisor.twin.columns import AdvisoryRecord, advisory_record
from bha_advisor.twin.samples_continuous import ContinuousInclinationSample
from bha_advisor.units import NS_PER_S

WOB_TYPE = "bha_advisor_msgs/msg/WeightOnBit"
STEERING_TYPE = "bha_advisor_msgs/msg/SteeringCommand"
SURVEY_TYPE = "bha_advisor_msgs/msg/SurveyStation"
CONTINUOUS_TYPE = "bha_advisor_msgs/msg/ContinuousInclination"
ADVISORY_TYPE = "bha_advisor_msgs/msg/Advisory"
# The topics of the inputs in the bundled bags (the node's defaults, absolute).
INPUT_TOPICS = {WOB_TYPE: "/wob", STEERING_TYPE: "/rss_command", SURVEY_TYPE: "/survey",
                CONTINUOUS_TYPE: "/continuous_inclination"}


INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


def stamp_ns(t: Any) -> int:
    """A builtin_interfaces/Time as integer nanoseconds (sec may be negative)."""
    return int(t.sec) * NS_PER_S + int(t.nanosec)


def stamp_problem(t: Any, topic: str) -> str:
    """Why a header stamp is not a valid builtin_interfaces/Time ("" if it is).

    ``nanosec`` must be below 1e9 (else the stamp shifts by seconds) and ``sec`` an int32.
    """
    return stamp_parts_problem(int(t.sec), int(t.nanosec), topic)


def stamp_parts_problem(sec: int, nsec: int, topic: str) -> str:
    """:func:`stamp_problem` of the two fields as integers."""
    if not 0 <= nsec < NS_PER_S:
        return f"{topic}.header.stamp.nanosec={nsec} is outside [0, 999999999]"
    if not INT32_MIN <= sec <= INT32_MAX:
        return f"{topic}.header.stamp.sec={sec} is outside the int32 range"
    return ""


def wob_from_msg(m: Any) -> WobSample:
    t = m.header.stamp
    return WobSample(stamp_ns(t), float(m.wob_n), float(m.bit_depth_m), stamp_problem(t, "wob"))


def steering_from_msg(m: Any) -> SteeringSample:
    t = m.header.stamp
    return SteeringSample(stamp_ns(t), float(m.force_n), float(m.toolface_rad), stamp_problem(t, "steering"))


def survey_from_msg(m: Any) -> SurveySample:
    t = m.header.stamp
    return SurveySample(stamp_ns(t), float(m.md_m), float(m.inclination_rad), float(m.azimuth_rad),
                        stamp_problem(t, "survey"))


def continuous_from_msg(m: Any) -> ContinuousInclinationSample:
    t = m.header.stamp
    return ContinuousInclinationSample(stamp_ns(t), float(m.md_m), float(m.inclination_rad),
                                       float(m.azimuth_rad), stamp_problem(t, "continuous_inclination"))


_SAMPLES: dict[str, tuple[Callable[..., Any], str]] = {
    # input type: (its sample class, the label of its stamp problems)
    WOB_TYPE: (WobSample, "wob"),
    STEERING_TYPE: (SteeringSample, "steering"),
    SURVEY_TYPE: (SurveySample, "survey"),
    CONTINUOUS_TYPE: (ContinuousInclinationSample, "continuous_inclination"),
}


@functools.cache
def _sample_maker(type_name: str) -> tuple[tuple[str, ...], Callable[[tuple[Any, ...]], Any]]:
    """The leaves of an input message as msg_defs/ defines it, and the sample made from them.

    The sample's fields between ``stamp_ns`` and ``stamp_problem`` are message fields of the
    same names (as ``wob_from_msg`` and the others read them).
    """
    cls, label = _SAMPLES[type_name]
    paths = tuple(leaf.name for leaf in leaves(message_fields(type_name)))
    sec, nsec = paths.index("header.stamp.sec"), paths.index("header.stamp.nanosec")
    names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    at = [paths.index(n) for n in names[1:-1]]
    values: Callable[[tuple[Any, ...]], Any] = (operator.itemgetter(*at) if len(at) > 1
                                                 else lambda t: (t[at[0]],))

    def make(t: tuple[Any, ...]) -> Any:
        s, ns = t[sec], t[nsec]
        return cls(s * NS_PER_S + ns, *values(t), stamp_parts_problem(s, ns, label))

    return paths, make


def sample_decoder(type_name: str, schema: str) -> Callable[[bytes], Any] | None:
    """A fast CDR bytes -> sample decoder for an input type whose bag schema has exactly the
    fields of its msg_defs/ definition (else None: decode the message and use ``*_from_msg``).

    It raises ``struct.error``/``UnicodeDecodeError`` on malformed bytes; the caller then
    falls back to the generic decoder, so errors stay the generic decoder's.
    """
    if type_name not in _SAMPLES:
        return None
    paths, make = _sample_maker(type_name)
    flat = compile_flat_decoder(type_name, schema)
    if flat is None or flat.paths != paths:
        return None
    dec = flat.decode

    def decode_sample(data: bytes) -> Any:
        return make(dec(data))

    return decode_sample


def header_dict(stamp: int, frame_id: str = "") -> dict[str, Any]:
    sec, nsec = divmod(int(stamp), NS_PER_S)
    return {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame_id}


InputSample = WobSample | SteeringSample | SurveySample | ContinuousInclinationSample


def sample_to_dict(s: InputSample) -> tuple[str, dict[str, Any]]:
    """(type name, message as a dict) for writing a sample into a bag."""
    if isinstance(s, WobSample):
        return WOB_TYPE, {"header": header_dict(s.stamp_ns), "wob_n": float(s.wob_n),
                          "bit_depth_m": float(s.bit_depth_m)}
    if isinstance(s, SteeringSample):
        return STEERING_TYPE, {"header": header_dict(s.stamp_ns), "force_n": float(s.force_n),
                               "toolface_rad": float(s.toolface_rad)}
    if isinstance(s, ContinuousInclinationSample):
        return CONTINUOUS_TYPE, {"header": header_dict(s.stamp_ns), "md_m": float(s.md_m),
                                 "inclination_rad": float(s.inclination_rad),
                                 "azimuth_rad": float(s.azimuth_rad)}
    return SURVEY_TYPE, {"header": header_dict(s.stamp_ns), "md_m": float(s.md_m),
                         "inclination_rad": float(s.inclination_rad), "azimuth_rad": float(s.azimuth_rad)}


def time_dict(ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(ns), NS_PER_S)
    return {"sec": sec, "nanosec": nsec}


TIME_TYPE = "builtin_interfaces/Time"


@functools.cache
def _advisory_plan() -> tuple[tuple[str, ...], Callable[[Any], Any], tuple[str, ...], tuple[str, ...]]:
    """The Advisory fields but the header (the table), one getter of them all from a record,
    and the names of the Time fields and of the arrays among them."""
    fields = [f for f in message_fields(ADVISORY_TYPE) if f.name != "header"]
    names = tuple(f.name for f in fields)
    times = tuple(f.name for f in fields if f.type == TIME_TYPE)
    arrays = tuple(f.name for f in fields if f.array != SCALAR)
    return names, operator.attrgetter(*names), times, arrays


def record_fields(r: AdvisoryRecord) -> dict[str, Any]:
    """The fields of bha_advisor_msgs/Advisory for an advisory record, as plain values.

    The header and the stamps are dicts (``header_dict``, ``time_dict``), the reasons a list;
    the field names are the message's (:mod:`bha_advisor.msgs.fields`), in its order.
    """
    names, values, times, arrays = _advisory_plan()
    out: dict[str, Any] = {"header": header_dict(r.stamp_ns)}
    out.update(zip(names, values(r), strict=True))
    for name in times:
        out[name] = time_dict(out[name])
    for name in arrays:
        out[name] = list(out[name])
    return out


def advisory_fields(a: Advisory) -> dict[str, Any]:
    """The fields of bha_advisor_msgs/Advisory for an Advisory (:func:`record_fields` of its record).

    Every float field is a float (never an int), and unknown values are NaN.
    ``ros_convert.advisory_to_msg`` and the bag writer both use it.
    """
    return record_fields(advisory_record(a))


def calibration_fields(state: Any, mode: str, assembly_hash: str, state_path: str = "",
                       load_error: str = "", last_status: str = "", last_reason: str = "",
                       stamp_ns: int = 0) -> dict[str, Any]:
    """The fields of bha_advisor_msgs/CalibrationState for a CalibrationState."""
    nan = math.nan
    st = state.last_station
    return {
        "header": header_dict(stamp_ns),
        "mode": mode,
        "names": list(PARAMETER_NAMES),
        "values": [float(v) for v in state.values()],
        "sigmas": [float(v) for v in state.sigmas()],
        "covariance": [float(v) for v in state.covariance.ravel()],
        "md_m": float(state.md_m),
        "last_station_md_m": float(st.md_m) if st else nan,
        "last_station_inclination_rad": float(st.inclination_rad) if st else nan,
        "last_station_azimuth_rad": float(st.azimuth_rad) if st else nan,
        "last_station_stamp": time_dict(st.stamp_ns if st else 0),
        "updates": int(state.updates),
        "outliers": int(state.outliers),
        "approximate": int(state.approximate),
        "skipped": int(state.skipped),
        "last_status": last_status,
        "last_reason": last_reason,
        "assembly_hash": assembly_hash,
        "state_path": state_path,
        "load_error": load_error,
    }
