"""The input limits (twin/limits): one rule each, and the ranges as properties."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bha_advisor.twin.limits import MAX_MD_M, steering_problem, survey_problem, wob_problem


@pytest.mark.parametrize(("wob_n", "bit_m", "part"), [
    (math.inf, 100.0, "wob_n=inf is not finite"),
    (math.nan, 100.0, "wob_n=nan is not finite"),
    (-1.0, 100.0, "wob_n=-1 N is negative"),
    (1e5, -50.0, "bit_depth_m=-50 m is invalid"),
    (1e5, 1e12, "bit_depth_m=1e+12 m is invalid"),
    (1e5, math.inf, "bit_depth_m=inf m is invalid"),
])
def test_wob_problem_names_the_field(wob_n: float, bit_m: float, part: str) -> None:
    assert part in wob_problem(wob_n, bit_m)


def test_wob_problem_accepts_the_range() -> None:
    for bit_m in (0.0, 3650.4, MAX_MD_M, math.nan):
        assert wob_problem(147e3, bit_m) == ""
    assert wob_problem(0.0, math.nan) == ""


@pytest.mark.parametrize(("md", "inc", "azi", "part"), [
    (1e308, 0.5, 1.0, "survey.md_m=1e+308 m is beyond 50000 m"),
    (-50.0, 0.5, 1.0, "survey.md_m=-50 m is negative"),
    (1000.0, 200.0, 1.0, "survey.inclination_rad=200 outside [0, pi] rad"),
    (1000.0, 90.0, 1.0, "degrees sent as radians? 90 deg = 1.5708 rad"),
    (1000.0, 0.5, 7.0, "survey.azimuth_rad=7 outside [0, 2 pi] rad"),
    (math.inf, 0.5, 1.0, "survey.md_m=inf is not finite"),
])
def test_survey_problem_names_the_field(md: float, inc: float, azi: float, part: str) -> None:
    assert part in survey_problem(md, inc, azi)


def test_steering_problem() -> None:
    assert "force_n=inf is not finite" in steering_problem(math.inf, 0.0)
    assert "toolface_rad=-inf" in steering_problem(1e3, -math.inf)
    assert steering_problem(-7.5e3, math.nan) == ""


@given(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True),
       st.floats(allow_nan=True, allow_infinity=True))
def test_survey_problem_is_empty_only_inside_the_ranges(md: float, inc: float, azi: float) -> None:
    inside = 0.0 <= md <= MAX_MD_M and 0.0 <= inc <= math.pi and 0.0 <= azi <= 2.0 * math.pi
    assert (survey_problem(md, inc, azi) == "") == inside


@given(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True))
def test_wob_problem_is_empty_only_inside_the_ranges(wob_n: float, bit_m: float) -> None:
    inside = 0.0 <= wob_n < math.inf and (math.isnan(bit_m) or 0.0 <= bit_m <= MAX_MD_M)
    assert (wob_problem(wob_n, bit_m) == "") == inside
