"""The singular stationary system: no first stabilizer, a free upper end, WOB at or below G1.

Nothing holds the tool's tilt there (Pi_c = 0 makes the 2x2 system singular), so there is
no prediction, and no bare ZeroDivisionError either (the WOB drops to 0 at every connection):
a SingularModelError naming wob_n from the model, and from the advisor an ERROR advisory
with NO_PREDICTION (and no INPUT_REJECTED: the sample is good), the same through replay.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from bha_advisor.errors import SingularModelError
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.advisor import Advisor, AdvisoryFlag, Status, SteeringSample, SurveySample, WobSample
from bha_advisor.units import NS_PER_S
from tests.test_batch_replay import check_rows

PARAMS = Path(__file__).resolve().parents[1] / "bha_advisor" / "config" / "advisor_params.yaml"


def _params(first_stabilizer: bool, upper: str) -> dict[str, Any]:
    return {**params_from_yaml(PARAMS), "assembly.first_stabilizer": first_stabilizer, "model.upper": upper}


@pytest.mark.parametrize("first_stabilizer", [True, False])
@pytest.mark.parametrize("upper", ["free", "blocked"])
def test_predict_at_zero_wob(first_stabilizer: bool, upper: str) -> None:
    model, _ = build_from_params(_params(first_stabilizer, upper))
    if not first_stabilizer and upper == "free":
        with pytest.raises(SingularModelError) as err:
            model.predict(0.0, 0.0, 0.5)
        assert err.value.field == "wob_n" and err.value.value == 0.0
        assert "singular" in str(err.value)
        g1 = model.bit.g1_n
        with pytest.raises(SingularModelError):
            model.predict(g1, 100.0, 0.5)  # Pi_c = 0 exactly at W = G1
        assert math.isfinite(model.predict(g1 * 1.5, 100.0, 0.5).curvature_per_m)
    else:
        p = model.predict(0.0, 0.0, 0.5)
        assert math.isfinite(p.curvature_per_m)
        assert p.flags & AdvisoryFlag.WOB_AT_OR_BELOW_G1


def _connection_samples() -> list[WobSample | SteeringSample | SurveySample]:
    """WOB on bottom, off bottom (0 N and G1/2) at a connection, back on bottom; surveys between."""
    out: list[WobSample | SteeringSample | SurveySample] = [SurveySample(NS_PER_S, 1000.0, 0.5, 1.0)]
    t = 2 * NS_PER_S
    for k, wob in enumerate([60e3, 61e3, 0.0, 0.0, 5e3, 62e3, 63e3, 0.0, 64e3] * 3):
        out.append(WobSample(t, wob, 1005.0 + k))
        if k % 4 == 1:
            out.append(SteeringSample(t + 1, 2000.0 * (-1) ** k))
        if k % 9 == 8:
            out.append(SurveySample(t + 2, 1010.0 + k, 0.5 + 1e-3 * k, 1.0))
        t += NS_PER_S
    return out


@pytest.mark.parametrize("mode", ["off", "online"])
def test_advisor_and_replay_through_a_connection(mode: str) -> None:
    model, settings = build_from_params({**_params(False, "free"), "calibration.mode": mode})
    advisor = Advisor(model, settings)
    samples = _connection_samples()
    seen_singular = 0
    for s in samples:
        adv = (advisor.on_wob(s) if isinstance(s, WobSample) else advisor.on_steering(s)
               if isinstance(s, SteeringSample) else advisor.on_survey(s))
        if isinstance(s, WobSample) and s.wob_n <= model.bit.g1_n:
            seen_singular += 1
            assert adv.status is Status.ERROR
            assert adv.flags & AdvisoryFlag.NO_PREDICTION
            assert not adv.flags & AdvisoryFlag.INPUT_REJECTED
            assert adv.prediction is None
            assert any("singular" in r and "wob_n" in r for r in adv.reasons)
        elif isinstance(s, WobSample):
            assert adv.prediction is not None and math.isfinite(adv.prediction.curvature_per_m)
            assert not adv.flags & AdvisoryFlag.NO_PREDICTION
    assert seen_singular == 12
    check_rows(model, settings, samples)  # the replay gives the same advisories
