"""Message conversions: round trips, NaN for unknowns, ints never reach float64 fields."""

from __future__ import annotations

import math

from bha_advisor_msgs.msg import Advisory as AdvisoryMsg
from rclpy.serialization import deserialize_message, serialize_message

from bha_advisor.params.table import build_from_params
from bha_advisor.ros.convert import (
    advisory_to_msg,
    stamp_ns,
    steering_from_msg,
    steering_to_msg,
    survey_from_msg,
    survey_to_msg,
    time_msg,
    wob_from_msg,
    wob_to_msg,
)
from bha_advisor.twin.advisor import Advisor, SteeringSample, SurveySample, WobSample


def test_stamp_round_trip_including_negative() -> None:
    for ns in (0, 1, 1_500_000_000, 1_797_000_000_123_456_789, -2_500_000_000):
        assert stamp_ns(time_msg(ns)) == ns


def test_input_round_trips() -> None:
    w = WobSample(12_000_000_001, 150e3, math.nan)
    back = wob_from_msg(deserialize_message(serialize_message(wob_to_msg(w)), type(wob_to_msg(w))))
    assert back.stamp_ns == w.stamp_ns and back.wob_n == w.wob_n and math.isnan(back.bit_depth_m)
    s = SteeringSample(5, -3e3, 1.2)
    assert steering_from_msg(steering_to_msg(s)) == s
    v = SurveySample(7, 1234.5, 0.4, 5.9)
    assert survey_from_msg(survey_to_msg(v)) == v


def test_advisory_with_int_inputs_serializes() -> None:
    """Ints from a non-ROS source (CSV, JSON) must not reach the C converter as ints."""
    model, settings = build_from_params({"advisor.target_build_rate_deg_per_30m": 0.0})  # reachable
    a = Advisor(model, settings)
    a.on_wob(WobSample(1, 150000))
    a.on_steering(SteeringSample(2, 3000))
    adv = a.on_survey(SurveySample(3, 1000, 0, 1))
    msg = deserialize_message(serialize_message(advisory_to_msg(adv)), AdvisoryMsg)
    assert msg.wob_n == 150000.0 and msg.survey_md_m == 1000.0 and msg.force_n == 3000.0
    assert msg.tendency == "build" and msg.status == 0  # vertical, but the RSS force builds


def test_advisory_without_prediction_is_nan() -> None:
    model, settings = build_from_params({})
    adv = Advisor(model, settings).on_wob(WobSample(1, 150e3))
    msg = advisory_to_msg(adv)
    assert math.isnan(msg.build_rate_deg_per_30m) and math.isnan(msg.recommended_force_n)
    assert math.isnan(msg.survey_md_m) and msg.tendency == "" and msg.status == 2
    assert msg.validity_mask == int(adv.flags) and list(msg.reasons) == list(adv.reasons)
