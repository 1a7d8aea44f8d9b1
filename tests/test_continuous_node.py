"""The advisor node subscribes to continuous inclination: real rclpy, real DDS on loopback.

The node receives WOB, a survey and continuous readings (good ones, a 30 deg spike, a NaN)
from a test node; its advisories carry the continuous fields and name the bad readings, and
equal the pure Advisor fed the same samples in the same order. Every wait is on a condition.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest
from bha_advisor_msgs.msg import ContinuousInclination
from rclpy.parameter import Parameter
from rosutil import Harness

from bha_advisor.msgs.messages import INPUT_TOPICS, sample_to_dict
from bha_advisor.params.table import build_from_params
from bha_advisor.ros.convert import msg_from_fields
from bha_advisor.ros.node import CONTINUOUS_IN, INTERFACE, AdvisorNode
from bha_advisor.ros.profiles import input_qos
from bha_advisor.twin.advisor import Advisor, AdvisoryFlag, SurveySample, WobSample
from bha_advisor.twin.samples_continuous import LEFT_SPIKE, LEFT_VALUE, USED, ContinuousInclinationSample
from bha_advisor.units import NS_PER_S, RAD_PER_DEG

OVERRIDES = {"calibration.mode": "online", "calibration.estimator": "adaptive", "continuous.interval_m": 2.0}
WAIT_S = 60.0  # a loaded machine: the condition, not the time, ends each wait
INC0_DEG = 30.0


@pytest.fixture
def rig() -> Iterator[tuple[Harness, AdvisorNode]]:
    h = Harness()
    node = AdvisorNode(context=h.context,
                       parameter_overrides=[Parameter(k, value=v) for k, v in OVERRIDES.items()])
    h.add(node)
    yield h, node
    node.destroy_node()
    h.close()


def samples() -> tuple[list[WobSample], SurveySample, list[ContinuousInclinationSample]]:
    """A survey at 1000 m, then WOB along 1000-1040 m, and readings every 0.5 m from 1000.5 m
    building at 3 deg/30 m, with a 30 deg spike at 1006 m and a NaN inclination at 1008 m."""
    survey = SurveySample(NS_PER_S // 2, 1000.0, INC0_DEG * RAD_PER_DEG, 1.0)
    wobs = [WobSample(k * NS_PER_S, 150e3, 1000.0 + 0.5 * k) for k in range(1, 81)]
    readings = []
    for k in range(1, 31):
        md = 1000.0 + 0.5 * k
        inc = INC0_DEG + 3.0 / 30.0 * (md - 1000.0)
        if md == 1006.0:
            inc += 30.0
        readings.append(ContinuousInclinationSample((100 + k) * NS_PER_S, md,
                                                    math.nan if md == 1008.0 else inc * RAD_PER_DEG, 1.0))
    return wobs, survey, readings


def send_survey_then_wob(h: Harness, node: AdvisorNode, survey: SurveySample, wobs: list[WobSample]) -> None:
    """The survey, then every WOB sample, each topic waited on until the node took it all."""
    h.send_survey(survey.stamp_ns / NS_PER_S, survey.md_m, survey.inclination_rad, survey.azimuth_rad)
    assert h.wait_for(lambda: node.advisor.counters["survey"][0] == 1, WAIT_S)
    for w in wobs:
        h.send_wob(w.stamp_ns / NS_PER_S, w.wob_n, w.bit_depth_m)
    assert h.wait_for(lambda: node.advisor.counters["wob"][0] == len(wobs), WAIT_S)


def judged(twin: object) -> int:
    """The readings the twin has judged (every verdict; not the notes beside them)."""
    counts: dict[str, int] = twin.continuous_counts  # type: ignore[attr-defined]
    return sum(v for k, v in counts.items() if not k.startswith(("kept, ", "azimuth")))


def test_the_interface_table_names_the_continuous_topic() -> None:
    assert CONTINUOUS_IN in INTERFACE
    assert CONTINUOUS_IN.type_name == "bha_advisor_msgs/msg/ContinuousInclination"
    assert "/" + CONTINUOUS_IN.default_name == INPUT_TOPICS["bha_advisor_msgs/msg/ContinuousInclination"]


def test_the_node_assimilates_readings_as_the_pure_advisor(rig: tuple[Harness, AdvisorNode]) -> None:
    h, node = rig
    pub = h.node.create_publisher(ContinuousInclination, "continuous_inclination", input_qos(100))
    h.wait_subscribers()
    assert h.wait_for(lambda: pub.get_subscription_count() > 0, WAIT_S), "the node never subscribed"
    wobs, survey, readings = samples()
    send_survey_then_wob(h, node, survey, wobs)
    for r in readings:
        h.publish(pub, msg_from_fields(ContinuousInclination, sample_to_dict(r)[1]))
    twin = node.advisor.twin
    assert h.wait_for(lambda: judged(twin) == len(readings), WAIT_S)
    assert twin.continuous_counts == {USED: 28, LEFT_SPIKE: 1, LEFT_VALUE: 1}

    # the pure advisor fed the same samples in the same order
    model, settings_ = build_from_params(OVERRIDES)
    ref = Advisor(model, settings_)
    ref.on_survey(survey)
    for w in wobs:
        ref.on_wob(w)
    outs = [ref.on_continuous(r) for r in readings]
    last = [a for a in outs if a is not None][-1]
    assert last.twin is not None and last.twin.continuous_updates == twin.continuous_updates > 5
    def final() -> list[object]:  # the advisory after the last update (latched: depth 1)
        return [a for a in h.advisories if a.continuous_updates == twin.continuous_updates]

    assert h.wait_for(lambda: bool(final()), WAIT_S)
    adv: Any = final()[-1]
    assert twin.continuous_used is not None
    assert adv.continuous_md_m == last.twin.continuous_md_m == twin.continuous_used.md_m
    assert adv.continuous_inclination_rad == last.twin.continuous_inclination_rad
    assert adv.calibration_build_bias_deg_per_30m == last.twin.parameters[2]
    assert list(twin.state.mean) == list(ref.twin.state.mean)


def test_the_node_names_a_spike_and_a_nan_reading(rig: tuple[Harness, AdvisorNode]) -> None:
    h, node = rig
    pub = h.node.create_publisher(ContinuousInclination, "continuous_inclination", input_qos(100))
    h.wait_subscribers()
    assert h.wait_for(lambda: pub.get_subscription_count() > 0, WAIT_S)
    wobs, survey, readings = samples()
    send_survey_then_wob(h, node, survey, wobs)
    start = len(h.advisories)

    def naming(words: str) -> list[object]:
        return [a for a in h.advisories[start:] if any(words in x for x in a.reasons)]

    twin = node.advisor.twin
    expect = {1006.0: "spike, not assimilated", 1008.0: "continuous_inclination.inclination_rad=nan"}
    for k, r in enumerate(readings[:16]):  # up to the NaN at 1008 m (the spike is at 1006 m)
        h.publish(pub, msg_from_fields(ContinuousInclination, sample_to_dict(r)[1]))
        assert h.wait_for(lambda k=k: judged(twin) == k + 1, WAIT_S)
        if r.md_m in expect:  # the advisory depth is 1: read it before the next reading replaces it
            assert h.wait_for(lambda r=r: bool(naming(expect[r.md_m])), WAIT_S), expect[r.md_m]
    for words in expect.values():
        for a in naming(words):
            assert a.validity_mask & AdvisoryFlag.INPUT_REJECTED  # type: ignore[attr-defined]
            assert math.isfinite(a.calibration_build_bias_deg_per_30m)  # type: ignore[attr-defined]
