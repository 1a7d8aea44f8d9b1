"""A well plan against the drilled well (pure numpy/math, SI: metres and radians).

The plan is a list of stations (md, inclination, azimuth) joined by minimum curvature
(:mod:`bha_advisor.well.survey`): between two stations the path is the circular arc (or the
straight line) that the minimum-curvature positions assume, so any md on the plan has an
exact position and tangent. Coordinates are (north, east, down): the tangent is
t = (sin θ cos α, sin θ sin α, cos θ), the high-side vector h = (cos θ cos α, cos θ sin α, −sin θ)
and the right vector r = (−sin α, cos α, 0).

- :func:`closest_point` finds the point of the plan nearest to a position (exact per arc: the
  projection onto the arc's circle, refined by Newton on (q − p)·t = 0).
- :func:`offset_from_plan` splits the offset from that point into along-hole, high side
  (> 0: above the plan) and right (> 0: right of the plan), in the plane normal to the plan's
  tangent, and in σ of the position.
- :func:`arc_back` is the one circular arc from the bit's attitude to the plan's attitude a
  chosen look-ahead further (docs/model.md, the plan against actual): dogleg β = acos(t0·t1),
  DLS = β / look-ahead, toolface γ = atan2(p·r, p·h) with p = t1 − (t0·t1) t0 (0 = high side,
  π/2 = right). It brings the bit onto the plan's direction, not its position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bha_advisor.errors import InvalidInputError
from bha_advisor.well.geometry import MIN_SIN_INCLINATION
from bha_advisor.well.survey import SurveyPath, minimum_curvature

SMALL_ARC_RAD = 1e-4  # below this dogleg an interval's coefficients use their series
NEWTON_STEPS = 4  # refinements of the closest point on one interval (quadratic convergence)
MIN_LOOK_AHEAD_M = 1e-3  # m: a shorter look-ahead has no meaningful curvature


def unit_tangent(inclination_rad: float, azimuth_rad: float) -> np.ndarray:
    """t = (sin θ cos α, sin θ sin α, cos θ) in (north, east, down)."""
    s = math.sin(inclination_rad)
    return np.array([s * math.cos(azimuth_rad), s * math.sin(azimuth_rad), math.cos(inclination_rad)])


def high_right(inclination_rad: float, azimuth_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """The high-side and right unit vectors normal to the tangent (at θ = 0, along and right of α)."""
    c = math.cos(inclination_rad)
    ca, sa = math.cos(azimuth_rad), math.sin(azimuth_rad)
    return np.array([c * ca, c * sa, -math.sin(inclination_rad)]), np.array([-sa, ca, 0.0])


def attitude_of(t: np.ndarray) -> tuple[float, float]:
    """(inclination, azimuth in [0, 2π)) of a unit tangent; azimuth 0 where it is vertical."""
    horizontal = math.hypot(float(t[0]), float(t[1]))
    inc = math.atan2(horizontal, float(t[2]))
    azi = math.atan2(float(t[1]), float(t[0])) % (2.0 * math.pi) if horizontal > 0.0 else 0.0
    return inc, azi


@dataclass(frozen=True)
class WellPlan:
    """A plan: its minimum-curvature path, the station tangents and positions (n × 3, NED)."""

    path: SurveyPath
    tangents: np.ndarray
    positions: np.ndarray
    source: str = "plan"

    @property
    def md_m(self) -> np.ndarray:
        return self.path.md_m


def plan_from_stations(md_m: object, inclination_rad: object, azimuth_rad: object,
                       tie_in: tuple[float, float, float] = (0.0, 0.0, 0.0),
                       source: str = "plan") -> WellPlan:
    """The plan through at least two stations (m, rad), tied in at (TVD, north, east) of the first.

    Raises:
        InvalidInputError: fewer than two stations, or a station :func:`minimum_curvature` refuses.
    """
    md = np.asarray(md_m, dtype=float)
    if md.ndim != 1 or md.size < 2:
        raise InvalidInputError(f"{source} stations", int(md.size), "at least two stations (md, inc, azi)")
    path = minimum_curvature(md, inclination_rad, azimuth_rad, tie_in)
    inc, azi = path.inclination_rad, path.azimuth_rad
    tangents = np.stack([np.sin(inc) * np.cos(azi), np.sin(inc) * np.sin(azi), np.cos(inc)], axis=1)
    positions = np.stack([path.north_m, path.east_m, path.tvd_m], axis=1)
    return WellPlan(path, tangents, positions, source)


def _coefficients(s: float, beta: float) -> tuple[float, float, float, float]:
    """Along an arc of dogleg β at fraction s: p = p1 + L (a t1 + b (t2 − cos β t1)) and
    t ∝ c t1 + d (t2 − cos β t1); a = sin(sβ)/β, b = (1 − cos sβ)/(β sin β), c = cos sβ,
    d = sin(sβ)/sin β (series for small β)."""
    if beta < SMALL_ARC_RAD:
        b2 = beta * beta
        return (s * (1.0 - s * s * b2 / 6.0), 0.5 * s * s * (1.0 + (1.0 - s * s) * b2 / 12.0),
                1.0 - 0.5 * s * s * b2, s * (1.0 + (1.0 - s * s) * b2 / 6.0))
    sb = s * beta
    return (math.sin(sb) / beta, (1.0 - math.cos(sb)) / (beta * math.sin(beta)), math.cos(sb),
            math.sin(sb) / math.sin(beta))


def _on_interval(plan: WellPlan, k: int, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and unit tangent at fraction s of interval k (stations k, k + 1)."""
    t1, t2 = plan.tangents[k], plan.tangents[k + 1]
    beta = float(plan.path.dogleg_rad[k + 1])
    length = float(plan.md_m[k + 1] - plan.md_m[k])
    a, b, c, d = _coefficients(s, beta)
    w = t2 - math.cos(beta) * t1
    pos = plan.positions[k] + length * (a * t1 + b * w)
    t = c * t1 + d * w
    return pos, t / float(np.linalg.norm(t))


def interval_of(plan: WellPlan, md_m: float) -> tuple[int, float]:
    """The interval index and fraction of an md, clamped to the plan's ends."""
    md = plan.md_m
    k = int(np.clip(np.searchsorted(md, md_m, side="right") - 1, 0, md.size - 2))
    s = (md_m - float(md[k])) / float(md[k + 1] - md[k])
    return k, min(max(s, 0.0), 1.0)


def point_at(plan: WellPlan, md_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Position (north, east, down; m) and unit tangent of the plan at an md (clamped to its ends)."""
    k, s = interval_of(plan, md_m)
    return _on_interval(plan, k, s)


def points_at(plan: WellPlan, md_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`point_at` of an array of md: positions and unit tangents (each n x 3), NaN md -> NaN.

    The same arcs in columns: interval by ``searchsorted``, the coefficients of
    :func:`_coefficients` with their series below :data:`SMALL_ARC_RAD`.
    """
    md = np.asarray(md_m, dtype=float)
    mds = plan.md_m
    known = np.isfinite(md)
    k = np.clip(np.searchsorted(mds, np.where(known, md, mds[0]), side="right") - 1, 0, mds.size - 2)
    length = mds[k + 1] - mds[k]
    s = np.clip((np.where(known, md, mds[0]) - mds[k]) / length, 0.0, 1.0)
    beta = plan.path.dogleg_rad[k + 1]
    small = beta < SMALL_ARC_RAD
    bb = np.where(small, SMALL_ARC_RAD, beta)
    sb = s * bb
    b2 = beta * beta
    a = np.where(small, s * (1.0 - s * s * b2 / 6.0), np.sin(sb) / bb)
    b = np.where(small, 0.5 * s * s * (1.0 + (1.0 - s * s) * b2 / 12.0),
                 (1.0 - np.cos(sb)) / (bb * np.sin(bb)))
    c = np.where(small, 1.0 - 0.5 * s * s * b2, np.cos(sb))
    d = np.where(small, s * (1.0 + (1.0 - s * s) * b2 / 6.0), np.sin(sb) / np.sin(bb))
    t1, t2 = plan.tangents[k], plan.tangents[k + 1]
    w = t2 - np.cos(beta)[:, None] * t1
    pos = plan.positions[k] + length[:, None] * (a[:, None] * t1 + b[:, None] * w)
    t = c[:, None] * t1 + d[:, None] * w
    t = t / np.linalg.norm(t, axis=1)[:, None]
    pos[~known] = np.nan
    t[~known] = np.nan
    return pos, t


def frames_of(inclination_rad: np.ndarray, azimuth_rad: np.ndarray) -> tuple[np.ndarray, ...]:
    """:func:`unit_tangent` and :func:`high_right` of arrays of attitudes: t, h, r (each n x 3)."""
    si, ci = np.sin(inclination_rad), np.cos(inclination_rad)
    sa, ca = np.sin(azimuth_rad), np.cos(azimuth_rad)
    t = np.stack([si * ca, si * sa, ci], axis=1)
    h = np.stack([ci * ca, ci * sa, -si], axis=1)
    r = np.stack([-sa, ca, np.zeros_like(sa)], axis=1)
    return t, h, r


def attitudes_of(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`attitude_of` of unit tangents (n x 3): inclination, azimuth in [0, 2 pi) (0 when vertical)."""
    horizontal = np.hypot(t[:, 0], t[:, 1])
    inc = np.arctan2(horizontal, t[:, 2])
    azi = np.where(horizontal > 0.0, np.arctan2(t[:, 1], t[:, 0]) % (2.0 * math.pi), 0.0)
    return inc, azi


def arcs_between(t0: np.ndarray, h0: np.ndarray, r0: np.ndarray, t1: np.ndarray,
                 length_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`arc_between` in columns, from the frames (n x 3) at the start: dogleg, curvature, toolface."""
    cos_b = np.einsum("ij,ij->i", t0, t1)
    p = t1 - cos_b[:, None] * t0
    sin_b = np.linalg.norm(p, axis=1)
    beta = np.arctan2(sin_b, cos_b)
    toolface = np.where(sin_b > 0.0, np.arctan2(np.einsum("ij,ij->i", p, r0), np.einsum("ij,ij->i", p, h0)),
                        0.0)
    return beta, beta / length_m, toolface


def _closest_on_interval(plan: WellPlan, k: int, q: np.ndarray) -> tuple[float, float]:
    """(fraction, squared distance) of the point of interval k nearest to q."""
    t1, t2 = plan.tangents[k], plan.tangents[k + 1]
    beta = float(plan.path.dogleg_rad[k + 1])
    length = float(plan.md_m[k + 1] - plan.md_m[k])
    p1 = plan.positions[k]
    if beta < SMALL_ARC_RAD:
        chord = plan.positions[k + 1] - p1
        s = float(np.dot(q - p1, chord) / max(float(np.dot(chord, chord)), 1e-300))
    else:  # the arc's circle: centre c = p1 + R u, angle phi* = atan2(d·t1, −d·u)
        u = (t2 - math.cos(beta) * t1) / math.sin(beta)
        d = q - (p1 + (length / beta) * u)
        s = math.atan2(float(np.dot(d, t1)), -float(np.dot(d, u))) / beta
    s = min(max(s, 0.0), 1.0)
    for _ in range(NEWTON_STEPS):  # f(s) = (p(s) − q)·t(s) = 0, f' = L + (p − q)·dt/ds
        pos, t = _on_interval(plan, k, s)
        diff = pos - q
        f = float(np.dot(diff, t))
        w = t2 - math.cos(beta) * t1
        normal = w - float(np.dot(w, t)) * t  # ∝ dt/ds: in the arc's plane, normal to t
        nn = float(np.linalg.norm(normal))
        curv = beta * float(np.dot(diff, normal)) / nn if nn > 0.0 and beta > 0.0 else 0.0
        fp = length + curv
        if fp <= 0.0:
            break
        s_new = min(max(s - f / fp, 0.0), 1.0)
        if s_new == s:
            break
        s = s_new
    pos, _ = _on_interval(plan, k, s)
    diff = pos - q
    return s, float(np.dot(diff, diff))


def closest_point(plan: WellPlan, position_ned: object) -> tuple[float, np.ndarray, np.ndarray]:
    """The plan's md, position and unit tangent nearest to a position (north, east, down; m).

    Every interval is searched (a plan may come back near itself); the nearest wins.

    Raises:
        InvalidInputError: a position that is not three finite numbers.
    """
    q = np.asarray(position_ned, dtype=float)
    if q.shape != (3,) or not np.isfinite(q).all():
        raise InvalidInputError("position_ned_m", q.tolist() if q.size <= 3 else q.shape,
                                "three finite numbers (north, east, down)")
    best_k, best_s, best_d2 = 0, 0.0, math.inf
    for k in range(plan.md_m.size - 1):
        s, d2 = _closest_on_interval(plan, k, q)
        if d2 < best_d2:
            best_k, best_s, best_d2 = k, s, d2
    md = float(plan.md_m[best_k] + best_s * (plan.md_m[best_k + 1] - plan.md_m[best_k]))
    pos, t = _on_interval(plan, best_k, best_s)
    return md, pos, t


@dataclass(frozen=True)
class PlanOffset:
    """Where a position stands against the plan (m; σ where a position σ was given, else NaN).

    ``plan_md_m`` is the plan's nearest md; ``high_m`` > 0 above the plan (high side),
    ``right_m`` > 0 right of it, ``along_m`` along the plan's tangent (non-zero only beyond
    the plan's ends); ``distance_sigma`` is √((high/σ_high)² + (right/σ_right)²).
    """

    plan_md_m: float
    plan_inclination_rad: float
    plan_azimuth_rad: float
    high_m: float
    right_m: float
    along_m: float
    high_sigma: float
    right_sigma: float
    distance_sigma: float

    @property
    def distance_m(self) -> float:
        return math.hypot(self.high_m, self.right_m)


def offset_from_plan(plan: WellPlan, position_ned: object, sigma_high_m: float = math.nan,
                     sigma_right_m: float = math.nan) -> PlanOffset:
    """The offset of a position from the plan's nearest point, split high/low and left/right.

    The split is in the plane normal to the plan's tangent there, with the plan's high-side
    and right vectors; σ_high and σ_right are the position's 1 σ along those (m).

    Raises:
        InvalidInputError: a bad position, or a σ that is not positive (NaN: no σ).
    """
    for name, sig in (("sigma_high_m", sigma_high_m), ("sigma_right_m", sigma_right_m)):
        if not (math.isnan(sig) or (math.isfinite(sig) and sig > 0.0)):
            raise InvalidInputError(name, sig, "> 0 m (or NaN: no sigma)")
    md, pos, t = closest_point(plan, position_ned)
    inc, azi = attitude_of(t)
    h, r = high_right(inc, azi)
    d = np.asarray(position_ned, dtype=float) - pos
    high, right = float(np.dot(d, h)), float(np.dot(d, r))
    hs, rs = high / sigma_high_m, right / sigma_right_m
    return PlanOffset(md, inc, azi, high, right, float(np.dot(d, t)), hs, rs, math.hypot(hs, rs))


@dataclass(frozen=True)
class ArcBack:
    """The one circular arc from the bit's attitude to the plan's attitude ``look_ahead_m`` on.

    ``dogleg_rad`` = β, ``curvature_per_m`` = β / look-ahead, ``toolface_rad`` in (−π, π]
    (0 = high side, π/2 = right; 0 when β = 0); ``target_md_m`` is the plan's md aimed at.
    """

    look_ahead_m: float
    target_md_m: float
    target_inclination_rad: float
    target_azimuth_rad: float
    dogleg_rad: float
    curvature_per_m: float
    toolface_rad: float


def arc_between(inclination0_rad: float, azimuth0_rad: float, inclination1_rad: float,
                azimuth1_rad: float, length_m: float) -> tuple[float, float, float]:
    """(dogleg, curvature 1/m, toolface) of the circular arc of ``length_m`` from attitude 0 to 1."""
    t0, t1 = unit_tangent(inclination0_rad, azimuth0_rad), unit_tangent(inclination1_rad, azimuth1_rad)
    cos_b = float(np.dot(t0, t1))
    p = t1 - cos_b * t0
    sin_b = float(np.linalg.norm(p))
    beta = math.atan2(sin_b, cos_b)  # acos(t0·t1), without its loss of digits near 0
    h, r = high_right(inclination0_rad, azimuth0_rad)
    toolface = math.atan2(float(np.dot(p, r)), float(np.dot(p, h))) if sin_b > 0.0 else 0.0
    return beta, beta / length_m, toolface


def arc_back(plan: WellPlan, plan_md_m: float, bit_inclination_rad: float, bit_azimuth_rad: float,
             look_ahead_m: float) -> ArcBack:
    """The arc that turns the bit's direction onto the plan's at ``plan_md_m + look_ahead_m``.

    Raises:
        InvalidInputError: a look-ahead shorter than MIN_LOOK_AHEAD_M or not finite, or a
            non-finite attitude or md.
    """
    if not (math.isfinite(look_ahead_m) and look_ahead_m >= MIN_LOOK_AHEAD_M):
        raise InvalidInputError("look_ahead_m", look_ahead_m, f">= {MIN_LOOK_AHEAD_M} m")
    for name, v in (("plan_md_m", plan_md_m), ("bit_inclination_rad", bit_inclination_rad),
                    ("bit_azimuth_rad", bit_azimuth_rad)):
        if not math.isfinite(v):
            raise InvalidInputError(name, v, "a finite number")
    target_md = plan_md_m + look_ahead_m
    _, t1 = point_at(plan, target_md)
    inc1, azi1 = attitude_of(t1)
    beta, curvature, toolface = arc_between(bit_inclination_rad, bit_azimuth_rad, inc1, azi1, look_ahead_m)
    return ArcBack(look_ahead_m, min(target_md, float(plan.md_m[-1])), inc1, azi1, beta, curvature, toolface)


ANGLE_STEP_RAD = 1e-7  # rad: the finite-difference step of the position sensitivities


def station_position_sigmas(md_m: np.ndarray, inclination_rad: np.ndarray, azimuth_rad: np.ndarray,
                            inclination_sigma_rad: float, cross_axial_sigma_rad: float) -> np.ndarray:
    """1 σ covariance (n × 3 × 3, NED, m²) of minimum-curvature station positions.

    Each station's inclination and azimuth carry independent noise (σθ, and σ_cross / sin θ in
    azimuth, the azimuth noise floored as :func:`bha_advisor.well.geometry.march` floors
    sin θ); the first station's position is the tie-in (exact). Propagated linearly, the
    sensitivities by central differences of :func:`minimum_curvature`.
    """
    md = np.asarray(md_m, dtype=float)
    inc = np.asarray(inclination_rad, dtype=float)
    azi = np.asarray(azimuth_rad, dtype=float)
    n = md.size
    cov = np.zeros((n, 3, 3))
    sig_a = cross_axial_sigma_rad / np.maximum(np.sin(inc), MIN_SIN_INCLINATION)

    def pos(i: np.ndarray, a: np.ndarray) -> np.ndarray:
        p = minimum_curvature(md, i, a)
        return np.stack([p.north_m, p.east_m, p.tvd_m], axis=1)

    for j in range(n):
        for arr, sig in ((0, inclination_sigma_rad), (1, float(sig_a[j]))):
            hi_i, lo_i, hi_a, lo_a = inc.copy(), inc.copy(), azi.copy(), azi.copy()
            if arr == 0:  # one-sided at the ends of [0, pi)
                lo_i[j] = max(float(inc[j]) - ANGLE_STEP_RAD, 0.0)
                hi_i[j] = min(float(inc[j]) + ANGLE_STEP_RAD, math.pi - ANGLE_STEP_RAD)
                width = float(hi_i[j] - lo_i[j])
            else:
                hi_a[j] += ANGLE_STEP_RAD
                lo_a[j] -= ANGLE_STEP_RAD
                width = 2.0 * ANGLE_STEP_RAD
            jac = (pos(hi_i, hi_a) - pos(lo_i, lo_a)) / width  # n × 3: d position / d angle
            cov += sig * sig * jac[:, :, None] * jac[:, None, :]
    return cov


def sigma_along(covariance: np.ndarray, direction: np.ndarray) -> float:
    """1 σ (m) of a position along a unit direction; NaN where it is zero (no σ)."""
    var = float(direction @ covariance @ direction)
    return math.sqrt(var) if var > 0.0 else math.nan
