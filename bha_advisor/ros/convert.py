"""Thin conversions between ROS messages and the pure dataclasses (ROS-facing layer)."""

from __future__ import annotations

from typing import Any

from bha_advisor_msgs.msg import Advisory as AdvisoryMsg
from bha_advisor_msgs.msg import SteeringCommand, SurveyStation, WeightOnBit
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from bha_advisor.msgs.messages import (
    advisory_fields,
    sample_to_dict,
    stamp_ns,
    steering_from_msg,
    survey_from_msg,
    wob_from_msg,
)
from bha_advisor.twin.advisor import Advisory, SteeringSample, SurveySample, WobSample
from bha_advisor.units import NS_PER_S

__all__ = ["advisory_to_msg", "diagnostics_msg", "stamp_ns", "steering_from_msg", "steering_to_msg",
           "survey_from_msg", "survey_to_msg", "time_msg", "wob_from_msg", "wob_to_msg"]
DIAGNOSTIC_NAME = "bha_advisor: advisory"
HARDWARE_ID = "bha_advisor"


def time_msg(ns: int) -> Time:
    """Integer nanoseconds as builtin_interfaces/Time."""
    sec, nsec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nsec)


def msg_from_fields(cls: Any, fields: dict[str, Any], frame_id: str = "") -> Any:
    """A generated message of ``cls`` from plain fields (as :mod:`messages` builds them).

    Nested dicts are the header and builtin_interfaces/Time stamps. The fields are plain
    floats (never ints): the generated C converter aborts the process on an int in a float64
    field.
    """
    m = cls()
    for name, value in fields.items():
        if name == "header":
            m.header.stamp = Time(**value["stamp"])
            m.header.frame_id = frame_id or value.get("frame_id", "")
        elif isinstance(value, dict):
            setattr(m, name, Time(**value))
        else:
            setattr(m, name, value)
    return m


def wob_to_msg(s: WobSample, frame_id: str = "") -> WeightOnBit:
    return msg_from_fields(WeightOnBit, sample_to_dict(s)[1], frame_id)


def steering_to_msg(s: SteeringSample, frame_id: str = "") -> SteeringCommand:
    return msg_from_fields(SteeringCommand, sample_to_dict(s)[1], frame_id)


def survey_to_msg(s: SurveySample, frame_id: str = "") -> SurveyStation:
    return msg_from_fields(SurveyStation, sample_to_dict(s)[1], frame_id)


def advisory_to_msg(a: Advisory, frame_id: str = "") -> AdvisoryMsg:
    """The Advisory message of an advisory, from :func:`messages.advisory_fields`."""
    return msg_from_fields(AdvisoryMsg, advisory_fields(a), frame_id)


def diagnostics_msg(a: Advisory, now: Time, counters: dict[str, tuple[int, int]],
                    extra: dict[str, str] | None = None) -> DiagnosticArray:
    """A DiagnosticArray with one status: the advisory's level, summary and reasons."""
    st = DiagnosticStatus()
    st.level = bytes([int(a.status)])
    st.name = DIAGNOSTIC_NAME
    st.hardware_id = HARDWARE_ID
    p = a.prediction
    if p is not None:
        st.message = (f"{p.tendency} {p.build_rate_deg_per_30m:+.4f} deg/30 m"
                      + (f"; {len(a.reasons)} warning(s)" if a.reasons else ""))
    else:
        st.message = "no prediction: " + "; ".join(a.reasons)
    values = [KeyValue(key="validity_mask", value=str(int(a.flags))),
              KeyValue(key="formulation", value=a.formulation)]
    values += [KeyValue(key=f"reason[{k}]", value=r) for k, r in enumerate(a.reasons)]
    if a.steering is not None:
        values.append(KeyValue(key="recommended_force_n", value=f"{a.steering.force_n:.1f}"))
    for name, (received, rejected) in counters.items():
        values.append(KeyValue(key=f"{name}.received", value=str(received)))
        values.append(KeyValue(key=f"{name}.rejected", value=str(rejected)))
    for k, v in (extra or {}).items():
        values.append(KeyValue(key=k, value=v))
    st.values = values
    arr = DiagnosticArray()
    arr.header.stamp = now
    arr.status = [st]
    return arr
