"""march_rows against the stretch-by-stretch definition, and the float and column geometry.

:func:`bha_advisor.twin.projection.march_rows` integrates the one-step stretches on local
floats; here the reference is the definition written plainly: each row in force from the
deepest depth reached up to it to the next row's, every stretch by :meth:`Path.advance`.
The arithmetic is the same, so the two agree exactly.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.twin.projection import Path, Row, march_rows
from bha_advisor.well.geometry import min_curvature_step


def reference_march(path: Path, rows: list[Row], x: tuple[float, ...], to_md_m: float,
                    floor_m: float) -> None:
    """The definition: each row's stretch advanced by Path.advance, one after the other."""
    deepest = floor_m
    for k, row in enumerate(rows):
        if not math.isnan(row.bit_depth_m):
            deepest = max(deepest, row.bit_depth_m)
        if k == 0 and path.md_m < deepest:
            path.advance(min(deepest, to_md_m), x, row.kw0, row.ks, row.k_force_build, row.k_force_right)
        nxt = rows[k + 1].bit_depth_m if k + 1 < len(rows) else math.nan
        end = min(deepest if math.isnan(nxt) else max(deepest, nxt), to_md_m)
        if end > path.md_m:
            path.advance(end, x, row.kw0, row.ks, row.k_force_build, row.k_force_right)
        if path.md_m >= to_md_m:
            return
    if path.md_m < to_md_m:
        last = rows[-1]
        path.advance(to_md_m, x, last.kw0, last.ks, last.k_force_build, last.k_force_right)


curv = st.floats(-2e-3, 2e-3)
row_st = st.tuples(st.one_of(st.floats(0.0, 6.0), st.just(math.nan)), curv, curv, curv, curv)


@settings(max_examples=300, deadline=None)
@given(
    steps=st.lists(row_st, min_size=1, max_size=40),
    start_md=st.floats(0.0, 5.0),
    inc=st.floats(0.0, math.pi),
    azi=st.floats(0.0, 2.0 * math.pi),
    ahead=st.floats(0.0, 8.0),
    floor_m=st.one_of(st.just(-math.inf), st.floats(0.0, 3.0)),
    x=st.tuples(st.floats(0.0, 2.5), st.floats(0.0, 2.5), curv, curv),
)
def test_march_rows_is_the_stretch_by_stretch_definition(
    steps: list[tuple[float, float, float, float, float]], start_md: float, inc: float, azi: float,
    ahead: float, floor_m: float, x: tuple[float, float, float, float],
) -> None:
    depth = 100.0
    rows = []
    for k, (dd, kw0, ks, kfb, kfr) in enumerate(steps):  # depths mostly increasing, some NaN or repeated
        if not math.isnan(dd):
            depth += dd * 0.05 if k % 3 else dd
        rows.append(Row(k, depth if not math.isnan(dd) else math.nan, kw0, ks, kfb, kfr))
    to_md = 100.0 + start_md + ahead + sum(0.0 if math.isnan(s[0]) else s[0] for s in steps) * 0.5
    got, want = Path(100.0 + start_md, inc, azi), Path(100.0 + start_md, inc, azi)
    march_rows(got, rows, x, to_md, floor_m + 100.0)
    reference_march(want, rows, x, to_md, floor_m + 100.0)
    assert got == want


@settings(max_examples=200, deadline=None)
@given(
    inc=st.lists(st.floats(0.0, math.pi), min_size=2, max_size=2),
    azi=st.lists(st.floats(0.0, 2.0 * math.pi), min_size=2, max_size=2),
    length=st.floats(0.0, 100.0),
)
def test_min_curvature_step_floats_and_columns_agree(inc: list[float], azi: list[float],
                                                     length: float) -> None:
    one = min_curvature_step(1.0, 2.0, 3.0, 50.0, inc[0], azi[0], 50.0 + length, inc[1], azi[1])
    col = min_curvature_step(1.0, 2.0, 3.0, 50.0, inc[0], azi[0], np.array([50.0 + length]),
                             np.array([inc[1]]), np.array([azi[1]]))
    for a, b in zip(one, col, strict=True):
        assert math.isclose(a, float(b[0]), rel_tol=1e-12, abs_tol=1e-9)
