"""STEERING_NO_RESPONSE and SURVEY_REJECTED in the advisories, and the model average's weight and
q_hat they carry, against known truth: the Volve F-10 daily reports' words, a synthetic tool
drilled by the thesis physics rated at its own curvature and at a real tool's, and a repeated
station.

The replay (twin/rows.py) and the node's Advisor give the same advisories
(tests/test_batch_replay.py compares them on every bundled bag with the calibration online);
here the node path and the replay are each checked against the truth.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from bha_advisor.bag.bags import read_all
from bha_advisor.jobs.replay import feed, replay
from bha_advisor.jobs.steering_response import check_bag
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.advisor import Advisor, Advisory, AdvisoryFlag, SurveySample
from bha_advisor.twin.calibration import PRIOR_NOMINAL_WOB_N
from bha_advisor.twin.columns import advisory_record
from bha_advisor.twin.simulate import SimulationSpec, simulate
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
NO_RESPONSE = int(AdvisoryFlag.STEERING_NO_RESPONSE)
REJECTED = int(AdvisoryFlag.SURVEY_REJECTED)
# The daily reports of 15/9-F-10 (bags/README.md): "no response from powerdrive - hold and
# slight drop" with 342 deg/100 % from 1405 m, then 270 deg/100 % from 1443 m, until the
# decision to pull out at 1463 m.
REPORTED_FROM_M, REPORTED_TO_M = 1405.0, 1463.0
SYNTHETIC = {"advisor.project_survey_to_bit": True, "calibration.mode": "online",
             "calibration.estimator": "adaptive"}


@pytest.fixture(scope="module")
def f10_17in(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The replay of the F-10 17 1/2 in bag with its params, calibration online: each advisory's
    fields, and the summary."""
    tmp = tmp_path_factory.mktemp("f10")
    params = {**params_from_yaml(BAGS / "volve_f10_17in_params.yaml"), "calibration.mode": "online"}
    replay(BAGS / "volve_f10_17in.mcap", tmp, params, progress=False)
    msgs, rep = read_all(tmp / "advisories.mcap")
    assert rep.complete
    rows = []
    for m in msgs:
        d = m.decode()
        rows.append({name: getattr(d, name) for name in ("validity_mask", "reasons", "survey_md_m",
                                                          "published_twin_weight",
                                                          "bias_noise_deg_per_30m_per_sqrt_m",
                                                          "calibration_mode")})
    return rows, json.loads((tmp / "summary.json").read_text())


def test_f10_replay_raises_no_response_where_the_reports_say(
        f10_17in: tuple[list[dict[str, Any]], dict[str, Any]]) -> None:
    rows, summary = f10_17in
    flagged = {r["survey_md_m"] for r in rows if r["validity_mask"] & NO_RESPONSE}
    # every survey whose window lies in the reported interval, and none outside it
    assert flagged and all(REPORTED_FROM_M <= md <= REPORTED_TO_M for md in flagged), sorted(flagged)
    surveyed = sorted({r["survey_md_m"] for r in rows if math.isfinite(r["survey_md_m"])})
    judged = [md for md in surveyed if REPORTED_FROM_M + 10.0 <= md <= REPORTED_TO_M]
    assert judged and set(judged) <= flagged, (judged, sorted(flagged))
    # the same verdicts as bha-advisor steering-response (one check)
    params = params_from_yaml(BAGS / "volve_f10_17in_params.yaml")
    cmd = {r["survey_md_m"] for r in check_bag(BAGS / "volve_f10_17in.mcap", params) if r["flag"]}
    assert flagged == cmd
    for r in rows:
        words = [x for x in r["reasons"] if x.startswith("commanded ")]
        if r["validity_mask"] & NO_RESPONSE:
            assert len(words) == 1 and "the tool is not responding" in words[0]
            assert words[0].startswith("commanded 342°/100 % since 1405 m") and ": expected +" in words[0]
            assert "deg/30 m build" in words[0] and "σ short along the command" in words[0]
        else:
            assert not words
    raised = sum(1 for r in rows if r["validity_mask"] & NO_RESPONSE)
    assert summary["flags"]["STEERING_NO_RESPONSE"] == raised


F10 = tuple[list[dict[str, Any]], dict[str, Any]]


def test_f10_replay_carries_the_weight_and_q_hat(f10_17in: F10) -> None:
    rows, summary = f10_17in
    online = [r for r in rows if r["calibration_mode"] == "online"]
    assert online
    for r in online:
        assert 0.0 <= r["published_twin_weight"] <= 1.0
        assert r["bias_noise_deg_per_30m_per_sqrt_m"] > 0.0
    # the last advisory's are the summary's (the state after the last survey)
    last = online[-1]
    assert last["published_twin_weight"] == pytest.approx(summary["calibration"]["twin_weight"], rel=1e-12)
    assert last["bias_noise_deg_per_30m_per_sqrt_m"] == pytest.approx(
        summary["calibration"]["bias_noise_deg_per_30m_per_sqrt_m"], rel=1e-12)
    for r in rows:
        if r["calibration_mode"] != "online":
            assert math.isnan(r["published_twin_weight"])
            assert math.isnan(r["bias_noise_deg_per_30m_per_sqrt_m"])


def _physics_rating(factor: float) -> dict[str, Any]:
    """The synthetic tool's rating: ``factor`` times the thesis physics' curvature at full force."""
    model, _ = build_from_params(SYNTHETIC)
    k_per_n = model.predict(PRIOR_NOMINAL_WOB_N, 0.0, 0.5 * math.pi).curvature_per_newton_force
    k_full = k_per_n * model.force_max_n
    return {**SYNTHETIC, "actuator.rated_dls_deg_per_30m": factor * k_full * DEG_PER_RAD * DLS_COURSE_30M_M}


def _advise(params: dict[str, Any], spec: SimulationSpec) -> tuple[Advisor, list[Advisory]]:
    model, settings = build_from_params(params)
    advisor = Advisor(model, settings)
    out: list[Advisory] = []
    feed(advisor, simulate(model, spec).samples, out.append)
    return advisor, out


SPEC = SimulationSpec(length_m=300.0, sample_period_s=30.0, survey_interval_m=10.0)


def test_a_tool_at_its_rating_is_not_flagged_and_one_rated_far_above_is() -> None:
    """The simulator drills the thesis physics: rated at the physics' own full-force curvature the
    tool responds; rated at 30 times it (a real tool's 6 deg/30 m against the physics' 0.2), the
    steered windows are short of the command."""
    advisor, advs = _advise(_physics_rating(1.0), SPEC)
    assert advisor.response.verdicts > 0 and advisor.response.flagged == 0
    assert not any(a.flags & AdvisoryFlag.STEERING_NO_RESPONSE for a in advs)
    advisor, advs = _advise(_physics_rating(30.0), SPEC)
    assert advisor.response.flagged > 0
    flagged = [a for a in advs if a.flags & AdvisoryFlag.STEERING_NO_RESPONSE]
    assert flagged and all(any("less than commanded" in r for r in a.reasons) for a in flagged)
    assert all(a.twin is None or 0.0 <= a.twin.published_twin_weight <= 1.0 for a in advs)
    # the node publishes what advisory_record gives: the flag and the fields are in it
    rec = advisory_record(flagged[-1])
    assert rec.validity_mask & NO_RESPONSE and any("less than commanded" in r for r in rec.reasons)
    twin = flagged[-1].twin
    assert twin is not None and rec.published_twin_weight == twin.published_twin_weight
    assert rec.bias_noise_deg_per_30m_per_sqrt_m == twin.bias_noise_deg_per_30m_per_sqrt_m


def test_calibration_off_judges_nothing() -> None:
    advisor, advs = _advise({**_physics_rating(30.0), "calibration.mode": "off"}, SPEC)
    assert advisor.response.verdicts == 0
    assert not any(a.flags & AdvisoryFlag.STEERING_NO_RESPONSE for a in advs)


def test_fixed_estimator_publishes_the_weight_and_no_q_hat() -> None:
    _, advs = _advise({**_physics_rating(1.0), "calibration.estimator": "fixed"}, SPEC)
    twins = [a.twin for a in advs if a.twin is not None]
    assert twins and all(math.isnan(t.bias_noise_deg_per_30m_per_sqrt_m) for t in twins)
    assert all(0.0 <= t.published_twin_weight <= 1.0 for t in twins)


def test_a_rejected_station_raises_survey_rejected_named_until_the_next_survey() -> None:
    """The Volve F-9 A 8 1/2 in case: the last station repeats the one before (a projection to TD)."""
    advisor, _ = _advise(_physics_rating(1.0), SPEC)
    last = advisor.inputs[2].sample
    assert last is not None
    repeat = SurveySample(last.stamp_ns + 10**9, last.md_m + 25.0, last.inclination_rad, last.azimuth_rad)
    adv = advisor.on_survey(repeat)
    assert adv.flags & AdvisoryFlag.SURVEY_REJECTED
    assert not adv.flags & AdvisoryFlag.CALIBRATION_OUTLIER
    named = [r for r in adv.reasons if r.startswith(f"survey station at md {repeat.md_m:g} m rejected")]
    assert len(named) == 1 and "repeats the station" in named[0]
    assert advisor.twin.estimator_block()["rejected"] == 1
    # the next good station clears it
    after = SurveySample(repeat.stamp_ns + 10**9, repeat.md_m + 5.0, last.inclination_rad + 1e-3,
                         last.azimuth_rad)
    assert not advisor.on_survey(after).flags & AdvisoryFlag.SURVEY_REJECTED
