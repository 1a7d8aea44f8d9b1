"""Projection of the well with the (calibrated) model: from a survey, to the bit, and ahead.

docs/model.md §7. The inputs recorded at each bit depth are kept as *regressor rows*: for the
sample in force while the bit drilled from one depth to the next, the weight curvature
Kw(theta) = kw0 + ks sin(theta) (exactly affine in sin theta, docs/model.md §3) and the force terms
KPhi Phi_b and KPhi Phi_r (1/m). For parameters x = (g_Phi, g_w, b_b, b_r) a row gives the
stretch coefficients of :func:`bha_advisor.well.geometry.march`:

    a = g_w kw0 + g_Phi KPhi Phi_b + b_b,   b = g_w ks,   c = g_Phi KPhi Phi_r + b_r

The uncertainty is propagated linearly: the sensitivities of theta and alpha to x are the
integrals of the regressors along the path (the feedback of theta on the gravity term,
b cos(theta) L = O(1e-3), is neglected), combined with the parameter covariance grown by the
random walk over a third of the projected length (the mean of a random walk over L), plus
the noise of the start station.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from bha_advisor.model import stationary as ops
from bha_advisor.well.geometry import (
    MAX_STEP_M,
    MIN_SIN_INCLINATION,
    TWO_PI,
    march,
    min_curvature_step,
    wrap_azimuth,
)


class Row(NamedTuple):
    """One regressor row: where and when, and the model terms in force (1/m)."""

    stamp_ns: int
    bit_depth_m: float
    kw0: float
    ks: float
    k_force_build: float
    k_force_right: float


class ProjectedStation(NamedTuple):
    """A projected station with 1 sigma (rad) and its position (m, NaN when unknown).

    A named tuple: two are made for every advisory, and a tuple is built in a quarter of the
    time of a frozen dataclass.
    """

    md_m: float
    inclination_rad: float
    inclination_sigma_rad: float
    azimuth_rad: float
    azimuth_sigma_rad: float
    tvd_m: float = math.nan
    north_m: float = math.nan
    east_m: float = math.nan


NAN_STATION = ProjectedStation(math.nan, math.nan, math.nan, math.nan, math.nan)


@dataclass
class Path:
    """A path being integrated: attitude and the integrals the sensitivities need.

    s_fb, s_w, s_len: integrals of KPhi Phi_b, Kw(theta) and 1 along the md (theta row);
    s_fr, s_inv: integrals of KPhi Phi_r / sin(theta) and 1 / sin(theta) (azimuth row).
    """

    md_m: float
    inclination_rad: float
    azimuth_rad: float
    s_fb: float = 0.0
    s_w: float = 0.0
    s_len: float = 0.0
    s_fr: float = 0.0
    s_inv: float = 0.0

    def copy(self) -> Path:
        return Path(
            self.md_m,
            self.inclination_rad,
            self.azimuth_rad,
            self.s_fb,
            self.s_w,
            self.s_len,
            self.s_fr,
            self.s_inv,
        )

    def advance(
        self, to_md_m: float, x: np.ndarray | tuple[float, ...], kw0: float, ks: float, kfb: float, kfr: float
    ) -> None:
        """Integrate from ``md_m`` to ``to_md_m`` under one row's terms and parameters x."""
        length = to_md_m - self.md_m
        if length <= 0.0:
            return
        g_f, g_w, b_b, b_r = x[0], x[1], x[2], x[3]
        th, az, i_sin, i_inv = march(
            self.inclination_rad,
            self.azimuth_rad,
            length,
            g_w * kw0 + g_f * kfb + b_b,
            g_w * ks,
            g_f * kfr + b_r,
        )
        self.inclination_rad, self.azimuth_rad, self.md_m = th, az, to_md_m
        self.s_fb += kfb * length
        self.s_w += kw0 * length + ks * i_sin
        self.s_len += length
        self.s_fr += kfr * i_inv
        self.s_inv += i_inv

    def sigmas(
        self, covariance: np.ndarray, start_inclination_sigma_rad: float, start_azimuth_sigma_rad: float
    ) -> tuple[float, float]:
        """1 sigma of inclination and azimuth (rad) at the end, from the parameter covariance."""
        jt = np.array([self.s_fb, self.s_w, self.s_len, 0.0])
        ja = np.array([self.s_fr, 0.0, 0.0, self.s_inv])
        var_t = float(jt @ covariance @ jt) + start_inclination_sigma_rad**2
        var_a = float(ja @ covariance @ ja) + start_azimuth_sigma_rad**2
        return math.sqrt(max(var_t, 0.0)), math.sqrt(max(var_a, 0.0))


def quad(p: list[list[float]], q: list[float], j: tuple[Any, Any, Any, Any], extra_m: Any) -> Any:
    """j (P + Q extra_m) j^T for floats or arrays (P, Q: the twin's covariance and walk per metre).

    A zero sensitivity adds nothing, whatever the covariance holds; the walk only for
    ``extra_m`` > 0. Floats take plain arithmetic (the node's path, once per advisory).
    """
    j0, j1, j2, j3 = j
    if not (isinstance(j0, np.ndarray) or isinstance(j1, np.ndarray) or isinstance(j2, np.ndarray)
            or isinstance(j3, np.ndarray) or isinstance(extra_m, np.ndarray)):
        s = 0.0
        for a in range(4):
            ja = j[a]
            if ja:
                row = p[a]
                s += ja * (row[0] * j0 + row[1] * j1 + row[2] * j2 + row[3] * j3)
        if extra_m > 0.0:
            s += extra_m * (q[0] * j0**2 + q[1] * j1**2 + q[2] * j2**2 + q[3] * j3**2)
        return s
    sa: Any = 0.0
    for a in range(4):
        ja = j[a]
        if not isinstance(ja, np.ndarray) and ja == 0.0:
            continue
        row = p[a]
        term = ja * (row[0] * j0 + row[1] * j1 + row[2] * j2 + row[3] * j3)
        sa = sa + (np.where(ja == 0.0, 0.0, term) if isinstance(ja, np.ndarray) else term)
    walk = q[0] * j0**2 + q[1] * j1**2 + q[2] * j2**2 + q[3] * j3**2
    return sa + np.where(extra_m > 0.0, extra_m * walk, 0.0)


def station_fields(
    path: tuple[Any, Any, Any, Any, Any, Any, Any, Any], st0_md_m: float, state_md_m: float,
    sig_i0: float, sig_a0: float, p: list[list[float]], q: list[float],
    origin: tuple[Any, Any, Any, Any, Any, Any] | None,
) -> tuple[Any, Any, Any, Any, Any, Any, Any, Any]:
    """The projected station at the end of a path (floats) or of many (arrays).

    ``path`` is (md, inclination, azimuth, s_fb, s_w, s_len, s_fr, s_inv); the sigmas from the
    covariance ``p`` grown by the walk ``q`` over a third of the length projected from the
    station at ``st0_md_m`` (plus the stretch from the calibration's md, ``state_md_m``, to it),
    with the station's own ``sig_i0``/``sig_a0``. The position by minimum curvature from
    ``origin`` = (tvd, north, east, md, inclination, azimuth) (None: NaN). Returns
    (md, inclination, its sigma, azimuth in [0, 2 pi), its sigma, tvd, north, east).
    """
    md, inc, azi, s_fb, s_w, s_len, s_fr, s_inv = path
    third = ops.maximum(md - st0_md_m, 0.0) / 3.0 + max(st0_md_m - state_md_m, 0.0)
    var_i = quad(p, q, (s_fb, s_w, s_len, 0.0), third) + sig_i0 * sig_i0
    var_a = quad(p, q, (s_fr, 0.0, 0.0, s_inv), third) + sig_a0 * sig_a0
    if origin is None:
        nan = np.full(md.shape, math.nan) if isinstance(md, np.ndarray) else math.nan
        tvd = north = east = nan
    else:
        tvd, north, east = min_curvature_step(*origin, md, inc, azi)
    return (md, inc, ops.sqrt(ops.maximum(var_i, 0.0)), azi % TWO_PI, ops.sqrt(ops.maximum(var_a, 0.0)),
            tvd, north, east)


def azimuth_sigma(cross_axial_sigma_rad: float, inclination_rad: float) -> float:
    """The azimuth sigma of a station (rad): the cross-axial noise over sin(theta)."""
    return cross_axial_sigma_rad / max(math.sin(inclination_rad), MIN_SIN_INCLINATION)


def march_rows(
    path: Path, rows: list[Row], x: np.ndarray | tuple[float, ...], to_md_m: float, floor_m: float
) -> None:
    """Advance ``path`` to ``to_md_m`` through the rows (the inputs at each bit depth).

    Row i is in force from the deepest depth reached up to it to the next row's (as
    :func:`bha_advisor.twin.calibration.depth_weights`). Stretches the rows do not cover
    (before the first, after the last) use the nearest row's terms.

    The same arithmetic as :meth:`Path.advance` stretch by stretch; the one-step stretches (rows
    a few cm apart, the common case) are integrated here on local floats (the step of
    :func:`~bha_advisor.well.geometry.march`), the longer ones by :meth:`Path.advance`.
    """
    n = len(rows)
    if not n:
        return
    g_f, g_w, b_b, b_r = x[0], x[1], x[2], x[3]
    md, th, az = path.md_m, path.inclination_rad, path.azimuth_rad
    s_fb, s_w, s_len, s_fr, s_inv = path.s_fb, path.s_w, path.s_len, path.s_fr, path.s_inv
    sin, pi, floor, one_step = math.sin, math.pi, MIN_SIN_INCLINATION, MAX_STEP_M
    deepest = floor_m
    row = rows[0]
    d = row[1]
    if d == d and d > deepest:  # d == d: not NaN
        deepest = d
    if md < deepest:  # the first row also covers the stretch before it
        path.advance(min(deepest, to_md_m), x, row[2], row[3], row[4], row[5])
        md, th, az = path.md_m, path.inclination_rad, path.azimuth_rad
        s_fb, s_w, s_len, s_fr, s_inv = path.s_fb, path.s_w, path.s_len, path.s_fr, path.s_inv
    final = n - 1
    for k in range(n):
        if k:
            row = rows[k]
            d = row[1]
            if d == d and d > deepest:
                deepest = d
        # the stretch's end: min(max(deepest, next depth), to_md_m), the next depth when known
        end = deepest
        if k < final:
            nxt = rows[k + 1][1]
            if nxt > end:  # False for NaN
                end = nxt
        if to_md_m < end:
            end = to_md_m
        length = end - md
        if length > 0.0:
            _, _, kw0, ks, kfb, kfr = row
            if length <= one_step:
                a = g_w * kw0 + g_f * kfb + b_b
                b = g_w * ks
                c = g_f * kfr + b_r
                s = sin(th + 0.5 * length * (a + b * sin(th)))
                th = th + length * (a + b * s)
                th = 0.0 if 0.0 > th else th  # min(max(th, 0), pi), as march
                th = pi if pi < th else th
                inv = 1.0 / (floor if floor > s else s)
                az = az + length * c * inv
                i_inv = length * inv
                md = end
                s_fb += kfb * length
                s_w += kw0 * length + ks * (length * s)
                s_len += length
                s_fr += kfr * i_inv
                s_inv += i_inv
            else:
                path.md_m, path.inclination_rad, path.azimuth_rad = md, th, az
                path.s_fb, path.s_w, path.s_len, path.s_fr, path.s_inv = s_fb, s_w, s_len, s_fr, s_inv
                path.advance(end, x, kw0, ks, kfb, kfr)
                md, th, az = path.md_m, path.inclination_rad, path.azimuth_rad
                s_fb, s_w, s_len, s_fr, s_inv = path.s_fb, path.s_w, path.s_len, path.s_fr, path.s_inv
        if md >= to_md_m:
            break
    path.md_m, path.inclination_rad, path.azimuth_rad = md, th, az
    path.s_fb, path.s_w, path.s_len, path.s_fr, path.s_inv = s_fb, s_w, s_len, s_fr, s_inv
    if md < to_md_m:
        last = rows[-1]
        path.advance(to_md_m, x, last.kw0, last.ks, last.k_force_build, last.k_force_right)


def station(
    path: Path,
    covariance: np.ndarray,
    start_inclination_sigma_rad: float,
    start_azimuth_sigma_rad: float,
    position: tuple[float, float, float] | None = None,
) -> ProjectedStation:
    """The end of a path as a projected station."""
    st, sa = path.sigmas(covariance, start_inclination_sigma_rad, start_azimuth_sigma_rad)
    tvd, north, east = position if position is not None else (math.nan, math.nan, math.nan)
    return ProjectedStation(
        path.md_m, path.inclination_rad, st, wrap_azimuth(path.azimuth_rad), sa, tvd, north, east
    )


def track_rows(
    path: Path, rows: list[Row], bit_md_m: list[float], x: np.ndarray | tuple[float, ...], deepest_m: float,
    prev: Row | None,
) -> tuple[list[list[float]], tuple[Path, float, Row | None] | None]:
    """The bit path of each row in turn, as the assimilator's ``add_row`` then ``project`` build it.

    A row at a new deepest bit depth first advances ``path`` there with the previous row's
    terms (the ones in force while the bit drilled to it); then the row's bit path is that
    path, advanced to ``bit_md_m`` of the row with the row's terms when that is deeper (not
    kept). ``path`` is not changed. Returns the bit paths as eight columns (md, inclination,
    azimuth, s_fb, s_w, s_len, s_fr, s_inv) and the (path, deepest depth, previous row) after
    every row but the last (None with one row: the state given). The same arithmetic as
    :meth:`Path.advance`; the one-step stretches on local floats, as :func:`march_rows`.
    """
    g_f, g_w, b_b, b_r = x[0], x[1], x[2], x[3]
    md, th, az = path.md_m, path.inclination_rad, path.azimuth_rad
    s_fb, s_w, s_len, s_fr, s_inv = path.s_fb, path.s_w, path.s_len, path.s_fr, path.s_inv
    sin, pi, floor, one_step = math.sin, math.pi, MIN_SIN_INCLINATION, MAX_STEP_M
    cols: list[list[float]] = [[], [], [], [], [], [], [], []]
    o_md, o_th, o_az, o_fb, o_w, o_len, o_fr, o_inv = cols
    after: tuple[Path, float, Row | None] | None = None
    deepest = deepest_m
    n = len(rows)
    for k in range(n):
        row = rows[k]
        d = row[1]
        if d == d and d > deepest:  # d == d: not NaN
            if prev is not None and d > md:
                _, _, kw0, ks, kfb, kfr = prev
                length = d - md
                if length <= one_step:
                    a = g_w * kw0 + g_f * kfb + b_b
                    b = g_w * ks
                    s = sin(th + 0.5 * length * (a + b * sin(th)))
                    th = th + length * (a + b * s)
                    th = 0.0 if 0.0 > th else th  # min(max(th, 0), pi), as march
                    th = pi if pi < th else th
                    inv = 1.0 / (floor if floor > s else s)
                    az = az + length * (g_f * kfr + b_r) * inv
                    i_inv = length * inv
                    s_fb += kfb * length
                    s_w += kw0 * length + ks * (length * s)
                    s_len += length
                    s_fr += kfr * i_inv
                    s_inv += i_inv
                    md = d
                else:
                    p = Path(md, th, az, s_fb, s_w, s_len, s_fr, s_inv)
                    p.advance(d, x, kw0, ks, kfb, kfr)
                    md, th, az = p.md_m, p.inclination_rad, p.azimuth_rad
                    s_fb, s_w, s_len, s_fr, s_inv = p.s_fb, p.s_w, p.s_len, p.s_fr, p.s_inv
            deepest = d
        prev = row
        if k == n - 2:
            after = (Path(md, th, az, s_fb, s_w, s_len, s_fr, s_inv), deepest, prev)
        bit = bit_md_m[k]
        if bit == bit and bit > md:
            _, _, kw0, ks, kfb, kfr = row
            length = bit - md
            if length <= one_step:
                a = g_w * kw0 + g_f * kfb + b_b
                b = g_w * ks
                s = sin(th + 0.5 * length * (a + b * sin(th)))
                inv = 1.0 / (floor if floor > s else s)
                i_inv = length * inv
                t_bit = th + length * (a + b * s)
                t_bit = 0.0 if 0.0 > t_bit else t_bit
                o_md.append(bit)
                o_th.append(pi if pi < t_bit else t_bit)
                o_az.append(az + length * (g_f * kfr + b_r) * inv)
                o_fb.append(s_fb + kfb * length)
                o_w.append(s_w + (kw0 * length + ks * (length * s)))
                o_len.append(s_len + length)
                o_fr.append(s_fr + kfr * i_inv)
                o_inv.append(s_inv + i_inv)
                continue
            p = Path(md, th, az, s_fb, s_w, s_len, s_fr, s_inv)
            p.advance(bit, x, kw0, ks, kfb, kfr)
            o_md.append(p.md_m)
            o_th.append(p.inclination_rad)
            o_az.append(p.azimuth_rad)
            o_fb.append(p.s_fb)
            o_w.append(p.s_w)
            o_len.append(p.s_len)
            o_fr.append(p.s_fr)
            o_inv.append(p.s_inv)
            continue
        o_md.append(md)
        o_th.append(th)
        o_az.append(az)
        o_fb.append(s_fb)
        o_w.append(s_w)
        o_len.append(s_len)
        o_fr.append(s_fr)
        o_inv.append(s_inv)
    return cols, after
