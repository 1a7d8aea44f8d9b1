"""Minimum curvature against the vendor's Volve values and a textbook vector."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from bha_advisor.errors import InvalidInputError
from bha_advisor.well.survey import dogleg_rad, minimum_curvature, minimum_curvature_deg, ratio_factor

REAL = Path(__file__).resolve().parent / "data" / "volve"  # copies of shared/data/real/volve-f0nzie


def load(name: str) -> dict[str, np.ndarray]:
    with open(REAL / name, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in
            ("md_m", "inc_deg", "azi_true_deg", "tvd_m", "ns_m", "ew_m", "dls_deg_per_30m")}


@pytest.mark.parametrize("well", ["F-4", "F-7", "F-9A"])
def test_volve_vendor_values_reproduced(well: str) -> None:
    """Vendor TVD/N/E to 1e-4 m and DLS to 1e-4 deg/30 m (CSV rounding is 1e-6)."""
    d = load(f"{well}_trajectory.csv")
    p = minimum_curvature_deg(d["md_m"], d["inc_deg"], d["azi_true_deg"],
                              tie_in=(d["tvd_m"][0], d["ns_m"][0], d["ew_m"][0]))
    np.testing.assert_allclose(p.tvd_m, d["tvd_m"], atol=1e-4)
    np.testing.assert_allclose(p.north_m, d["ns_m"], atol=1e-4)
    np.testing.assert_allclose(p.east_m, d["ew_m"], atol=1e-4)
    np.testing.assert_allclose(p.dls_deg_per_30m, d["dls_deg_per_30m"], atol=1e-4)


def test_textbook_vector() -> None:
    p = minimum_curvature_deg([10, 20, 30, 40, 50], [10, 35, 55, 75, 90], [45] * 5)
    np.testing.assert_allclose(p.tvd_m, [0, 9.16568053, 16.20090348, 20.4056626, 21.70720016], atol=1e-8)
    np.testing.assert_allclose(p.dls_deg_per_30m, [0, 75, 60, 60, 45], atol=1e-9)
    np.testing.assert_allclose(p.dls_deg_per_100ft, np.array([0, 75, 60, 60, 45]) * 30.48 / 30, atol=1e-9)
    np.testing.assert_allclose(p.north_m, p.east_m, atol=1e-12)  # azimuth 45 deg


def test_straight_segments_are_exact() -> None:
    p = minimum_curvature([0.0, 100.0, 250.0], [0.0, 0.0, 0.0], [0.0, 1.0, 2.0])
    np.testing.assert_allclose(p.tvd_m, [0, 100, 250], atol=1e-12)
    slant = minimum_curvature([0.0, 100.0], [0.5, 0.5], [1.0, 1.0])
    assert slant.tvd_m[1] == pytest.approx(100 * math.cos(0.5), abs=1e-12)


def test_haversine_dogleg_is_accurate_for_tiny_angles() -> None:
    b = dogleg_rad(np.array([0.5]), np.array([1.0]), np.array([0.5 + 1e-9]), np.array([1.0]))
    assert b[0] == pytest.approx(1e-9, rel=1e-6)
    assert ratio_factor(np.array([0.0]))[0] == 1.0
    b_small = 0.999e-4  # just below the series switch: the series equals the closed form
    closed = 2 / b_small * math.tan(b_small / 2)
    assert ratio_factor(np.array([b_small]))[0] == pytest.approx(closed, rel=1e-14)


@pytest.mark.parametrize(("md", "inc", "azi", "needle"), [
    ([0, 10, 10], [0, 0.1, 0.2], [0, 0, 0], "station 2 md_m"),
    ([0, 10, 5], [0, 0.1, 0.2], [0, 0, 0], "station 2 md_m"),
    ([0, 10, 20], [0, math.nan, 0.2], [0, 0, 0], "station 1 inclination_rad"),
    ([0, 10, 20], [0, 0.1, math.pi], [0, 0, 0], "station 2 inclination_rad"),
    ([0, 10, 20], [0, -0.1, 0.1], [0, 0, 0], "station 1 inclination_rad"),
    ([0, math.inf, 20], [0, 0.1, 0.1], [0, 0, 0], "station 1 md_m"),
    ([0, 10, 20], [0, 0.1, 0.1], [0, 0, math.nan], "station 2 azimuth_rad"),
])
def test_bad_stations_are_named(md: list[float], inc: list[float], azi: list[float], needle: str) -> None:
    with pytest.raises(InvalidInputError) as info:
        minimum_curvature(md, inc, azi)
    assert needle in str(info.value)
