"""Projection of the hole direction along the md (pure numpy/math, SI: metres and radians).

The hole tangent is carried as (inclination, azimuth). Over a stretch of md the curvature
splits into a build part Kb (in the vertical plane) and a right part Kr (normal to it); for
the stationary model the build part is affine in sin(theta) (docs/model.md §3, §9), so one stretch
is described by three numbers:

    d(theta)/ds = a + b sin(theta)          (build curvature, 1/m)
    d(alpha)/ds = c / sin(theta)            (right curvature c, 1/m)

:func:`march` integrates that in steps of at most ``max_step_m`` with the midpoint rule (the
gravity term depends on theta: integrate, don't extrapolate), and in at most
:data:`MAX_MARCH_STEPS` steps (a stretch longer than that many steps takes longer ones), so
that no length costs more than a bounded amount of work. Near the vertical the azimuth
rate is bounded by flooring sin(theta) at :data:`MIN_SIN_INCLINATION` (the azimuth is not
defined there). Positions (TVD, north, east) of projected stations follow by minimum
curvature, :func:`min_curvature_step`, the same arithmetic as :mod:`bha_advisor.well.survey`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, overload

import numpy as np

MAX_STEP_M = 1.0  # m: the longest integration step of a projection
MAX_MARCH_STEPS = 100_000  # steps of one march at most (longer stretches take longer steps): bounded work
MIN_SIN_INCLINATION = math.sin(math.radians(0.5))  # sin(theta) floor of the azimuth rate (0.5 deg)
SMALL_DOGLEG_RAD = 1e-4  # below this the ratio factor uses its series (as well/survey.py)
TWO_PI = 2.0 * math.pi


def wrap_angle(delta_rad: float) -> float:
    """An angle difference wrapped into (-pi, pi]: a turn across north stays small."""
    d = math.fmod(delta_rad + math.pi, TWO_PI)
    if d <= 0.0:
        d += TWO_PI
    return d - math.pi


def wrap_azimuth(azimuth_rad: float) -> float:
    """An azimuth into [0, 2 pi)."""
    a = math.fmod(azimuth_rad, TWO_PI)
    return a + TWO_PI if a < 0.0 else a


@dataclass(frozen=True, slots=True)
class Attitude:
    """A projected station: md (m), inclination and azimuth (rad)."""

    md_m: float
    inclination_rad: float
    azimuth_rad: float


@overload
def march(inclination_rad: float, azimuth_rad: float, length_m: float, a_per_m: float, b_per_m: float,
          c_per_m: float, max_step_m: float = MAX_STEP_M) -> tuple[float, float, float, float]: ...
@overload
def march(inclination_rad: np.ndarray, azimuth_rad: np.ndarray, length_m: np.ndarray,
          a_per_m: np.ndarray | float, b_per_m: np.ndarray | float, c_per_m: np.ndarray | float,
          max_step_m: float = MAX_STEP_M) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...
def march(
    inclination_rad: Any,
    azimuth_rad: Any,
    length_m: Any,
    a_per_m: Any,
    b_per_m: Any,
    c_per_m: Any,
    max_step_m: float = MAX_STEP_M,
) -> Any:
    """Integrate theta' = a + b sin(theta), alpha' = c / sin(theta) over ``length_m``.

    Returns (inclination, azimuth, integral of sin(theta) ds, integral of 1/sin(theta) ds);
    the two integrals are what a linear sensitivity to a, b and c needs. The inclination is
    kept in [0, pi]; the azimuth is not wrapped (wrap it once at the end). Floats, or arrays
    (which broadcast) for many stretches at once: the same steps, element by element.
    """
    if isinstance(length_m, np.ndarray) or isinstance(inclination_rad, np.ndarray):
        return _march_columns(inclination_rad, azimuth_rad, length_m, a_per_m, b_per_m, c_per_m, max_step_m)
    if length_m <= 0.0:
        return inclination_rad, azimuth_rad, 0.0, 0.0
    if length_m <= max_step_m:  # one step: the common case of a new sample a few cm deeper
        s = math.sin(inclination_rad + 0.5 * length_m * (a_per_m + b_per_m * math.sin(inclination_rad)))
        th = min(max(inclination_rad + length_m * (a_per_m + b_per_m * s), 0.0), math.pi)
        inv = 1.0 / max(s, MIN_SIN_INCLINATION)
        return th, azimuth_rad + length_m * c_per_m * inv, length_m * s, length_m * inv
    n = min(max(1, math.ceil(length_m / max_step_m - 1e-9)), MAX_MARCH_STEPS)
    h = length_m / n
    th = inclination_rad
    int_sin = int_inv = 0.0
    floor = MIN_SIN_INCLINATION
    ha, hb, half_a, half_b = h * a_per_m, h * b_per_m, 0.5 * h * a_per_m, 0.5 * h * b_per_m
    sin = math.sin
    pi = math.pi
    for _ in range(n):
        s = sin(th + half_a + half_b * sin(th))  # sin(theta) at the step's midpoint
        th += ha + hb * s
        if th < 0.0:
            th = 0.0
        elif th > pi:
            th = pi
        int_sin += s
        int_inv += 1.0 / (s if s > floor else floor)
    int_sin *= h
    int_inv *= h
    return th, azimuth_rad + c_per_m * int_inv, int_sin, int_inv


def _march_columns(inclination_rad: Any, azimuth_rad: Any, length_m: Any, a_per_m: Any, b_per_m: Any,
                   c_per_m: Any, max_step_m: float) -> Any:
    """:func:`march` of arrays: the one-step and the stepped stretches, each in columns."""
    th0, az0, length, a, b, c = (np.array(v, dtype=np.float64) for v in np.broadcast_arrays(
        inclination_rad, azimuth_rad, length_m, a_per_m, b_per_m, c_per_m))
    th, az = th0.copy(), az0.copy()
    int_sin, int_inv = np.zeros_like(th), np.zeros_like(th)
    floor = MIN_SIN_INCLINATION
    one = (length > 0.0) & (length <= max_step_m)
    if one.any():
        t, ln, aa, bb = th0[one], length[one], a[one], b[one]
        s = np.sin(t + 0.5 * ln * (aa + bb * np.sin(t)))
        inv = 1.0 / np.maximum(s, floor)
        th[one] = np.minimum(np.maximum(t + ln * (aa + bb * s), 0.0), math.pi)
        az[one] = az0[one] + ln * c[one] * inv
        int_sin[one], int_inv[one] = ln * s, ln * inv
    many = length > max_step_m
    if many.any():
        steps = np.minimum(np.maximum(1, np.ceil(length / max_step_m - 1e-9)), MAX_MARCH_STEPS)
        for n in np.unique(steps[many]).tolist():
            sel = many & (steps == n)
            h = length[sel] / n
            ha, hb, half_a, half_b = h * a[sel], h * b[sel], 0.5 * h * a[sel], 0.5 * h * b[sel]
            t = th0[sel]
            acc_sin, acc_inv = np.zeros_like(t), np.zeros_like(t)
            for _ in range(int(n)):
                s = np.sin(t + half_a + half_b * np.sin(t))  # sin(theta) at the step's midpoint
                t = np.minimum(np.maximum(t + (ha + hb * s), 0.0), math.pi)
                acc_sin += s
                acc_inv += 1.0 / np.maximum(s, floor)
            acc_sin *= h
            acc_inv *= h
            th[sel], az[sel] = t, az0[sel] + c[sel] * acc_inv
            int_sin[sel], int_inv[sel] = acc_sin, acc_inv
    return th, az, int_sin, int_inv


@overload
def min_curvature_step(tvd_m: float, north_m: float, east_m: float, md1_m: float, inc1_rad: float,
                       azi1_rad: float, md2_m: float, inc2_rad: float,
                       azi2_rad: float) -> tuple[float, float, float]: ...
@overload
def min_curvature_step(tvd_m: Any, north_m: Any, east_m: Any, md1_m: Any, inc1_rad: Any, azi1_rad: Any,
                       md2_m: np.ndarray, inc2_rad: np.ndarray,
                       azi2_rad: np.ndarray) -> tuple[Any, Any, Any]: ...
def min_curvature_step(
    tvd_m: Any,
    north_m: Any,
    east_m: Any,
    md1_m: Any,
    inc1_rad: Any,
    azi1_rad: Any,
    md2_m: Any,
    inc2_rad: Any,
    azi2_rad: Any,
) -> Any:
    """Position (TVD, north, east) of station 2 from station 1 by minimum curvature (m).

    Floats, or arrays (which broadcast) for many steps at once.
    """
    array = np.ndarray
    if (isinstance(md2_m, array) or isinstance(inc2_rad, array) or isinstance(azi2_rad, array)
            or isinstance(md1_m, array) or isinstance(inc1_rad, array) or isinstance(azi1_rad, array)
            or isinstance(tvd_m, array)):
        return _min_curvature_columns(tvd_m, north_m, east_m, md1_m, inc1_rad, azi1_rad, md2_m, inc2_rad,
                                      azi2_rad)
    sin = math.sin
    s1, s2 = sin(inc1_rad), sin(inc2_rad)
    h = sin(0.5 * (inc2_rad - inc1_rad)) ** 2 + s1 * s2 * sin(0.5 * (azi2_rad - azi1_rad)) ** 2
    dog = 2.0 * math.asin(math.sqrt(min(max(h, 0.0), 1.0)))
    rf = (
        1.0 + dog * dog / 12.0 + dog**4 / 120.0 if dog < SMALL_DOGLEG_RAD else 2.0 / dog * math.tan(0.5 * dog)
    )
    half = 0.5 * (md2_m - md1_m) * rf
    cos = math.cos
    return (
        tvd_m + half * (cos(inc1_rad) + cos(inc2_rad)),
        north_m + half * (s1 * cos(azi1_rad) + s2 * cos(azi2_rad)),
        east_m + half * (s1 * sin(azi1_rad) + s2 * sin(azi2_rad)),
    )


def _min_curvature_columns(tvd_m: Any, north_m: Any, east_m: Any, md1_m: Any, inc1_rad: Any,
                           azi1_rad: Any, md2_m: Any, inc2_rad: Any, azi2_rad: Any) -> tuple[Any, Any, Any]:
    """:func:`min_curvature_step` of arrays."""
    h = (np.sin(0.5 * (inc2_rad - inc1_rad)) ** 2
         + np.sin(inc1_rad) * np.sin(inc2_rad) * np.sin(0.5 * (azi2_rad - azi1_rad)) ** 2)
    dog = 2.0 * np.arcsin(np.sqrt(np.minimum(np.maximum(h, 0.0), 1.0)))
    small = dog < SMALL_DOGLEG_RAD
    with np.errstate(divide="ignore", invalid="ignore"):
        rf = np.where(small, 1.0 + dog * dog / 12.0 + dog**4 / 120.0, 2.0 / dog * np.tan(0.5 * dog))
    half = 0.5 * (md2_m - md1_m) * rf
    s1, s2 = np.sin(inc1_rad), np.sin(inc2_rad)
    return (tvd_m + half * (np.cos(inc1_rad) + np.cos(inc2_rad)),
            north_m + half * (s1 * np.cos(azi1_rad) + s2 * np.cos(azi2_rad)),
            east_m + half * (s1 * np.sin(azi1_rad) + s2 * np.sin(azi2_rad)))


def interval_rates(
    md1_m: float,
    inc1_rad: float,
    azi1_rad: float,
    md2_m: float,
    inc2_rad: float,
    azi2_rad: float,
    small_inclination_rad: float,
) -> tuple[float, float]:
    """Measured build and right curvature (1/m) between two stations.

    Build: (theta2 - theta1)/dmd. Right: sin(mean theta) wrap(alpha2 - alpha1)/dmd, the turn
    across north wrapped. Where the mean inclination is below ``small_inclination_rad`` the
    right part comes from the minimum-curvature dogleg instead, sqrt(dogleg^2 - dtheta^2)/dmd
    with the sign of the wrapped azimuth change (the azimuth alone is ill-defined there).
    """
    dmd = md2_m - md1_m
    dth = inc2_rad - inc1_rad
    daz = wrap_angle(azi2_rad - azi1_rad)
    mean = 0.5 * (inc1_rad + inc2_rad)
    if mean >= small_inclination_rad:
        return dth / dmd, math.sin(mean) * daz / dmd
    h = math.sin(0.5 * dth) ** 2 + math.sin(inc1_rad) * math.sin(inc2_rad) * math.sin(0.5 * daz) ** 2
    dog = 2.0 * math.asin(math.sqrt(min(max(h, 0.0), 1.0)))
    return dth / dmd, math.copysign(math.sqrt(max(dog * dog - dth * dth, 0.0)), daz) / dmd
