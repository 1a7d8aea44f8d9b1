"""Thin conversions between ROS messages and the pure dataclasses (ROS-facing layer)."""

from __future__ import annotations

import math

from bha_advisor_msgs.msg import Advisory as AdvisoryMsg
from bha_advisor_msgs.msg import SteeringCommand, SurveyStation, WeightOnBit
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .advisor import Advisory, SteeringSample, SurveySample, WobSample

NS_PER_S = 1_000_000_000
DIAGNOSTIC_NAME = "bha_advisor: advisory"
HARDWARE_ID = "bha_advisor"


def stamp_ns(t: Time) -> int:
    """A builtin_interfaces/Time as integer nanoseconds (sec may be negative)."""
    return int(t.sec) * NS_PER_S + int(t.nanosec)


def time_msg(ns: int) -> Time:
    """Integer nanoseconds as builtin_interfaces/Time."""
    sec, nsec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nsec)


def wob_from_msg(m: WeightOnBit) -> WobSample:
    return WobSample(stamp_ns(m.header.stamp), m.wob_n, m.bit_depth_m)


def steering_from_msg(m: SteeringCommand) -> SteeringSample:
    return SteeringSample(stamp_ns(m.header.stamp), m.force_n, m.toolface_rad)


def survey_from_msg(m: SurveyStation) -> SurveySample:
    return SurveySample(stamp_ns(m.header.stamp), m.md_m, m.inclination_rad, m.azimuth_rad)


def wob_to_msg(s: WobSample, frame_id: str = "") -> WeightOnBit:
    m = WeightOnBit(wob_n=float(s.wob_n), bit_depth_m=float(s.bit_depth_m))
    m.header.stamp = time_msg(s.stamp_ns)
    m.header.frame_id = frame_id
    return m


def steering_to_msg(s: SteeringSample, frame_id: str = "") -> SteeringCommand:
    m = SteeringCommand(force_n=float(s.force_n), toolface_rad=float(s.toolface_rad))
    m.header.stamp = time_msg(s.stamp_ns)
    m.header.frame_id = frame_id
    return m


def survey_to_msg(s: SurveySample, frame_id: str = "") -> SurveyStation:
    m = SurveyStation(md_m=float(s.md_m), inclination_rad=float(s.inclination_rad),
                      azimuth_rad=float(s.azimuth_rad))
    m.header.stamp = time_msg(s.stamp_ns)
    m.header.frame_id = frame_id
    return m


NAN = math.nan


def advisory_to_msg(a: Advisory, frame_id: str = "") -> AdvisoryMsg:
    """The Advisory message of an advisory (NaN where a value is unknown).

    Every float field goes through float(): the generated C converter aborts the process on
    an int in a float64 field, and the pure layer may carry ints from other sources.
    """
    m = AdvisoryMsg()
    m.header.stamp = time_msg(a.stamp_ns)
    m.header.frame_id = frame_id
    m.status = int(a.status)
    m.validity_mask = int(a.flags)
    m.reasons = list(a.reasons)
    m.formulation = a.formulation
    m.upper_condition = a.upper
    p = a.prediction
    if p is not None:
        m.curvature_per_m = float(p.curvature_per_m)
        m.build_rate_deg_per_30m = float(p.build_rate_deg_per_30m)
        m.build_rate_deg_per_100ft = float(p.build_rate_deg_per_100ft)
        m.dls_deg_per_30m = float(p.dls_deg_per_30m)
        m.dls_deg_per_100ft = float(p.dls_deg_per_100ft)
        m.tendency = p.tendency
        m.region = p.region
        m.bit_tilt_rad = float(p.bit_tilt_rad)
        m.penetration_inclination_rad = float(p.penetration_inclination_rad)
        m.overgauge = float(p.overgauge)
    else:
        m.curvature_per_m = m.build_rate_deg_per_30m = m.build_rate_deg_per_100ft = NAN
        m.dls_deg_per_30m = m.dls_deg_per_100ft = NAN
        m.bit_tilt_rad = m.penetration_inclination_rad = m.overgauge = NAN
    m.chord_inclination_rad = float(a.chord_inclination_rad)
    m.target_build_rate_deg_per_30m = float(a.target_build_rate_deg_per_30m)
    m.actuator_force_max_n = float(a.actuator_force_max_n)
    s = a.steering
    if s is not None:
        m.recommended_force_n = float(s.force_n)
        m.recommended_force_clamped = s.clamped
        m.achievable_min_deg_per_30m = float(s.achievable_min_deg_per_30m)
        m.achievable_max_deg_per_30m = float(s.achievable_max_deg_per_30m)
    else:
        m.recommended_force_n = m.achievable_min_deg_per_30m = m.achievable_max_deg_per_30m = NAN
    m.measured_build_rate_deg_per_30m = float(a.measured_build_rate_deg_per_30m)
    m.predicted_build_rate_at_survey_deg_per_30m = float(a.predicted_build_rate_at_survey_deg_per_30m)
    i = a.inputs
    m.wob_n = float(i.wob.wob_n if i.wob else NAN)
    m.wob_stamp = time_msg(i.wob.stamp_ns) if i.wob else Time()
    m.wob_age_s = float(i.wob_age_s)
    m.force_n = float(i.steering.force_n if i.steering else NAN)
    m.force_stamp = time_msg(i.steering.stamp_ns) if i.steering else Time()
    m.force_age_s = float(i.force_age_s)
    if i.survey:
        m.survey_md_m = float(i.survey.md_m)
        m.survey_inclination_rad = float(i.survey.inclination_rad)
        m.survey_azimuth_rad = float(i.survey.azimuth_rad)
        m.survey_stamp = time_msg(i.survey.stamp_ns)
    else:
        m.survey_md_m = m.survey_inclination_rad = m.survey_azimuth_rad = NAN
    m.survey_age_s = float(i.survey_age_s)
    return m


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
