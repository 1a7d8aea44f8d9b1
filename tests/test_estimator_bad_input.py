"""Bad input to the twin on line (adaptive estimator): each a named reason, never a NaN in the
state, never a traceback.

- Surveys that are NaN, duplicated, out of order, 1e308 m deep or at 179.99 deg, through the
  node's Advisor: the advisory names the field and value; the calibration state, q_hat and
  the model average's weight stay finite. A hypothesis property over any stations.
- Steering beyond the actuator (250 % of its force) and a toolface of 1e9 rad: the tool-response
  check asks no more than 100 % of the rating and its verdicts are finite.
- A tampered adaptive state (NaN, a negative variance, a non-symmetric covariance in a filter
  of the bank): the replay refuses it by the field's name and starts from the prior.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from test_batch_replay import write_bag

from bha_advisor.jobs.replay import feed, replay
from bha_advisor.params.calibration_state import assembly_hash, write_state
from bha_advisor.params.record import full_values
from bha_advisor.params.table import build_from_params
from bha_advisor.twin.advisor import Advisor, Advisory, AdvisoryFlag, SteeringSample, SurveySample, WobSample
from bha_advisor.twin.calibration import PRIOR_NOMINAL_WOB_N
from bha_advisor.twin.simulate import SimulationSpec, simulate
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M, RAD_PER_DEG

ADAPTIVE = {"calibration.mode": "online", "calibration.estimator": "adaptive",
            "advisor.project_survey_to_bit": True}
SPEC = SimulationSpec(length_m=120.0, sample_period_s=60.0, survey_interval_m=20.0, dropouts_s=())


def _rated(params: dict[str, Any]) -> dict[str, Any]:
    """The synthetic tool rated at the physics' own curvature at full force."""
    model, _ = build_from_params(params)
    k_per_n = model.predict(PRIOR_NOMINAL_WOB_N, 0.0, 0.5 * math.pi).curvature_per_newton_force
    k_full = k_per_n * model.force_max_n
    return {**params, "actuator.rated_dls_deg_per_30m": k_full * DEG_PER_RAD * DLS_COURSE_30M_M}


PARAMS = _rated(ADAPTIVE)


def _advisor() -> Advisor:
    model, settings_ = build_from_params(PARAMS)
    advisor = Advisor(model, settings_)
    feed(advisor, simulate(model, SPEC).samples, lambda _a: None)
    assert advisor.twin.state.updates > 0
    return advisor


def _finite(advisor: Advisor) -> bool:
    s = advisor.twin.state
    bank = s.bank
    return bool(np.isfinite(s.mean).all() and np.isfinite(s.covariance).all()
                and math.isfinite(advisor.twin.bias_noise_deg_per_30m_per_sqrt_m)
                and 0.0 <= advisor.twin.twin_weight <= 1.0
                and (bank is None or (np.isfinite(bank.means).all() and np.isfinite(bank.covariances).all())))


def _last_station(advisor: Advisor) -> SurveySample:
    last = advisor.inputs[2].sample
    assert last is not None
    return last


@pytest.mark.parametrize(("what", "make", "flag", "words"), [
    ("NaN md", lambda s: SurveySample(s.stamp_ns + 10**9, math.nan, s.inclination_rad, s.azimuth_rad),
     AdvisoryFlag.INPUT_REJECTED, "survey.md_m=nan is not finite"),
    ("NaN inclination", lambda s: SurveySample(s.stamp_ns + 10**9, s.md_m + 5.0, math.nan, s.azimuth_rad),
     AdvisoryFlag.INPUT_REJECTED, "survey.inclination_rad=nan is not finite"),
    ("duplicated", lambda s: SurveySample(s.stamp_ns + 10**9, s.md_m, s.inclination_rad, s.azimuth_rad),
     AdvisoryFlag.SURVEY_MD_BACKWARDS, "does not increase"),
    ("out of order",
     lambda s: SurveySample(s.stamp_ns + 10**9, s.md_m - 20.0, s.inclination_rad, s.azimuth_rad),
     AdvisoryFlag.SURVEY_MD_BACKWARDS, "does not increase"),
    ("1e308 m", lambda s: SurveySample(s.stamp_ns + 10**9, 1e308, s.inclination_rad, s.azimuth_rad),
     AdvisoryFlag.INPUT_REJECTED, "survey.md_m=1e+308 m is beyond"),
])
def test_a_bad_survey_is_named_and_the_state_stays_finite(what: str, make: Any, flag: AdvisoryFlag,
                                                          words: str) -> None:
    advisor = _advisor()
    before = advisor.twin.state
    adv = advisor.on_survey(make(_last_station(advisor)))
    assert adv.flags & flag, (what, adv.flags)
    assert any(words in r for r in adv.reasons), (what, adv.reasons)
    assert advisor.twin.state is before  # the twin never saw it
    assert _finite(advisor)


def _drill(advisor: Advisor, to_md_m: float, step_m: float = 2.0) -> int:
    """WOB samples with the bit going from its deepest depth to ``to_md_m``; the last stamp."""
    w = advisor.inputs[0].sample
    assert w is not None
    t, md = max(w.stamp_ns, advisor.now_ns or 0), w.bit_depth_m
    while md < to_md_m:
        md = min(md + step_m, to_md_m)
        t += 60 * 10**9
        advisor.on_wob(WobSample(t, w.wob_n, md))
    return t


def test_a_station_at_179_99_deg_is_used_and_nothing_goes_nan() -> None:
    """A valid, if odd, inclination (drilling up): the QC has no reason to refuse it."""
    advisor = _advisor()
    s = _last_station(advisor)
    t = _drill(advisor, s.md_m + 20.0 + SPEC.survey_interval_m)
    odd = SurveySample(t + 10**9, s.md_m + 20.0, 179.99 * RAD_PER_DEG, s.azimuth_rad)
    adv = advisor.on_survey(odd)
    assert not adv.flags & (AdvisoryFlag.INPUT_REJECTED | AdvisoryFlag.SURVEY_REJECTED)
    assert advisor.twin.last_report is not None and advisor.twin.last_report.status == "updated"
    assert _finite(advisor)
    assert adv.twin is None or (math.isfinite(adv.twin.published_twin_weight)
                                and math.isfinite(adv.twin.bias_noise_deg_per_30m_per_sqrt_m))


FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e308, -1e308, 0.0]))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(FLOATS, FLOATS, FLOATS, st.integers(0, 10**12)), min_size=1, max_size=6))
def test_any_stations_give_an_advisory_and_a_finite_state(stations: list[tuple[float, float, float, int]]
                                                          ) -> None:
    advisor = _advisor()
    t = _last_station(advisor).stamp_ns
    for md, inc, azi, dt in stations:
        t += dt
        adv = advisor.on_survey(SurveySample(t, md, inc, azi))
        assert isinstance(adv, Advisory)
        assert _finite(advisor)
        if adv.flags & (AdvisoryFlag.INPUT_REJECTED | AdvisoryFlag.SURVEY_REJECTED):
            assert adv.reasons


def test_steering_beyond_the_actuator_and_a_huge_toolface_ask_at_most_the_rating() -> None:
    advisor = _advisor()
    fmax = advisor.model.force_max_n
    rated = advisor.settings.twin.rated_curvature_per_m
    s = _last_station(advisor)
    t = max(s.stamp_ns, advisor.now_ns or 0)
    md = s.md_m
    for k, (force, tf) in enumerate(((2.5 * fmax, 0.0), (fmax, 1e9), (-2.5 * fmax, 1e9))):
        t += 10**9
        adv = advisor.on_steering(SteeringSample(t, force, tf))
        assert isinstance(adv, Advisory)
        segment = advisor.response.tracker.segments[-1]
        assert segment.command is not None and 0.0 <= segment.command.ratio <= 1.0
        assert -math.pi < segment.command.toolface_rad <= math.pi
        for _ in range(3):
            md += 3.0
            t += 10**9
            advisor.on_wob(WobSample(t, 100e3, md))
        t += 10**9
        inc = s.inclination_rad + 1e-3 * (k + 1)
        adv = advisor.on_survey(SurveySample(t, md, inc, s.azimuth_rad))
        v = advisor.response.verdict
        if v is not None:
            assert all(math.isfinite(x) for x in (*v.expected_per_m, *v.measured_per_m, v.z_short, v.z_side))
            assert math.hypot(*v.expected_per_m) <= rated + abs(v.expected_per_m[0]) + 1e-12
        assert _finite(advisor)


# -- a tampered adaptive state: refused by name, the replay starts from the prior ----------------

def _state_doc(tmp_path: Path) -> dict[str, Any]:
    path = tmp_path / "good.yaml"
    write_state(path, _advisor().twin.state, assembly_hash(full_values(PARAMS)))
    doc: dict[str, Any] = yaml.safe_load(path.read_text())
    return doc


@pytest.mark.parametrize(("edit", "words"), [
    (lambda d: d["estimator"]["filters"][2]["covariance"][1].__setitem__(1, float("nan")),
     "estimator.filters[2].covariance[1][1]"),
    (lambda d: d["estimator"]["filters"][7]["covariance"][3].__setitem__(3, -1e-9),
     "estimator.filters[7].covariance[3][3]"),
    (lambda d: d["estimator"]["filters"][4]["covariance"][0].__setitem__(2, 0.5),
     "estimator.filters[4].covariance' is not symmetric"),
    (lambda d: d["mean"].__setitem__(2, float("nan")), "mean[2]"),
    (lambda d: d["covariance"][0].__setitem__(0, -1.0), "covariance[0][0]"),
])
def test_a_tampered_adaptive_state_is_refused_by_name_and_the_replay_starts_from_the_prior(
        tmp_path: Path, edit: Any, words: str) -> None:
    doc = _state_doc(tmp_path)
    edit(doc)
    bad = tmp_path / "tampered.yaml"
    bad.write_text(yaml.safe_dump(doc))
    bag = tmp_path / "b.mcap"
    model, _ = build_from_params(PARAMS)
    write_bag(bag, simulate(model, SPEC).samples)
    err = io.StringIO()
    res = replay(bag, tmp_path / "out", PARAMS, progress=False, stream=err, calibration_state=bad)
    lines = err.getvalue().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and words in lines[0], lines
    assert "starting from the prior" in lines[0]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["calibration"] == res.calibration
    fresh = replay(bag, tmp_path / "fresh", PARAMS, progress=False, stream=io.StringIO())
    assert res.calibration["parameters"] == fresh.calibration["parameters"]  # the prior's run, exactly
    assert all(math.isfinite(v["value"]) and math.isfinite(v["sigma"])
               for v in summary["calibration"]["parameters"].values())
