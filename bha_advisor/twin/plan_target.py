"""The well plan inside the advisor: the projected bit against the plan, and the arc back to it.

With a plan (``advisor.plan_file``) and the twin on, each advisory compares the twin's
projected bit with the plan at the bit's projected md (MODEL.md §11, the plan against actual):

- **The frame.** The bags carry no absolute position: the twin's positions start from its
  tie-in at the first station it accepted, and that station is placed on the plan's point of
  the same md (as the replay summary's plan block does, :mod:`bha_advisor.jobs.plan_block`).
- **The offset.** The bit's position minus the plan's at the same md, split on the plan's
  high-side and right vectors there (> 0: above the plan, right of it); its 1 sigma per axis is
  the last station's position sigma from the survey noise
  (:func:`bha_advisor.well.plan.station_position_sigmas`) and the projected angle sigma over
  half the projected length (a chord), added in quadrature. ``sigma`` is
  hypot(high / sigma_high, right / sigma_right).
- **The arc back.** The one circular arc from the bit's attitude to the plan's attitude
  ``look_ahead_m`` further along the plan: DLS and toolface (:func:`bha_advisor.well.plan.arcs_between`),
  the required curvature (build, right) = curvature (cos toolface, sin toolface). The advisor turns
  it into the steering ratio and toolface (:func:`bha_advisor.model.rss_command.steering_setting`).

Outside the plan's md range, or without a projected position, every field is NaN and the
advisor steers to its other target. One code for one advisory and for a column of them:
the functions take arrays (the node passes one-element arrays).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M
from bha_advisor.well.plan import (
    WellPlan,
    arcs_between,
    attitudes_of,
    frames_of,
    point_at,
    points_at,
    station_position_sigmas,
)

TO30 = DEG_PER_RAD * DLS_COURSE_30M_M  # rad/m to deg/30 m


@dataclass(frozen=True)
class PlanFrame:
    """A plan placed in the twin's frame: plan-frame position = ``origin_ned_m`` + twin (north, east, TVD).

    ``covariance_ned_m2`` is the 3 x 3 covariance of the last station's position.
    """

    plan: WellPlan
    origin_ned_m: np.ndarray
    covariance_ned_m2: np.ndarray


def plan_frame(plan: WellPlan, md_m: list[float], inclination_rad: list[float], azimuth_rad: list[float],
               tie_in: tuple[float, float, float], inclination_sigma_rad: float,
               cross_axial_sigma_rad: float) -> PlanFrame:
    """The frame from the twin's accepted stations (the first is its tie-in, (TVD, north, east))."""
    tie, _ = point_at(plan, md_m[0])
    origin = tie - np.array([tie_in[1], tie_in[2], tie_in[0]])
    if len(md_m) < 2:
        cov = np.zeros((3, 3))
    else:
        cov = station_position_sigmas(np.array(md_m), np.array(inclination_rad), np.array(azimuth_rad),
                                      inclination_sigma_rad, cross_axial_sigma_rad)[-1]
    return PlanFrame(plan, origin, cov)


class PlanFields(NamedTuple):
    """The plan's part of advisories (arrays of one length, or floats for one; NaN where no plan applies)."""

    inclination_rad: Any
    azimuth_rad: Any
    high_m: Any
    right_m: Any
    sigma: Any
    arc_dls_deg_per_30m: Any
    arc_toolface_rad: Any
    arc_length_m: Any
    build_per_m: Any  # the arc's curvature on the bit's high side (1/m)
    right_per_m: Any  # and to its right


def plan_fields(frame: PlanFrame, look_ahead_m: float, survey_md_m: float, bit_md_m: np.ndarray,
                north_m: np.ndarray, east_m: np.ndarray, tvd_m: np.ndarray, inclination_rad: np.ndarray,
                azimuth_rad: np.ndarray, inclination_sigma_rad: np.ndarray,
                azimuth_sigma_rad: np.ndarray) -> PlanFields:
    """The projected bits (twin frame, arrays) against the plan, and the arcs back."""
    plan = frame.plan
    md = np.asarray(bit_md_m, dtype=float)
    inside = np.isfinite(md) & (md >= plan.md_m[0]) & (md <= plan.md_m[-1])
    inside &= np.isfinite(north_m) & np.isfinite(inclination_rad) & np.isfinite(azimuth_rad)
    md_in = np.where(inside, md, np.nan)
    pos, tangent = points_at(plan, md_in)
    q = frame.origin_ned_m + np.stack([north_m, east_m, tvd_m], axis=1)
    inc_p, azi_p = attitudes_of(tangent)
    _, h, r = frames_of(inc_p, azi_p)
    d = q - pos
    high = np.einsum("ij,ij->i", d, h)
    right = np.einsum("ij,ij->i", d, r)
    cov = frame.covariance_ned_m2
    half = 0.5 * np.maximum(md - survey_md_m, 0.0)
    var_h = np.einsum("ij,jk,ik->i", h, cov, h) + (half * inclination_sigma_rad) ** 2
    var_r = (np.einsum("ij,jk,ik->i", r, cov, r)
             + (half * azimuth_sigma_rad * np.sin(inclination_rad)) ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        sigma = np.hypot(high / np.sqrt(var_h), right / np.sqrt(var_r))
    sigma = np.where((var_h > 0.0) & (var_r > 0.0), sigma, np.nan)
    _, ahead_t = points_at(plan, md_in + look_ahead_m)
    t0, h0, r0 = frames_of(inclination_rad, azimuth_rad)
    _, curvature, toolface = arcs_between(t0, h0, r0, ahead_t, look_ahead_m)
    nan = np.full(md.shape, math.nan)

    def keep(v: np.ndarray) -> np.ndarray:
        out: np.ndarray = np.where(inside, v, nan)
        return out

    return PlanFields(keep(inc_p), keep(azi_p % (2.0 * math.pi)), keep(high), keep(right), keep(sigma),
                      keep(curvature * TO30), keep(toolface), keep(np.full(md.shape, look_ahead_m)),
                      keep(curvature * np.cos(toolface)), keep(curvature * np.sin(toolface)))


def plan_fields_at(frame: PlanFrame, look_ahead_m: float, survey_md_m: float, bit_md_m: float, north_m: float,
                   east_m: float, tvd_m: float, inclination_rad: float, azimuth_rad: float,
                   inclination_sigma_rad: float, azimuth_sigma_rad: float) -> PlanFields:
    """:func:`plan_fields` of one advisory, as floats."""
    cols = plan_fields(frame, look_ahead_m, survey_md_m, *(np.array([v], dtype=float) for v in (
        bit_md_m, north_m, east_m, tvd_m, inclination_rad, azimuth_rad, inclination_sigma_rad,
        azimuth_sigma_rad)))
    return PlanFields(*(float(v[0]) for v in cols))
