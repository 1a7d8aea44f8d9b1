"""Poisoned stamps: implausible leads rejected, resynchronisation, Time field ranges.

The pure advisor first, then the running node on real DDS.
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Iterator
from types import SimpleNamespace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rosutil import NS, Harness, start_node, stop_node

from bha_advisor.bag.bags import encode
from bha_advisor.msgs.messages import (
    ADVISORY_TYPE,
    advisory_fields,
    steering_from_msg,
    survey_from_msg,
    wob_from_msg,
)
from bha_advisor.params.table import build_from_params
from bha_advisor.twin.advisor import Advisor, AdvisoryFlag, SteeringSample, SurveySample, WobSample

MODEL, SETTINGS = build_from_params({})
T2027_S = 1_800_000_000  # s: 2027-01-15, the synthetic bag's epoch
T2038_S = 2_147_000_000  # s: 2038-01-13, a poisoned stamp eleven years ahead
RESYNC_AFTER = SETTINGS.stamp_resync_after


def _fed(t_s: float = T2027_S) -> Advisor:
    a = Advisor(MODEL, SETTINGS)
    a.on_survey(SurveySample(int(t_s * NS), 1000.0, 0.5, 1.0))
    a.on_steering(SteeringSample(int(t_s * NS), 2e3))
    a.on_wob(WobSample(int(t_s * NS), 150e3))
    return a


def test_a_stamp_far_ahead_of_the_other_inputs_is_rejected_and_the_next_good_one_accepted() -> None:
    a = _fed()
    adv = a.on_wob(WobSample(T2038_S * NS, 999e3))
    assert adv.flags & AdvisoryFlag.INPUT_REJECTED and adv.flags & AdvisoryFlag.STAMP_OUT_OF_ORDER
    assert any("ahead of the newest input" in r and "advisor.max_stamp_lead_s" in r for r in adv.reasons)
    assert adv.inputs.wob is not None and adv.inputs.wob.wob_n == 150e3  # the last good value kept
    adv = a.on_wob(WobSample((T2027_S + 1) * NS, 151e3))  # the next good sample: accepted at once
    assert not adv.flags & AdvisoryFlag.INPUT_REJECTED and adv.inputs.wob.wob_n == 151e3  # type: ignore[union-attr]
    assert adv.stamp_ns == (T2027_S + 1) * NS


def test_a_poisoned_first_stamp_is_resynchronised_after_n_rejections() -> None:
    """The issue's case: nothing to compare the first stamp with, so it is accepted; the good
    stamps after it are out of order, and after N of them the advisor takes them as the truth."""
    a = Advisor(MODEL, SETTINGS)
    a.on_wob(WobSample(T2038_S * NS, 999e3))
    a.on_survey(SurveySample(T2027_S * NS, 1000.0, 0.5, 1.0))
    for k in range(1, RESYNC_AFTER):
        adv = a.on_wob(WobSample((T2027_S + k) * NS, 150e3 + k))
        assert adv.flags & AdvisoryFlag.STAMP_OUT_OF_ORDER and adv.inputs.wob.wob_n == 999e3  # type: ignore[union-attr]
    adv = a.on_wob(WobSample((T2027_S + RESYNC_AFTER) * NS, 160e3))
    assert adv.inputs.wob is not None and adv.inputs.wob.wob_n == 160e3
    assert adv.stamp_ns == (T2027_S + RESYNC_AFTER) * NS  # "now" is back in 2027
    assert any("resynchronised" in r and "stamp_resync_after" in r for r in adv.reasons), adv.reasons
    assert not adv.flags & AdvisoryFlag.INPUT_STALE  # the survey is fresh again
    assert a.resyncs["wob"][0] == 1
    adv = a.on_wob(WobSample((T2027_S + RESYNC_AFTER + 1) * NS, 161e3))
    assert adv.inputs.wob.wob_n == 161e3 and not adv.flags & AdvisoryFlag.INPUT_REJECTED  # type: ignore[union-attr]


def test_a_clock_stepping_back_is_resynchronised() -> None:
    a = _fed()
    back = T2027_S - 86_400  # the rig clock corrected by a day
    for k in range(RESYNC_AFTER):
        adv = a.on_wob(WobSample((back + k) * NS, 140e3))
    assert adv.inputs.wob.wob_n == 140e3 and a.resyncs["wob"][0] == 1  # type: ignore[union-attr]
    assert any("out-of-order" in r for r in adv.reasons)


@pytest.mark.parametrize(("sec", "nanosec", "needle"), [
    (T2027_S, 1_000_000_000, "nanosec=1000000000"),
    (T2027_S, 4_294_967_295, "nanosec=4294967295"),
    (2**31, 0, "sec=2147483648"),
    (-(2**31) - 1, 0, "sec=-2147483649"),
])
def test_time_fields_out_of_range_are_rejected_at_admission(sec: int, nanosec: int, needle: str) -> None:
    a = _fed()
    msg = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec)),
                          wob_n=170e3, bit_depth_m=math.nan)
    adv = a.on_wob(wob_from_msg(msg))
    assert adv.flags & AdvisoryFlag.INPUT_REJECTED and adv.inputs.wob.wob_n == 150e3  # type: ignore[union-attr]
    assert any(needle in r for r in adv.reasons), adv.reasons
    assert adv.stamp_ns == T2027_S * NS
    encode(ADVISORY_TYPE, advisory_fields(adv))  # the advisory still encodes


STAMP_S = st.one_of(
    st.integers(T2027_S - 100, T2027_S + 100),
    st.sampled_from([0, T2038_S, 2**31 - 1, 2**31, -5, T2027_S - 86_400, T2027_S + 10**7]),
)


@settings(max_examples=150, deadline=None)
@given(poison=st.lists(st.tuples(st.sampled_from(["wob", "steering", "survey"]), STAMP_S,
                                 st.integers(0, 2**32 - 1)), max_size=15),
       good_start=st.integers(T2027_S - 50, T2027_S + 50))
def test_generated_poison_then_good_data_recovers(poison: list[tuple[str, int, int]],
                                                  good_start: int) -> None:
    """Any burst of poisoned stamps, then steady good data: the advisor takes the good data
    within stamp_resync_after + 1 samples of each input, never raises, and every advisory
    encodes (its stamp fits builtin_interfaces/Time)."""
    a = Advisor(MODEL, SETTINGS)
    for name, sec, nsec in poison:
        msg = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nsec)),
                              wob_n=150e3, bit_depth_m=math.nan, force_n=1e3, toolface_rad=math.nan,
                              md_m=500.0, inclination_rad=0.3, azimuth_rad=1.0)
        conv = {"wob": wob_from_msg, "steering": steering_from_msg, "survey": survey_from_msg}[name]
        handler = {"wob": a.on_wob, "steering": a.on_steering, "survey": a.on_survey}[name]
        encode(ADVISORY_TYPE, advisory_fields(handler(conv(msg))))  # type: ignore[operator]
    md = 550.0  # above any poisoned md (500 m), within a plausible drilled distance of it
    for k in range(RESYNC_AFTER + 2):
        t = (good_start + 10 * k) * NS
        a.on_survey(SurveySample(t, md + k, 0.5, 1.0))
        a.on_steering(SteeringSample(t, 2e3 + k))
        adv = a.on_wob(WobSample(t, 150e3 + k))
        encode(ADVISORY_TYPE, advisory_fields(adv))
    i = adv.inputs
    last = RESYNC_AFTER + 1
    assert i.wob is not None and i.wob.wob_n == 150e3 + last
    assert i.steering is not None and i.steering.force_n == 2e3 + last
    assert i.survey is not None and i.survey.md_m == md + last
    bad = AdvisoryFlag.INPUT_REJECTED | AdvisoryFlag.INPUT_STALE | AdvisoryFlag.NO_PREDICTION
    assert not adv.flags & bad


# -- against the running node ----------------------------------------------------------------

@pytest.fixture(scope="module")
def node() -> Iterator[Harness]:
    proc = start_node()
    h = Harness("stamp_harness")
    try:
        h.wait_subscribers(timeout_s=20.0)
        yield h
    finally:
        h.close()
        code, out = stop_node(proc, signal.SIGINT)
        assert code == 0, out


def _diag(h: Harness, key: str) -> str | None:
    for arr in reversed(h.diagnostics):
        for stt in arr.status:
            for kv in stt.values:
                if kv.key == key:
                    return str(kv.value)
    return None


def test_node_poisoned_stamp_does_not_freeze_it(node: Harness) -> None:
    h = node
    now_s = time.time()
    # A first WOB stamped in 2038: live, it is also checked against the wall clock.
    h.send_wob(T2038_S, 999e3)
    adv = h.wait_advisory(lambda a: any("ahead of the wall clock" in r for r in a.reasons))
    assert adv.validity_mask & int(AdvisoryFlag.INPUT_REJECTED)
    h.send_survey(now_s, 1000.0, 0.5)
    h.send_steer(now_s, 2e3)
    h.send_wob(now_s, 150e3)
    adv = h.wait_advisory(lambda a: a.wob_n == 150e3)
    # Then a poisoned WOB among good stamps: rejected, and the next good one is taken at once.
    h.send_wob(T2038_S, 888e3)
    h.wait_advisory(lambda a: any("ahead of" in r for r in a.reasons))
    h.send_wob(now_s + 1.0, 151e3)
    adv = h.wait_advisory(lambda a: a.wob_n == 151e3)
    assert not adv.validity_mask & int(AdvisoryFlag.INPUT_REJECTED)
    # A rig clock stepping back a day: resynchronised after N, said in /diagnostics.
    back = now_s - 86_400
    start = len(h.advisories)
    for k in range(RESYNC_AFTER):
        h.send_wob(back + k, 140e3 + k)
        h.spin_for(0.02)

    def resynced() -> list[object]:
        return [a for a in h.advisories[start:] if a.wob_n == 140e3 + RESYNC_AFTER - 1]

    assert h.wait_for(lambda: bool(resynced()), 10.0), [a.wob_n for a in h.advisories[start:]]
    adv = resynced()[0]
    assert any("resynchronised" in r for r in adv.reasons), list(adv.reasons)  # type: ignore[attr-defined]
    assert h.wait_for(lambda: _diag(h, "wob.resyncs") == "1", 5.0), _diag(h, "wob.resyncs")
    assert "consecutive out-of-order" in str(_diag(h, "wob.last_resync"))
