"""One poisoned depth costs one rejection: a bounded amount of work, never the rest of the well.

A survey md or a bit depth beyond the deepest plausible well, or further ahead of its
reference than the bit can drill in the time since, is a rejected sample with a named reason
(bha_advisor/twin/limits.py). The projection never marches through it (the work is counted
on the twin's own integrator), a rejected station never becomes the reference, and both
replay equals the node's advisor on every advisory (tests/test_batch_replay.py's helpers).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rosbags.highlevel import AnyReader
from test_batch_replay import MODEL_PARAMS, NO_SHRINK, check_rows, replay_checked, write_bag

import bha_advisor.twin.projection as twin_projection
from bha_advisor.params.table import build_from_params
from bha_advisor.twin.advisor import (
    DEPTH_RESYNC_AFTER,
    Advisor,
    AdvisoryFlag,
    SteeringSample,
    SurveySample,
    WobSample,
)
from bha_advisor.twin.limits import DEPTH_JUMP_SLACK_M, MAX_MD_M, max_drilled_m
from bha_advisor.twin.simulate import SimulationSpec, simulate
from bha_advisor.units import NS_PER_S
from bha_advisor.well.geometry import MAX_MARCH_STEPS, march

Sample = WobSample | SteeringSample | SurveySample
SPEC = SimulationSpec(length_m=60.0, survey_interval_m=5.0, sample_period_s=5.0, dropouts_s=())
AHEAD_M = 30.0  # projection.ahead_m's default: each advisory projects this far beyond the bit
TOO_DEEP = "implausible depth"
JUMP = "implausible depth jump"


@pytest.fixture
def march_lengths(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[float]]:
    """Every length the twin's integrator is asked to march (m), in this test."""
    lengths: list[float] = []

    def counting(*args: Any, **kwargs: Any) -> tuple[float, float, float, float]:
        lengths.append(float(args[2]))
        return march(*args, **kwargs)

    monkeypatch.setattr(twin_projection, "march", counting)
    yield lengths


def _well(calibration: str) -> tuple[Any, Any, list[Sample]]:
    model, settings_ = build_from_params({**MODEL_PARAMS, "calibration.mode": calibration})
    return model, settings_, simulate(model, SPEC).samples


def _surveys(samples: list[Sample]) -> list[int]:
    return [i for i, s in enumerate(samples) if isinstance(s, SurveySample)]


def _poison_survey(samples: list[Sample], md_m: float, which: int = 2) -> list[Sample]:
    out = list(samples)
    i = _surveys(out)[which]
    v = out[i]
    assert isinstance(v, SurveySample)
    out[i] = dataclasses.replace(v, md_m=md_m)
    return out


def _poison_wob(samples: list[Sample], bit_depth_m: float, which: int = 20) -> list[Sample]:
    out = list(samples)
    i = [k for k, s in enumerate(out) if isinstance(s, WobSample)][which]
    w = out[i]
    assert isinstance(w, WobSample)
    out[i] = dataclasses.replace(w, bit_depth_m=bit_depth_m)
    return out


def _advisories(bag: Path) -> list[Any]:
    """Every advisory in a replay's advisories.mcap, read back with rosbags."""
    with AnyReader([bag]) as reader:
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]


# -- replay, calibration off and online ----------------------------------------------------------

CASES = {
    "survey md 1e308": lambda s: _poison_survey(s, 1e308),
    "bit depth 1e12 m": lambda s: _poison_wob(s, 1e12),
    "survey md 100 km, then good stations": lambda s: _poison_survey(s, 100_000.0, which=1),
    "survey 5 km ahead of the last station": lambda s: _poison_survey(s, 6_000.0, which=1),
    "bit depth 5 km ahead of the hole": lambda s: _poison_wob(s, 6_000.0),
}


@pytest.mark.parametrize("calibration", ["off", "online"])
@pytest.mark.parametrize("case", list(CASES))
def test_replay_rejects_the_poisoned_depth_by_name(case: str, calibration: str, tmp_path: Path,
                                                   march_lengths: list[float]) -> None:
    _, _, clean = _well(calibration)
    samples = CASES[case](clean)
    bag = tmp_path / "poisoned.mcap"
    write_bag(bag, samples)
    summary = replay_checked(bag, tmp_path, {"calibration.mode": calibration})  # equal to the advisor
    advisories = _advisories(tmp_path / "replay" / "advisories.mcap")
    reasons = [r for adv in advisories for r in adv.reasons]
    needle = JUMP if "ahead" in case else TOO_DEEP
    named = [r for r in reasons if needle in r and "sample rejected" in r]
    assert named, reasons[-5:]
    assert ("survey.md_m=" if "survey" in case else "bit_depth_m=") in named[0]
    # One bad station is not the reference: no good station after it is "md backwards".
    assert summary["flags"].get("SURVEY_MD_BACKWARDS", 0) == 0
    assert not any("does not increase" in r for r in reasons)
    # The twin never marched through the poisoned depth: no stretch longer than the well
    # (60 m drilled) plus the look-ahead.
    if calibration == "online":
        assert march_lengths, "the twin projected nothing"
        assert max(march_lengths) <= SPEC.length_m + AHEAD_M + 1.0, max(march_lengths)
    else:
        assert march_lengths == []  # the twin is not run with the calibration off
    # The advising went on with the good data: the last advisory has the last good station.
    last_md = max(s.md_m for s in clean if isinstance(s, SurveySample))
    assert advisories[-1].survey_md_m == last_md
    assert len(advisories) == summary["advisories"]


def test_good_stations_after_a_poisoned_one_are_all_accepted() -> None:
    """The issue's case: one station at 100 km, then 12 good ones: every good one is taken."""
    model, settings_ = build_from_params({**MODEL_PARAMS, "calibration.mode": "online"})
    a = Advisor(model, settings_)
    t0 = 1_800_000_000 * NS_PER_S
    a.on_wob(WobSample(t0, 150e3, 1000.0))
    a.on_survey(SurveySample(t0, 1000.0, 0.5, 1.0))
    adv = a.on_survey(SurveySample(t0 + NS_PER_S, 100_000.0, 0.5, 1.0))
    assert adv.flags & AdvisoryFlag.INPUT_REJECTED
    want = "survey.md_m=100000 m is beyond 50000 m (deeper than any well): implausible depth"
    assert any(want in r for r in adv.reasons), adv.reasons
    for k in range(1, 13):
        t = t0 + (60 + 60 * k) * NS_PER_S
        a.on_wob(WobSample(t, 150e3, 1000.0 + 10 * k + 5))
        adv = a.on_survey(SurveySample(t, 1000.0 + 10 * k, 0.5, 1.0))
        assert not adv.flags & (AdvisoryFlag.INPUT_REJECTED | AdvisoryFlag.SURVEY_MD_BACKWARDS), adv.reasons
        assert adv.inputs.survey is not None and adv.inputs.survey.md_m == 1000.0 + 10 * k
    assert a.counters["survey"] == (14, 1)
    assert a.twin.state.last_station is not None and a.twin.state.last_station.md_m == 1120.0


def test_a_wrong_first_reference_is_replaced_after_consecutive_rejections() -> None:
    """A plausible but wrong first station (15 km) cannot hold every later one back forever."""
    model, settings_ = build_from_params({**MODEL_PARAMS, "calibration.mode": "online"})
    a = Advisor(model, settings_)
    t0 = 1_800_000_000 * NS_PER_S
    a.on_wob(WobSample(t0, 150e3, 2000.0))
    a.on_survey(SurveySample(t0, 15_000.0, 0.5, 1.0))
    rejected = 0
    for k in range(1, DEPTH_RESYNC_AFTER + 1):
        adv = a.on_survey(SurveySample(t0 + 60 * k * NS_PER_S, 2000.0 + k, 0.5, 1.0))
        if k < DEPTH_RESYNC_AFTER:
            assert adv.flags & AdvisoryFlag.SURVEY_MD_BACKWARDS
            rejected += 1
    assert adv.inputs.survey is not None and adv.inputs.survey.md_m == 2000.0 + DEPTH_RESYNC_AFTER
    assert any("taken as the new survey depth reference" in r for r in adv.reasons), adv.reasons
    adv = a.on_survey(SurveySample(t0 + 3600 * NS_PER_S, 2030.0, 0.5, 1.0))
    assert not adv.flags & AdvisoryFlag.INPUT_REJECTED, adv.reasons
    assert rejected == DEPTH_RESYNC_AFTER - 1


def test_the_jump_limit_grows_with_the_time_elapsed() -> None:
    """Just within the drillable distance is accepted; just beyond it is rejected by name."""
    model, settings_ = build_from_params({**MODEL_PARAMS, "calibration.mode": "online"})
    t0 = 1_800_000_000 * NS_PER_S
    for dt_s in (1.0, 600.0, 36_000.0):
        limit = max_drilled_m(dt_s)
        for ahead, ok in ((limit - 0.5, True), (limit + 0.5, False)):
            a = Advisor(model, settings_)
            a.on_wob(WobSample(t0, 150e3, 1000.0))
            adv = a.on_wob(WobSample(t0 + int(dt_s * NS_PER_S), 150e3, 1000.0 + ahead))
            assert bool(adv.flags & AdvisoryFlag.INPUT_REJECTED) is not ok, (dt_s, ahead, adv.reasons)
            if not ok:
                assert any(JUMP in r and "bit_depth_m=" in r for r in adv.reasons)
    assert max_drilled_m(-5.0) == DEPTH_JUMP_SLACK_M


def test_one_march_is_bounded_whatever_the_length() -> None:
    """The integrator itself takes at most MAX_MARCH_STEPS steps (it returns, and stays finite)."""
    th, az, i_sin, i_inv = march(0.5, 1.0, 1e12, 1e-4, 0.0, 1e-5)
    assert all(math.isfinite(v) for v in (th, az, i_sin, i_inv))
    assert 0.0 <= th <= math.pi
    assert MAX_MARCH_STEPS * 1.0 >= 2 * MAX_MD_M  # a plausible well still gets 1 m steps


# -- generated poisoned streams: replay equal to the advisor, every poison rejected by name ---------

POISON_MD = st.one_of(st.sampled_from([1e308, 1e12, 100_000.0, MAX_MD_M + 1.0, 5_000.0]),
                      st.floats(MAX_MD_M, 1e300, allow_nan=False))


@settings(deadline=None, max_examples=20, suppress_health_check=[HealthCheck.too_slow], phases=NO_SHRINK)
@given(calibration=st.sampled_from(["off", "online"]),
       poisons=st.lists(st.tuples(st.sampled_from(["survey", "wob"]), st.integers(0, 10**6), POISON_MD),
                        min_size=1, max_size=4))
def test_generated_poisoned_streams(calibration: str, poisons: list[tuple[str, int, float]]) -> None:
    model, settings_, samples = _well(calibration)
    lengths: list[float] = []

    def counting(*args: Any, **kwargs: Any) -> tuple[float, float, float, float]:
        lengths.append(float(args[2]))
        return march(*args, **kwargs)

    placed: list[int] = []
    for kind, where, md in poisons:
        idx = ([i for i, s in enumerate(samples) if isinstance(s, SurveySample)][1:] if kind == "survey"
               else [i for i, s in enumerate(samples) if isinstance(s, WobSample)][1:])
        i = idx[where % len(idx)]
        s = samples[i]
        samples[i] = (dataclasses.replace(s, md_m=md) if isinstance(s, SurveySample)
                      else dataclasses.replace(s, bit_depth_m=md))
        placed.append(i)
    saved = twin_projection.march
    twin_projection.march = counting  # type: ignore[assignment]
    try:
        out = check_rows(model, settings_, samples)  # the replay equals the advisor
    finally:
        twin_projection.march = saved
    assert lengths == [] or max(lengths) <= SPEC.length_m + AHEAD_M + 1.0
    reasons = {r for adv in out.advisories.reasons for r in adv}
    assert any(TOO_DEEP in r for r in reasons)
    assert not any("does not increase" in r for r in reasons)
    assert out.counters["survey"][1] + out.counters["wob"][1] >= len(set(placed))


@settings(deadline=None, max_examples=4, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture],
          phases=NO_SHRINK)
@given(calibration=st.sampled_from(["off", "online"]),
       poisons=st.lists(st.tuples(st.sampled_from(["survey", "wob"]), st.integers(0, 10**6), POISON_MD),
                        min_size=1, max_size=3))
def test_generated_poisoned_bags_replay_alike(
        tmp_path_factory: pytest.TempPathFactory, calibration: str,
        poisons: list[tuple[str, int, float]]) -> None:
    """Poisoned bags (real MCAP files) replayed: the advisor's advisories, every poison named."""
    _, _, samples = _well(calibration)
    for kind, where, md in poisons:
        want = SurveySample if kind == "survey" else WobSample
        idx = [i for i, s in enumerate(samples) if isinstance(s, want)]
        i = idx[1:][where % (len(idx) - 1)]
        s = samples[i]
        samples[i] = (dataclasses.replace(s, md_m=md) if isinstance(s, SurveySample)
                      else dataclasses.replace(s, bit_depth_m=md))
    tmp = tmp_path_factory.mktemp("bag")
    bag = tmp / "poisoned.mcap"
    write_bag(bag, samples)
    summary = replay_checked(bag, tmp, {"calibration.mode": calibration})
    reasons = [r for adv in _advisories(tmp / "replay" / "advisories.mcap") for r in adv.reasons]
    assert any(TOO_DEEP in r and "sample rejected" in r for r in reasons)
    assert summary["flags"].get("SURVEY_MD_BACKWARDS", 0) == 0
