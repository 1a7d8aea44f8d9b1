"""How the views draw the twin's projection in the well-path panels (numpy only).

An advisory carries the twin's projection as two stations, at the bit and ahead of it, each
with its inclination and azimuth, their 1 sigma and its position (TVD, north, east) by minimum
curvature from the tie-in. The views draw those positions as they are, the line from the bit
to the station ahead, and the 1 sigma of the direction at the station ahead as a cone: lines
from the bit to the station ahead moved by (ahead length) x sigma across the hole, along the
inclination (the vertical section shows it) and along the azimuth (the plan view shows it).
Nothing here projects: every point is a field of the advisory or this small-angle drawing of
its sigma.

The well plan (:func:`drawn_plan`) is drawn in the same frame: the plan's minimum-curvature
path (:mod:`bha_advisor.well.plan`), moved so that its point at the first survey station's md
lies on that station (the tie of the replay's ``plan`` block,
:mod:`bha_advisor.jobs.plan_block`: a bag carries no absolute position), from that md to the
plan's end; its stations as they are and the arcs between them sampled every
:data:`PLAN_STEP_M`.

Coordinates: the vertical section is (VS along an azimuth, TVD down), the plan view
(east, -north) because image y grows down, the 3D view (east, north, up).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from bha_advisor.well.plan import WellPlan, point_at

POSITION_FIELDS = ("tvd_m", "north_m", "east_m")


@dataclass(frozen=True, slots=True)
class DrawnStation:
    """One projected station as the advisory carries it (SI, angles in rad)."""

    md_m: float
    inclination_rad: float
    inclination_sigma_rad: float
    azimuth_rad: float
    azimuth_sigma_rad: float
    tvd_m: float
    north_m: float
    east_m: float

    @property
    def position(self) -> np.ndarray:
        """(TVD, north, east) in m."""
        return np.array([self.tvd_m, self.north_m, self.east_m], dtype=float)


@dataclass(frozen=True, slots=True)
class DrawnProjection:
    """The twin's projection of one advisory: the station at the bit and the one ahead."""

    bit: DrawnStation
    ahead: DrawnStation

    def drawable(self) -> bool:
        """Both positions and the ahead direction with its sigma are finite numbers."""
        a = self.ahead
        values = (*self.bit.position, *a.position, self.bit.md_m, a.md_m, a.inclination_rad,
                  a.inclination_sigma_rad, a.azimuth_rad, a.azimuth_sigma_rad)
        return all(math.isfinite(v) for v in values)

    def line(self) -> np.ndarray:
        """(2, 3): the bit and the station ahead, (TVD, north, east) in m."""
        return np.vstack([self.bit.position, self.ahead.position])

    def sigma_ends(self) -> np.ndarray:
        """(4, 3): the station ahead moved by -/+ 1 sigma of inclination, then -/+ 1 sigma of azimuth.

        The displacement is (ahead md - bit md) x sigma across the hole: along
        d(direction)/d(inclination) for the inclination, along sin(inclination) x
        d(direction)/d(azimuth) for the azimuth.
        """
        a = self.ahead
        length = a.md_m - self.bit.md_m
        th, az = a.inclination_rad, a.azimuth_rad
        e_inc = np.array([-math.sin(th), math.cos(th) * math.cos(az), math.cos(th) * math.sin(az)])
        e_azi = np.array([0.0, -math.sin(az), math.cos(az)])
        d_inc = length * a.inclination_sigma_rad * e_inc
        d_azi = length * a.azimuth_sigma_rad * math.sin(th) * e_azi
        p = a.position
        return np.vstack([p - d_inc, p + d_inc, p - d_azi, p + d_azi])

    def sigma_lines(self) -> list[np.ndarray]:
        """The cone: one (2, 3) line from the bit to each of :meth:`sigma_ends`."""
        return [np.vstack([self.bit.position, e]) for e in self.sigma_ends()]


def section_xy(points: np.ndarray, azimuth_rad: float) -> np.ndarray:
    """(n, 2) vertical section (VS along ``azimuth_rad``, TVD) of (n, 3) (TVD, north, east) points."""
    p = np.atleast_2d(points)
    return np.column_stack([p[:, 1] * math.cos(azimuth_rad) + p[:, 2] * math.sin(azimuth_rad), p[:, 0]])


def plan_xy(points: np.ndarray) -> np.ndarray:
    """(n, 2) plan view (east, -north) of (n, 3) (TVD, north, east) points (image y grows down)."""
    p = np.atleast_2d(points)
    return np.column_stack([p[:, 2], -p[:, 1]])


def enu(points: np.ndarray) -> np.ndarray:
    """(n, 3) (east, north, up) of (n, 3) (TVD, north, east) points."""
    p = np.atleast_2d(points)
    return np.column_stack([p[:, 2], p[:, 1], -p[:, 0]])


INCLINATION_CONE = slice(0, 2)  # the sigma lines the vertical section draws
AZIMUTH_CONE = slice(2, 4)  # the sigma lines the plan view draws


PLAN_STEP_M = 10.0  # m: the plan's arcs are drawn through points at most this far apart in md


@dataclass(frozen=True, slots=True)
class DrawnPlan:
    """The plan as the views draw it, in their frame: (TVD, north, east) in m."""

    station_md_m: np.ndarray  # (k,) the plan file's stations drawn (md >= the tie md)
    stations: np.ndarray  # (k, 3) their positions
    md_m: np.ndarray  # (m,) the points of the line
    line: np.ndarray  # (m, 3) the plan's path through them (tie point, arcs sampled, stations)

    def until(self, md_m: float) -> DrawnPlan:
        """The part of the plan at or above ``md_m`` (at least its first two points)."""
        n = max(int(np.searchsorted(self.md_m, md_m, side="right")), 2)
        k = int(np.searchsorted(self.station_md_m, md_m, side="right"))
        return DrawnPlan(self.station_md_m[:k], self.stations[:k], self.md_m[:n], self.line[:n])


def drawn_plan(plan: WellPlan, tie_md_m: float,
               tie_in: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> DrawnPlan | None:
    """The plan from ``tie_md_m`` to its end, its point at ``tie_md_m`` placed at ``tie_in``
    (TVD, north, east of the first survey station); None when the tie md is beyond the plan's end
    or not finite."""
    md = plan.md_m
    end = float(md[-1])
    if not (math.isfinite(tie_md_m) and tie_md_m < end):
        return None
    start = max(tie_md_m, float(md[0]))
    knots = np.unique(np.concatenate([[start], md[md > start]]))
    pts = [start]
    for a, b in itertools.pairwise(knots):
        n = max(1, math.ceil((float(b) - float(a)) / PLAN_STEP_M))
        pts += [float(a) + (float(b) - float(a)) * j / n for j in range(1, n)] + [float(b)]
    line_md = np.array(pts)
    tie_ned, _ = point_at(plan, tie_md_m)
    shift = np.array(tie_in, dtype=float) - np.array([tie_ned[2], tie_ned[0], tie_ned[1]])
    ned = np.array([point_at(plan, float(m))[0] for m in line_md])
    line = ned[:, [2, 0, 1]] + shift
    keep = md >= start
    stations = plan.positions[keep][:, [2, 0, 1]] + shift
    return DrawnPlan(md[keep].copy(), stations, line_md, line)
