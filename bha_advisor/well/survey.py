"""Minimum-curvature survey calculations (pure numpy, SI: metres and radians).

The public functions validate once, at the boundary, and raise InvalidInputError naming the
station; the inner function trusts its arrays. The dogleg uses the haversine form,
sin^2(b/2) = sin^2((I2-I1)/2) + sin I1 sin I2 sin^2((A2-A1)/2), which is accurate for the
small doglegs of real surveys where the arccos form loses digits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bha_advisor.errors import InvalidInputError
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M, DLS_COURSE_100FT_M, RAD_PER_DEG

SMALL_DOGLEG_RAD = 1e-4  # below this the ratio factor uses its series 1 + b^2/12 + b^4/120


@dataclass(frozen=True)
class SurveyPath:
    """Stations and the minimum-curvature path through them (arrays of equal length).

    Interval quantities (dogleg, DLS, build rate) are given at the lower station of each
    interval, with 0 at the first station.
    """

    md_m: np.ndarray
    inclination_rad: np.ndarray
    azimuth_rad: np.ndarray
    tvd_m: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray
    dogleg_rad: np.ndarray
    dls_deg_per_30m: np.ndarray
    dls_deg_per_100ft: np.ndarray
    build_rate_deg_per_30m: np.ndarray


def validate_stations(md_m: np.ndarray, inclination_rad: np.ndarray, azimuth_rad: np.ndarray) -> None:
    """Raise InvalidInputError for a bad station: non-finite, inc outside [0, pi), md not increasing."""
    if not (md_m.shape == inclination_rad.shape == azimuth_rad.shape) or md_m.ndim != 1:
        raise InvalidInputError("stations", (md_m.shape, inclination_rad.shape, azimuth_rad.shape),
                                "three 1-D arrays of equal length")
    for name, arr in (("md_m", md_m), ("inclination_rad", inclination_rad), ("azimuth_rad", azimuth_rad)):
        bad = ~np.isfinite(arr)
        if bad.any():
            k = int(np.argmax(bad))
            raise InvalidInputError(f"station {k} {name}", float(arr[k]), "a finite number")
    bad = (inclination_rad < 0.0) | (inclination_rad >= math.pi)
    if bad.any():
        k = int(np.argmax(bad))
        raise InvalidInputError(f"station {k} inclination_rad", float(inclination_rad[k]), "[0, pi) rad")
    step = np.diff(md_m)
    bad = step <= 0.0
    if bad.any():
        k = int(np.argmax(bad)) + 1
        raise InvalidInputError(f"station {k} md_m", float(md_m[k]),
                                f"> the previous station's md_m = {float(md_m[k - 1])!r}")


def dogleg_rad(inc1: np.ndarray, azi1: np.ndarray, inc2: np.ndarray, azi2: np.ndarray) -> np.ndarray:
    """Dogleg angle between two directions (haversine form), rad."""
    h = np.sin(0.5 * (inc2 - inc1)) ** 2 + np.sin(inc1) * np.sin(inc2) * np.sin(0.5 * (azi2 - azi1)) ** 2
    out: np.ndarray = 2.0 * np.arcsin(np.sqrt(np.clip(h, 0.0, 1.0)))
    return out


def ratio_factor(dogleg: np.ndarray) -> np.ndarray:
    """RF = (2/b) tan(b/2), with its series below SMALL_DOGLEG_RAD."""
    b = np.asarray(dogleg, dtype=float)
    small = b < SMALL_DOGLEG_RAD
    safe = np.where(small, 1.0, b)
    return np.where(small, 1.0 + b * b / 12.0 + b**4 / 120.0, 2.0 / safe * np.tan(0.5 * safe))


def _minimum_curvature(md: np.ndarray, inc: np.ndarray, azi: np.ndarray,
                       tie_in: tuple[float, float, float]) -> SurveyPath:
    dmd = np.diff(md)
    i1, i2, a1, a2 = inc[:-1], inc[1:], azi[:-1], azi[1:]
    b = dogleg_rad(i1, a1, i2, a2)
    half = 0.5 * dmd * ratio_factor(b)
    s1, s2 = np.sin(i1), np.sin(i2)
    dn = half * (s1 * np.cos(a1) + s2 * np.cos(a2))
    de = half * (s1 * np.sin(a1) + s2 * np.sin(a2))
    dv = half * (np.cos(i1) + np.cos(i2))
    tvd0, n0, e0 = tie_in
    zero = np.zeros(1)
    dog = np.concatenate([zero, b])
    per_m = np.concatenate([zero, b / dmd])
    build = np.concatenate([zero, (i2 - i1) / dmd]) * DEG_PER_RAD * DLS_COURSE_30M_M
    return SurveyPath(
        md_m=md, inclination_rad=inc, azimuth_rad=azi,
        tvd_m=tvd0 + np.concatenate([zero, np.cumsum(dv)]),
        north_m=n0 + np.concatenate([zero, np.cumsum(dn)]),
        east_m=e0 + np.concatenate([zero, np.cumsum(de)]),
        dogleg_rad=dog,
        dls_deg_per_30m=per_m * DEG_PER_RAD * DLS_COURSE_30M_M,
        dls_deg_per_100ft=per_m * DEG_PER_RAD * DLS_COURSE_100FT_M,
        build_rate_deg_per_30m=build,
    )


def minimum_curvature(md_m: object, inclination_rad: object, azimuth_rad: object,
                      tie_in: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> SurveyPath:
    """The minimum-curvature path through survey stations (m, rad).

    Args:
        md_m: Measured depths (m), strictly increasing.
        inclination_rad: Inclinations from vertical (rad), in [0, pi).
        azimuth_rad: Azimuths from north (rad).
        tie_in: (TVD, north, east) of the first station (m).

    Raises:
        InvalidInputError: naming the station and the value.
    """
    md = np.asarray(md_m, dtype=float)
    inc = np.asarray(inclination_rad, dtype=float)
    azi = np.asarray(azimuth_rad, dtype=float)
    validate_stations(md, inc, azi)
    return _minimum_curvature(md, inc, azi, tie_in)


def minimum_curvature_deg(md_m: object, inclination_deg: object, azimuth_deg: object,
                          tie_in: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> SurveyPath:
    """As :func:`minimum_curvature`, from degrees (the units of survey listings)."""
    return minimum_curvature(md_m, np.asarray(inclination_deg, dtype=float) * RAD_PER_DEG,
                             np.asarray(azimuth_deg, dtype=float) * RAD_PER_DEG, tie_in)
