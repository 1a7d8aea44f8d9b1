"""What the projected TVDs are measured from: ``projection.tvd_datum`` with the tie-in TVD, in the
advisor's settings, the advisory's ``tvd_datum`` (the advisor and replay's columns), the
summary's params record and the replay's text."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bha_advisor.cli import main
from bha_advisor.params.table import ParameterError, build_from_params, tvd_datum_text
from bha_advisor.twin.advisor import Advisor, SurveySample, WobSample
from bha_advisor.twin.columns import advisory_record
from bha_advisor.twin.settings import TVD_BELOW_FIRST_STATION

REPO = Path(__file__).resolve().parents[1]
BAG = REPO / "bags" / "synthetic.mcap"
NS = 1_000_000_000
RKB_TVD_M = 491.25  # a tie-in TVD below the rig's datum


def test_datum_in_words() -> None:
    assert tvd_datum_text("", 0.0) == TVD_BELOW_FIRST_STATION == "TVD below the first station"
    assert tvd_datum_text("RKB", RKB_TVD_M) == "TVD below RKB (first station at 491.25 m)"
    assert tvd_datum_text(" MSL ", -20.0) == "TVD below MSL (first station at -20.00 m)"


@given(st.floats(-1e5, 1e5).filter(lambda x: x != 0.0))
def test_a_tie_in_tvd_without_a_datum_is_refused_by_name(tie_in_tvd_m: float) -> None:
    with pytest.raises(ParameterError) as err:
        build_from_params({"projection.tie_in_tvd_m": tie_in_tvd_m})
    assert err.value.name == "projection.tvd_datum" and "tie_in_tvd_m" in err.value.reason


def test_a_blank_datum_is_refused() -> None:
    with pytest.raises(ParameterError, match=r"projection\.tvd_datum"):
        build_from_params({"projection.tvd_datum": "   "})


def _online(datum: str, tie_in_tvd_m: float) -> Advisor:
    model, settings = build_from_params({"calibration.mode": "online", "projection.tvd_datum": datum,
                                         "projection.tie_in_tvd_m": tie_in_tvd_m})
    adv = Advisor(model, settings)
    adv.on_wob(WobSample(1 * NS, 150e3))
    adv.on_survey(SurveySample(2 * NS, 1500.0, math.pi / 8, 1.0))
    return adv


def test_the_advisory_says_what_its_tvd_is_measured_from() -> None:
    """The datum moves every projected TVD by the tie-in (an independent check: a translation)
    and names it; without one the advisory says below the first station; calibration off (no
    projection) says nothing."""
    below_first = advisory_record(_online("", 0.0).on_wob(WobSample(3 * NS, 151e3)))
    rkb = advisory_record(_online("RKB", RKB_TVD_M).on_wob(WobSample(3 * NS, 151e3)))
    assert below_first.tvd_datum == TVD_BELOW_FIRST_STATION
    assert rkb.tvd_datum == "TVD below RKB (first station at 491.25 m)"
    assert math.isfinite(below_first.projected_tvd_at_bit_m) and below_first.projected_tvd_at_bit_m > 0.0
    for where in ("at_bit", "ahead"):
        a, b = getattr(rkb, f"projected_tvd_{where}_m"), getattr(below_first, f"projected_tvd_{where}_m")
        assert a - b == pytest.approx(RKB_TVD_M, abs=1e-9)
    model, settings = build_from_params({})
    off = Advisor(model, settings)
    off.on_wob(WobSample(1 * NS, 150e3))
    assert advisory_record(off.on_survey(SurveySample(2 * NS, 1500.0, math.pi / 8, 1.0))).tvd_datum == ""


def test_replay_names_the_datum_in_its_text_and_summary(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    params = tmp_path / "p.yaml"
    shipped = (REPO / "bha_advisor" / "config" / "advisor_params.yaml").read_text(encoding="utf-8")
    text = shipped.replace("tie_in_tvd_m: 0.0", f"tie_in_tvd_m: {RKB_TVD_M}").replace(
        'tvd_datum: ""', "tvd_datum: RKB")
    assert text != shipped
    params.write_text(text, encoding="utf-8")
    status = main(["replay", str(BAG), "--out", str(tmp_path / "o"), "--params", str(params),
                   "--calibration", "online"])
    out = capsys.readouterr().out
    assert status == 0
    expected = "TVD below RKB (first station at 491.25 m)"
    assert f"projected TVD: {expected}" in out.splitlines()
    summary = json.loads((tmp_path / "o" / "summary.json").read_text(encoding="utf-8"))
    assert summary["params"]["tvd_datum"] == expected
