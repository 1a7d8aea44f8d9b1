"""Duck-typed message -> sample conversions, shared by the node and the bag reader.

They read attributes only, so they take rclpy messages and the objects decoded from MCAP
alike, and import nothing from ROS.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from bha_advisor.msgs.cdr import compile_flat_decoder
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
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


_SAMPLE_LEAVES: dict[str, tuple[tuple[str, ...], Callable[[tuple[Any, ...]], Any]]] = {
    # the leaves of each input message, in CDR order, and the sample made from them: the same
    # fields and conversions as wob_from_msg, steering_from_msg, survey_from_msg and
    # continuous_from_msg (tested)
    WOB_TYPE: (("header.stamp.sec", "header.stamp.nanosec", "header.frame_id", "wob_n", "bit_depth_m"),
               lambda t: WobSample(t[0] * NS_PER_S + t[1], t[3], t[4],
                                   stamp_parts_problem(t[0], t[1], "wob"))),
    STEERING_TYPE: (("header.stamp.sec", "header.stamp.nanosec", "header.frame_id", "force_n",
                     "toolface_rad"),
                    lambda t: SteeringSample(t[0] * NS_PER_S + t[1], t[3], t[4],
                                             stamp_parts_problem(t[0], t[1], "steering"))),
    SURVEY_TYPE: (("header.stamp.sec", "header.stamp.nanosec", "header.frame_id", "md_m", "inclination_rad",
                   "azimuth_rad"),
                  lambda t: SurveySample(t[0] * NS_PER_S + t[1], t[3], t[4], t[5],
                                        stamp_parts_problem(t[0], t[1], "survey"))),
    CONTINUOUS_TYPE: (("header.stamp.sec", "header.stamp.nanosec", "header.frame_id", "md_m",
                       "inclination_rad", "azimuth_rad"),
                      lambda t: ContinuousInclinationSample(
                          t[0] * NS_PER_S + t[1], t[3], t[4], t[5],
                          stamp_parts_problem(t[0], t[1], "continuous_inclination"))),
}


def sample_decoder(type_name: str, schema: str) -> Callable[[bytes], Any] | None:
    """A fast CDR bytes -> sample decoder for an input type whose bag schema has exactly the
    expected fields (else None: decode the message and use ``*_from_msg``).

    It raises ``struct.error``/``UnicodeDecodeError`` on malformed bytes; the caller then
    falls back to the generic decoder, so errors stay the generic decoder's.
    """
    want = _SAMPLE_LEAVES.get(type_name)
    if want is None:
        return None
    flat = compile_flat_decoder(type_name, schema)
    if flat is None or flat.paths != want[0]:
        return None
    make, dec = want[1], flat.decode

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


def advisory_fields(a: Any) -> dict[str, Any]:
    """The fields of bha_advisor_msgs/Advisory for an Advisory, as plain values.

    Nested header and stamps are dicts; every float field is a float (never an int), and
    unknown values are NaN. ``ros_convert.advisory_to_msg`` and the bag writer both use it.
    """
    nan = math.nan
    p = a.prediction
    s = a.steering
    i = a.inputs
    return {
        "header": header_dict(a.stamp_ns),
        "status": int(a.status),
        "validity_mask": int(a.flags),
        "reasons": list(a.reasons),
        "formulation": a.formulation,
        "upper_condition": a.upper,
        "curvature_per_m": float(p.curvature_per_m) if p else nan,
        "build_rate_deg_per_30m": float(p.build_rate_deg_per_30m) if p else nan,
        "build_rate_deg_per_100ft": float(p.build_rate_deg_per_100ft) if p else nan,
        "dls_deg_per_30m": float(p.dls_deg_per_30m) if p else nan,
        "dls_deg_per_100ft": float(p.dls_deg_per_100ft) if p else nan,
        "tendency": p.tendency if p else "",
        "region": int(p.region) if p else 0,
        "bit_tilt_rad": float(p.bit_tilt_rad) if p else nan,
        "penetration_inclination_rad": float(p.penetration_inclination_rad) if p else nan,
        "overgauge": float(p.overgauge) if p else nan,
        "chord_inclination_rad": float(a.chord_inclination_rad),
        "target_build_rate_deg_per_30m": float(a.target_build_rate_deg_per_30m),
        "recommended_force_n": float(s.force_n) if s else nan,
        "recommended_force_clamped": bool(s.clamped) if s else False,
        "achievable_min_deg_per_30m": float(s.achievable_min_deg_per_30m) if s else nan,
        "achievable_max_deg_per_30m": float(s.achievable_max_deg_per_30m) if s else nan,
        "actuator_force_max_n": float(a.actuator_force_max_n),
        "measured_build_rate_deg_per_30m": float(a.measured_build_rate_deg_per_30m),
        "predicted_build_rate_at_survey_deg_per_30m": float(a.predicted_build_rate_at_survey_deg_per_30m),
        "wob_n": float(i.wob.wob_n) if i.wob else nan,
        "wob_stamp": time_dict(i.wob.stamp_ns if i.wob else 0),
        "wob_age_s": float(i.wob_age_s),
        "force_n": float(i.steering.force_n) if i.steering else nan,
        "force_stamp": time_dict(i.steering.stamp_ns if i.steering else 0),
        "force_age_s": float(i.force_age_s),
        "survey_md_m": float(i.survey.md_m) if i.survey else nan,
        "survey_inclination_rad": float(i.survey.inclination_rad) if i.survey else nan,
        "survey_azimuth_rad": float(i.survey.azimuth_rad) if i.survey else nan,
        "survey_stamp": time_dict(i.survey.stamp_ns if i.survey else 0),
        "survey_age_s": float(i.survey_age_s),
        **twin_fields(a),
    }


TWIN_PARAMETER_FIELDS = ("calibration_steering_gain", "calibration_gravity_gain",
                         "calibration_build_bias_deg_per_30m", "calibration_walk_bias_deg_per_30m")


def twin_fields(a: Any) -> dict[str, Any]:
    """The twin's fields of bha_advisor_msgs/Advisory (docs/model.md §8-10): NaN/0 when it is off."""
    nan = math.nan
    t = a.twin
    p = a.physics
    wob = a.inputs.wob
    out: dict[str, Any] = {
        "calibration_mode": t.calibration_mode if t else "off",
        "physics_build_rate_deg_per_30m": float(p.build_rate_deg_per_30m) if p else nan,
        "calibrated_build_rate_deg_per_30m": float(a.prediction.build_rate_deg_per_30m) if t else nan,
        "calibrated_build_rate_sigma_deg_per_30m": float(t.build_rate_sigma_deg_per_30m) if t else nan,
        "right_rate_deg_per_30m": float(t.right_rate_deg_per_30m) if t else nan,
        "turn_rate_deg_per_30m": float(t.turn_rate_deg_per_30m) if t else nan,
        "total_dls_deg_per_30m": float(t.total_dls_deg_per_30m) if t else nan,
        "curvature_toolface_rad": float(t.effective_toolface_rad) if t else nan,
        "target_turn_rate_deg_per_30m": float(t.target_turn_rate_deg_per_30m) if t else nan,
        "recommended_force_magnitude_n": float(t.recommended_force_magnitude_n) if t else nan,
        "recommended_toolface_rad": float(t.recommended_toolface_rad) if t else nan,
        "recommended_3d_clamped": bool(t.recommended_clamped) if t else False,
        "achieved_build_rate_deg_per_30m": float(t.achieved_build_rate_deg_per_30m) if t else nan,
        "achieved_right_rate_deg_per_30m": float(t.achieved_right_rate_deg_per_30m) if t else nan,
        "bit_depth_m": float(wob.bit_depth_m) if wob else nan,
        "calibration_updates": int(t.updates) if t else 0,
        "calibration_outliers": int(t.outliers) if t else 0,
    }
    for where, st in (("at_bit", t.bit if t else None), ("ahead", t.ahead if t else None)):
        out[f"projected_md_{where}_m"] = float(st.md_m) if st else nan
        out[f"projected_inclination_{where}_rad"] = float(st.inclination_rad) if st else nan
        out[f"projected_inclination_{where}_sigma_rad"] = float(st.inclination_sigma_rad) if st else nan
        out[f"projected_azimuth_{where}_rad"] = float(st.azimuth_rad) if st else nan
        out[f"projected_azimuth_{where}_sigma_rad"] = float(st.azimuth_sigma_rad) if st else nan
        out[f"projected_tvd_{where}_m"] = float(st.tvd_m) if st else nan
        out[f"projected_north_{where}_m"] = float(st.north_m) if st else nan
        out[f"projected_east_{where}_m"] = float(st.east_m) if st else nan
    for k, name in enumerate(TWIN_PARAMETER_FIELDS):
        out[name] = float(t.parameters[k]) if t else nan
        out[f"{name}_sigma"] = float(t.sigmas[k]) if t else nan
    return out


def calibration_fields(state: Any, mode: str, assembly_hash: str, state_path: str = "",
                       load_error: str = "", last_status: str = "", last_reason: str = "",
                       stamp_ns: int = 0) -> dict[str, Any]:
    """The fields of bha_advisor_msgs/CalibrationState for a CalibrationState."""
    nan = math.nan
    st = state.last_station
    return {
        "header": header_dict(stamp_ns),
        "mode": mode,
        "names": ["steering_gain", "gravity_gain", "build_bias_deg_per_30m", "walk_bias_deg_per_30m"],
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
