"""Units at the command line's edges: field-unit inputs, degrees and dog-leg rates on screen, and
a predict/steer headline that says when the model does not apply."""

from __future__ import annotations

import json
import math
import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bha_advisor.cli import main
from bha_advisor.params.table import SPECS
from bha_advisor.units import (
    DEG_PER_100FT_PER_DEG_PER_30M,
    DEG_PER_RAD,
    N_PER_KLB,
    N_PER_KN,
    force_to_n,
    rate_to_deg_per_30m,
)

INC = ("--inclination-deg", "22.5")


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    status = main(list(args))
    out, err = capsys.readouterr()
    return status, out, err


def js(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, object]:
    status, out, err = run(capsys, *args, "--json")
    assert status == 0, err
    return dict(json.loads(out))


def row(text: str, key: str) -> str:
    m = re.search(rf"^{re.escape(key)}\s+(.*)$", text, re.M)
    assert m, (key, text)
    return m.group(1)


def test_conversions_are_the_unit_constants() -> None:
    assert force_to_n(1.0, "klbf") == N_PER_KLB and force_to_n(2.5, "kn") == 2.5 * N_PER_KN
    one = rate_to_deg_per_30m(DEG_PER_100FT_PER_DEG_PER_30M, "deg-per-100ft")
    assert one == pytest.approx(1.0, rel=1e-15)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(wob_klbf=st.floats(5.0, 60.0), force_klbf=st.floats(-1.6, 1.6))
def test_field_unit_inputs_equal_si_inputs(capsys: pytest.CaptureFixture[str], wob_klbf: float,
                                           force_klbf: float) -> None:
    field = js(capsys, "predict", "--wob-klbf", repr(wob_klbf), "--rss-force-klbf", repr(force_klbf), *INC)
    si = js(capsys, "predict", "--wob-kn", repr(wob_klbf * N_PER_KLB / N_PER_KN),
            "--rss-force-kn", repr(force_klbf * N_PER_KLB / N_PER_KN), *INC)
    for key in ("curvature_per_m", "build_rate_deg_per_30m", "bit_tilt_rad"):
        assert field[key] == pytest.approx(si[key], rel=1e-9, abs=1e-15), key
    assert field["status"] == si["status"] and field["flags"] == si["flags"]


def test_steer_target_in_deg_per_100ft_equals_deg_per_30m(capsys: pytest.CaptureFixture[str]) -> None:
    a = js(capsys, "steer", "--wob-kn", "150", *INC, "--target-dls-deg-per-100ft", "0.1")
    b = js(capsys, "steer", "--wob-kn", "150", *INC, "--target-dls-deg-per-30m",
           repr(0.1 / DEG_PER_100FT_PER_DEG_PER_30M))
    assert a["force_n"] == pytest.approx(b["force_n"], rel=1e-12)
    assert a["target_dls_deg_per_30m"] == pytest.approx(0.1 / DEG_PER_100FT_PER_DEG_PER_30M, rel=1e-12)


def test_a_field_input_prints_field_units(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = run(capsys, "predict", "--wob-klbf", "33.7", "--rss-force-klbf", "1.1", *INC)
    assert status == 0 and "deg/100 ft" in out and "deg/30 m" not in out and "klbf" in out
    status, out, _ = run(capsys, "predict", "--wob-klbf", "33.7", "--rss-force-klbf", "1.1", *INC,
                         "--units", "si")
    assert status == 0 and "deg/30 m" in out and "deg/100 ft" not in out


def test_one_unit_per_input(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["predict", "--wob-kn", "150", "--wob-klbf", "33", "--rss-force-kn", "0", *INC])
    assert info.value.code == 2 and "not allowed with argument" in capsys.readouterr().err


def test_predict_shows_tilt_in_degrees_and_curvature_as_a_rate(capsys: pytest.CaptureFixture[str]) -> None:
    p = js(capsys, "predict", "--wob-kn", "150", "--rss-force-kn", "5", *INC)
    _, out, _ = run(capsys, "predict", "--wob-kn", "150", "--rss-force-kn", "5", *INC)
    assert " rad" not in out and "1/m" not in out
    tilt = row(out, "bit tilt")
    assert tilt.endswith(" deg") and float(tilt.split()[0]) == pytest.approx(
        float(p["bit_tilt_rad"]) * DEG_PER_RAD, abs=1e-4)  # type: ignore[arg-type]
    curv = row(out, "curvature")
    want = float(p["curvature_per_m"]) * DEG_PER_RAD * 30.0  # type: ignore[arg-type]
    assert curv.endswith("deg/30 m") and float(curv.split()[0]) == pytest.approx(want, abs=1e-4)
    _, field, _ = run(capsys, "predict", "--wob-kn", "150", "--rss-force-kn", "5", *INC, "--units", "field")
    assert float(row(field, "curvature").split()[0]) == pytest.approx(want * DEG_PER_100FT_PER_DEG_PER_30M,
                                                                      abs=1e-4)


@pytest.mark.parametrize(("wob_kn", "status", "words"), [
    ("5", "ERROR", "at or below the bit's threshold G1"),
    ("147000", "ERROR", "buckles the assembly"),
    ("30", "WARN", "outside the verified field range"),
    ("150", "OK", "build (region 1)"),
])
def test_predict_headline_first(capsys: pytest.CaptureFixture[str], wob_kn: str, status: str,
                                words: str) -> None:
    code, out, _ = run(capsys, "predict", "--wob-kn", wob_kn, "--rss-force-kn", "0", *INC)
    first = out.splitlines()[0]
    assert code == 0 and first.startswith(f"{status}: ") and words in first, first
    if status == "ERROR":  # no tendency is given: never "build (region 1)" or a silent "hold"
        assert "region" not in row(out, "tendency (region)") and "hold" not in row(out, "tendency (region)")
    assert js(capsys, "predict", "--wob-kn", wob_kn, "--rss-force-kn", "0", *INC)["status"] == status


def test_steer_headline_below_g1_and_clamped(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "steer", "--wob-kn", "5", *INC, "--target-dls-deg-per-30m", "0.1")
    assert code == 0 and out.startswith("ERROR: ")
    code, out, _ = run(capsys, "steer", "--wob-kn", "150", *INC, "--target-dls-deg-per-30m", "5")
    assert code == 0 and out.startswith("WARN: ") and "clamped" in out.splitlines()[0]


def test_case_study_prints_wob_as_a_force_and_labelled_rates(capsys: pytest.CaptureFixture[str],
                                                             tmp_path: object) -> None:
    code, out, _ = run(capsys, "case-study")
    assert code == 0 and " t " not in out and "kN" in out and "DLS (deg/30 m)" in out
    lines = [ln for ln in out.splitlines() if re.match(r"^\s*[0-9.]+ kN\s", ln)]
    assert len(lines) == 8  # 4 WOBs x 2 formulations
    assert float(lines[0].split()[0]) == pytest.approx(13.5 * 9.81, abs=0.05)
    code, field, _ = run(capsys, "case-study", "--units", "field")
    assert "DLS (deg/100 ft)" in field and "klbf" in field and "kN" not in field
    si_first = float(lines[0].split()[2])
    field_first = float(next(ln for ln in field.splitlines() if "klbf " in ln and ln.strip()[0].isdigit())
                        .split()[2])
    assert field_first == pytest.approx(si_first * DEG_PER_100FT_PER_DEG_PER_30M, abs=2e-4)
    assert math.isfinite(si_first)


def test_headline_in_the_units_of_a_field_input(capsys: pytest.CaptureFixture[str]) -> None:
    """A WOB typed in klbf below G1: the ERROR headline states the WOB and G1 in klbf, exit 0."""
    code, out, _ = run(capsys, "predict", "--wob-klbf", "1", "--rss-force-klbf", "0", *INC)
    first = out.splitlines()[0]
    assert code == 0 and first.startswith("ERROR: ") and "threshold G1" in first, first
    g1_klbf = float(SPECS["bit.g1_n"].default) / N_PER_KLB  # the shipped case study's G1
    assert "1 klbf" in first and f"{g1_klbf:.4g} klbf" in first and "kN" not in first, first
