"""The one force convention of both views (view/advice.py) and the titles that fit (Rerun)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from bha_advisor.twin.advisor import force_components
from bha_advisor.view import rerun_sink as rs
from bha_advisor.view.advice import force_polar, recommended_polar, toolface_deg

FORCES = st.floats(-1e6, 1e6, allow_nan=False)
ANGLES = st.floats(-20.0, 20.0, allow_nan=False)


@given(FORCES, st.one_of(ANGLES, st.just(math.nan)))
def test_force_polar_is_the_advisors_components(force_n: float, toolface_rad: float) -> None:
    """Magnitude |F| and a toolface in [0, 360) whose components are force_components(F, toolface)."""
    mag, tf = force_polar(force_n, toolface_rad)
    assert mag == abs(force_n)
    assert 0.0 <= tf < 360.0
    build, right = force_components(force_n, toolface_rad)
    rad = math.radians(tf)
    scale = max(abs(force_n), 1.0)
    assert abs(mag * math.cos(rad) - build) <= 1e-9 * scale
    assert abs(mag * math.sin(rad) - right) <= 1e-9 * scale


def test_planar_and_twin_recommendations() -> None:
    assert force_polar(-20e3, math.nan) == (20e3, 180.0)  # a drop force: toolface low side
    assert force_polar(5e3, math.nan) == (5e3, 0.0)
    assert recommended_polar(-20e3, math.nan, math.nan) == (20e3, 180.0)  # no twin: the planar advice
    assert recommended_polar(-20e3, 7e3, -math.pi / 2) == (7e3, 270.0)  # the twin's where carried
    mag, tf = recommended_polar(np.array([1.0, -2.0]), np.array([math.nan, 3.0]), np.array([math.nan, 0.5]))
    assert mag.tolist() == [1.0, 3.0] and tf[0] == 0.0 and tf[1] == math.degrees(0.5)
    assert toolface_deg(-1e-300) == 0.0 and toolface_deg(2 * math.pi) == 0.0
    assert math.isnan(force_polar(math.nan, 0.0)[1])


def test_every_rerun_title_fits_its_column() -> None:
    """At 1600 px, each title's characters (7 px each, measured) and the title bar's buttons fit."""
    widths = rs.title_widths()
    assert set(widths) == set(rs.TRACK_TITLES) | set(rs.SPATIAL_TITLES)
    for origin, (title, width_px) in widths.items():
        need = len(title) * rs.TITLE_CHAR_PX + rs.TITLE_PAD_PX
        assert need <= width_px, f"{origin}: {title!r} needs {need:.0f} px of {width_px:.0f}"
    rs.blueprint()  # the layout of those rows builds
