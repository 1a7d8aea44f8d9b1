"""The pure advisor: inputs with stamps in, advisories out (no rclpy)."""

from __future__ import annotations

import math

import pytest

from bha_advisor.params.table import build_from_params
from bha_advisor.twin.advisor import (
    NS_PER_S,
    Advisor,
    AdvisoryFlag,
    Status,
    SteeringSample,
    SurveySample,
    WobSample,
)
from bha_advisor.twin.settings import AdvisorSettings

MODEL, SETTINGS = build_from_params({"advisor.target_build_rate_deg_per_30m": 0.2})
INC = math.pi / 8
WOB = 150e3
FORCE = 5e3


def s(t: float) -> int:
    return int(t * NS_PER_S)


def primed(settings: AdvisorSettings = SETTINGS) -> Advisor:
    a = Advisor(MODEL, settings)
    a.on_wob(WobSample(s(1), WOB))
    a.on_steering(SteeringSample(s(1.5), FORCE))
    a.on_survey(SurveySample(s(2), 1000.0, INC, 1.0))
    return a


def test_advisory_equals_model_prediction() -> None:
    adv = primed().last
    assert adv is not None and adv.status == Status.OK and adv.flags == AdvisoryFlag.NONE
    p = MODEL.predict(WOB, FORCE, INC)
    assert adv.prediction == p
    steer = MODEL.steer(WOB, INC, 0.2)
    assert adv.steering is not None
    assert adv.steering.force_n == pytest.approx(steer.force_n, rel=1e-12)
    assert adv.steering.achievable_max_deg_per_30m == pytest.approx(
        steer.achievable_max_deg_per_30m, rel=1e-12)
    assert adv.chord_inclination_rad == INC
    assert adv.inputs.wob is not None and adv.inputs.wob.wob_n == WOB
    assert adv.inputs.wob_age_s == pytest.approx(1.0) and adv.inputs.survey_age_s == 0.0
    assert adv.stamp_ns == s(2)


@pytest.mark.parametrize(("feed", "missing", "no_prediction"), [
    ([], ["wob", "steering", "survey"], True),
    (["wob"], ["steering", "survey"], True),
    (["wob", "survey"], ["steering"], False),
    (["survey", "steering"], ["wob"], True),
])
def test_missing_inputs_are_flagged(feed: list[str], missing: list[str], no_prediction: bool) -> None:
    a = Advisor(MODEL, SETTINGS)
    adv = a.reconfigure(MODEL, SETTINGS)
    for k, name in enumerate(feed):
        if name == "wob":
            adv = a.on_wob(WobSample(s(k), WOB))
        elif name == "steering":
            adv = a.on_steering(SteeringSample(s(k), FORCE))
        else:
            adv = a.on_survey(SurveySample(s(k), 1000.0, INC, 1.0))
    assert adv.flags & AdvisoryFlag.INPUT_MISSING
    for name in missing:
        assert any(r.startswith(f"{name} never received") for r in adv.reasons)
    assert bool(adv.flags & AdvisoryFlag.NO_PREDICTION) == no_prediction
    assert (adv.prediction is None) == no_prediction
    assert adv.status == (Status.ERROR if no_prediction else Status.WARN)
    if not no_prediction:  # missing steering: 0 N assumed
        assert adv.prediction == MODEL.predict(WOB, 0.0, INC)


BAD_WOB = [
    (WobSample(s(3), math.nan), "wob_n=nan"),
    (WobSample(s(3), math.inf), "wob_n=inf"),
    (WobSample(s(3), -5e3), "wob_n=-5000"),
    (WobSample(s(3), WOB, math.inf), "bit_depth_m=inf"),
    (WobSample(s(3), WOB, -3.0), "bit_depth_m=-3"),
    (WobSample(s(0.5), WOB), "wob.header.stamp=500000000"),
]
BAD_STEER = [
    (SteeringSample(s(3), math.nan), "force_n=nan"),
    (SteeringSample(s(3), -math.inf), "force_n=-inf"),
    (SteeringSample(s(3), FORCE, math.inf), "toolface_rad=inf"),
    (SteeringSample(s(1.0), FORCE), "steering.header.stamp=1000000000"),
]
BAD_SURVEY = [
    (SurveySample(s(3), math.nan, INC, 1.0), "survey.md_m=nan"),
    (SurveySample(s(3), 1030.0, math.inf, 1.0), "survey.inclination_rad=inf"),
    (SurveySample(s(3), 1030.0, INC, math.nan), "survey.azimuth_rad=nan"),
    (SurveySample(s(3), 1030.0, -0.1, 1.0), "survey.inclination_rad=-0.1"),
    (SurveySample(s(3), 1030.0, 45.0, 1.0), "degrees sent as radians"),
    (SurveySample(s(3), 1030.0, INC, 7.0), "survey.azimuth_rad=7"),
    (SurveySample(s(3), 990.0, INC, 1.0), "survey.md_m=990 m does not increase"),
    (SurveySample(s(3), -10.0, INC, 1.0), "survey.md_m=-10"),
    (SurveySample(s(1.0), 1030.0, INC, 1.0), "survey.header.stamp=1000000000"),
]


@pytest.mark.parametrize(("sample", "needle"), BAD_WOB + BAD_STEER + BAD_SURVEY)
def test_bad_sample_is_rejected_flagged_and_recovers(sample: object, needle: str) -> None:
    a = primed()
    good = a.last
    assert good is not None
    if isinstance(sample, WobSample):
        adv = a.on_wob(sample)
    elif isinstance(sample, SteeringSample):
        adv = a.on_steering(sample)
    else:
        assert isinstance(sample, SurveySample)
        adv = a.on_survey(sample)
    assert adv.flags & AdvisoryFlag.INPUT_REJECTED and adv.status >= Status.WARN
    assert any(needle in r and "rejected" in r for r in adv.reasons), adv.reasons
    assert adv.prediction == good.prediction  # the last good values stay in use
    # A good sample of that input clears the rejection.
    if isinstance(sample, WobSample):
        adv = a.on_wob(WobSample(s(4), WOB))
    elif isinstance(sample, SteeringSample):
        adv = a.on_steering(SteeringSample(s(4), FORCE))
    else:
        adv = a.on_survey(SurveySample(s(4), 1030.0, INC, 1.0))
    assert not adv.flags & AdvisoryFlag.INPUT_REJECTED and adv.status == Status.OK, adv.reasons


def test_specific_flags_for_order_and_md() -> None:
    a = primed()
    assert a.on_wob(WobSample(s(0.1), WOB)).flags & AdvisoryFlag.STAMP_OUT_OF_ORDER
    assert a.on_survey(SurveySample(s(5), 999.0, INC, 1.0)).flags & AdvisoryFlag.SURVEY_MD_BACKWARDS
    assert a.counters["wob"] == (2, 1) and a.counters["survey"] == (2, 1)


def test_wob_at_or_below_g1_is_an_error_advisory() -> None:
    a = primed()
    adv = a.on_wob(WobSample(s(3), 5e3))
    assert adv.flags & AdvisoryFlag.WOB_AT_OR_BELOW_G1 and adv.status == Status.ERROR
    assert any("weight on bit 5 kN" in r for r in adv.reasons)
    assert a.on_wob(WobSample(s(4), WOB)).status == Status.OK


def test_force_beyond_limit_is_used_and_flagged() -> None:
    a = primed()
    adv = a.on_steering(SteeringSample(s(3), 9e3))
    assert adv.flags & AdvisoryFlag.FORCE_BEYOND_LIMIT and adv.status == Status.WARN
    assert adv.prediction == MODEL.predict(WOB, 9e3, INC)


def test_staleness_is_decided_from_stamps_only() -> None:
    a = primed()
    adv = a.on_survey(SurveySample(s(11.2), 1030.0, INC, 1.0))  # WOB stamp 1 s: 10.2 s old
    assert adv.flags & AdvisoryFlag.INPUT_STALE and adv.status == Status.WARN
    assert any(r.startswith("wob stale: stamp 10.200 s") for r in adv.reasons)
    assert not any(r.startswith("steering stale") for r in adv.reasons)  # 9.7 s <= 10 s
    fresh = a.on_wob(WobSample(s(11.3), WOB))
    assert not any(r.startswith("wob stale") for r in fresh.reasons)


def test_burst_raises_rate_flag_then_clears() -> None:
    a = primed()
    t0 = s(3)
    for k in range(10_000):  # 10,000 samples within one second of stamps
        adv = a.on_wob(WobSample(t0 + k * 100_000, WOB))
    assert adv.flags & AdvisoryFlag.INPUT_RATE_HIGH and any("wob input rate" in r for r in adv.reasons)
    assert adv.prediction == MODEL.predict(WOB, FORCE, INC)
    for k in range(1, 4):  # back to 10 Hz: the next full windows clear the flag
        for j in range(10):
            adv = a.on_wob(WobSample(t0 + k * NS_PER_S + j * 100_000_000, WOB))
        a.on_steering(SteeringSample(t0 + k * NS_PER_S, FORCE))
    assert not adv.flags & AdvisoryFlag.INPUT_RATE_HIGH, adv.reasons


def test_projection_to_the_bit() -> None:
    settings = AdvisorSettings(project_survey_to_bit=True, sensor_to_bit_m=15.0)
    a = primed(settings)
    adv = a.last
    assert adv is not None and adv.prediction is not None
    k0 = MODEL.predict(WOB, FORCE, INC).curvature_per_m
    theta = INC + k0 * (15.0 - MODEL.length_m / 2)
    assert adv.chord_inclination_rad == pytest.approx(theta, rel=1e-14)
    assert adv.prediction == MODEL.predict(WOB, FORCE, theta)
    # a known bit depth replaces the sensor offset: the bit drilled 20 m past the station
    adv2 = a.on_wob(WobSample(s(3), WOB, 1020.0))
    k1 = MODEL.predict(WOB, FORCE, INC).curvature_per_m
    assert adv2.chord_inclination_rad == pytest.approx(INC + k1 * (20.0 - MODEL.length_m / 2), rel=1e-14)


def test_measured_build_rate_and_drift() -> None:
    a = primed()
    predicted = a.last.prediction.build_rate_deg_per_30m  # type: ignore[union-attr]
    adv = a.on_survey(SurveySample(s(3), 1030.0, INC + math.radians(0.3), 1.0))
    assert adv.measured_build_rate_deg_per_30m == pytest.approx(0.3, rel=1e-9)
    assert adv.predicted_build_rate_at_survey_deg_per_30m == predicted


def test_same_input_is_no_change_and_replay_is_deterministic() -> None:
    a = primed()
    first = a.last
    again = a.on_wob(WobSample(s(2.5), WOB))
    assert first is not None and again.content_key() == first.content_key()
    assert a.on_wob(WobSample(s(2.6), WOB + 1e3)).content_key() != first.content_key()

    def run() -> list[object]:
        b = primed()
        out = []
        for k in range(50):
            out.append(b.on_wob(WobSample(s(3 + 0.1 * k), WOB + 100 * k)))
            out.append(b.on_steering(SteeringSample(s(3.05 + 0.1 * k), FORCE - 50 * k)))
        return out

    assert run() == run()


def test_reconfigure_keeps_inputs() -> None:
    a = primed()
    thesis, settings = build_from_params({"model.formulation": "thesis"})
    adv = a.reconfigure(thesis, settings)
    assert adv.formulation == "thesis" and adv.prediction == thesis.predict(WOB, FORCE, INC)
