"""The well plan: its reader, the distance to it and the one arc back to it.

Checked against closed forms (a straight plan, a build arc in a vertical plane, a turn in a
horizontal one), and against wellpathpy's minimum curvature, an independent implementation
(test-only dependency), to 1e-6 m and 1e-6 deg/30 m.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import wellpathpy.mincurve as wellpathpy_mincurve  # the test extra (setup.py): an independent check
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.errors import InvalidInputError
from bha_advisor.importers.plan import read_plan
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M, RAD_PER_DEG
from bha_advisor.well.plan import (
    arc_back,
    arc_between,
    closest_point,
    high_right,
    offset_from_plan,
    plan_from_stations,
    point_at,
    sigma_along,
    station_position_sigmas,
    unit_tangent,
)

TOL_M = 1e-6
TOL_RAD = 1e-9


def build_plan(k_per_m: float = 3.0 * RAD_PER_DEG / 30.0, azimuth_rad: float = 0.7):
    """A build arc in a vertical plane: vertical to md 100 m, then constant build to 60 deg."""
    md = np.concatenate([[0.0, 100.0], 100.0 + np.arange(1, 21) * 30.0])
    inc = np.clip((md - 100.0) * k_per_m, 0.0, None)
    return plan_from_stations(md, inc, np.full(md.size, azimuth_rad)), k_per_m


def random_plan(rng: np.random.Generator, n: int = 12):
    md = np.cumsum(rng.uniform(10.0, 60.0, n))
    inc = np.clip(0.6 + np.cumsum(rng.normal(0.0, 0.06, n)), 0.05, 2.5)
    azi = (1.0 + np.cumsum(rng.normal(0.0, 0.08, n))) % (2 * math.pi)
    return md, inc, azi


# --- closed forms ---------------------------------------------------------------------------

def test_straight_inclined_plan_splits_a_known_offset() -> None:
    inc, azi = 30.0 * RAD_PER_DEG, 45.0 * RAD_PER_DEG
    plan = plan_from_stations([0.0, 500.0, 1000.0], [inc] * 3, [azi] * 3)
    h, r = high_right(inc, azi)
    q = 420.0 * unit_tangent(inc, azi) + 2.0 * h - 1.5 * r
    off = offset_from_plan(plan, q, sigma_high_m=0.5, sigma_right_m=3.0)
    assert off.plan_md_m == pytest.approx(420.0, abs=TOL_M)
    assert off.high_m == pytest.approx(2.0, abs=TOL_M)
    assert off.right_m == pytest.approx(-1.5, abs=TOL_M)
    assert off.along_m == pytest.approx(0.0, abs=TOL_M)
    assert off.high_sigma == pytest.approx(4.0) and off.right_sigma == pytest.approx(-0.5)
    assert off.distance_sigma == pytest.approx(math.hypot(4.0, 0.5))


def test_vertical_plan_high_side_is_along_its_azimuth() -> None:
    plan = plan_from_stations([0.0, 200.0], [0.0, 0.0], [0.0, 0.0])
    off = offset_from_plan(plan, [3.0, 4.0, 150.0])
    assert (off.plan_md_m, off.high_m, off.right_m) == pytest.approx((150.0, 3.0, 4.0), abs=TOL_M)
    assert math.isnan(off.distance_sigma)


def test_build_arc_in_a_vertical_plane_closed_form() -> None:
    plan, k = build_plan()
    azi = 0.7
    radius = 1.0 / k
    # the arc starts at md 100 m, TVD 100 m, vertical; its centre lies horizontally along azi
    centre = np.array([radius * math.cos(azi), radius * math.sin(azi), 100.0])
    for md_on, delta in ((250.0, 5.0), (400.0, -3.0), (611.0, 12.5)):
        phi = (md_on - 100.0) * k
        radial = np.array([-math.cos(phi) * math.cos(azi), -math.cos(phi) * math.sin(azi),
                           math.sin(phi)])  # from the centre outward
        on = centre + radius * radial
        pos, t = point_at(plan, md_on)
        assert np.allclose(pos, on, atol=TOL_M)
        assert np.allclose(t, unit_tangent(phi, azi), atol=TOL_RAD)
        off = offset_from_plan(plan, on + delta * radial)
        assert off.plan_md_m == pytest.approx(md_on, abs=TOL_M)
        assert off.high_m == pytest.approx(-delta, abs=TOL_M)  # away from the centre = low side
        assert off.right_m == pytest.approx(0.0, abs=TOL_M)


def test_on_the_plan_gives_zero_distance_and_the_plans_own_curvature() -> None:
    plan, k = build_plan()
    for md_on, look in ((150.0, 30.0), (333.3, 90.0)):
        pos, _ = point_at(plan, md_on)
        off = offset_from_plan(plan, pos)
        assert off.distance_m == pytest.approx(0.0, abs=TOL_M)
        arc = arc_back(plan, off.plan_md_m, off.plan_inclination_rad, off.plan_azimuth_rad, look)
        assert arc.curvature_per_m == pytest.approx(k, rel=1e-9)
        assert arc.toolface_rad == pytest.approx(0.0, abs=TOL_RAD)  # a build: high side


def test_horizontal_turn_right_has_toolface_90() -> None:
    k = 2.0 * RAD_PER_DEG / 30.0
    md = np.arange(0, 11) * 30.0
    plan = plan_from_stations(md, np.full(md.size, math.pi / 2), 0.3 + k * md)
    pos, _ = point_at(plan, 95.0)
    off = offset_from_plan(plan, pos)
    arc = arc_back(plan, off.plan_md_m, off.plan_inclination_rad, off.plan_azimuth_rad, 60.0)
    assert arc.curvature_per_m == pytest.approx(k, rel=1e-9)
    assert arc.toolface_rad == pytest.approx(math.pi / 2, abs=TOL_RAD)


def test_arc_back_turns_the_bit_onto_the_plans_direction() -> None:
    """The arc's end tangent, by rotating t0 by beta toward (cos g h + sin g r), is the plan's."""
    plan, _ = build_plan()
    bit_inc, bit_azi = 25.0 * RAD_PER_DEG, 0.55
    arc = arc_back(plan, 300.0, bit_inc, bit_azi, 45.0)
    t0 = unit_tangent(bit_inc, bit_azi)
    h, r = high_right(bit_inc, bit_azi)
    g, b = arc.toolface_rad, arc.dogleg_rad
    end = math.cos(b) * t0 + math.sin(b) * (math.cos(g) * h + math.sin(g) * r)
    assert np.allclose(end, unit_tangent(arc.target_inclination_rad, arc.target_azimuth_rad), atol=TOL_RAD)
    assert arc.target_md_m == pytest.approx(345.0)
    assert 0.0 < g < math.pi  # the plan points right of the bit (azimuth 0.7 > 0.55)


# --- independent: wellpathpy's minimum curvature --------------------------------------------

@pytest.mark.parametrize("seed", [1, 2, 3])
def test_plan_positions_match_wellpathpy(seed: int) -> None:
    md, inc, azi = random_plan(np.random.default_rng(seed))
    plan = plan_from_stations(md, inc, azi)
    tvd, north, east, _ = wellpathpy_mincurve.minimum_curvature(md, inc * DEG_PER_RAD, azi * DEG_PER_RAD)
    ref = np.stack([north, east, tvd], axis=1) + plan.positions[0]
    assert np.abs(plan.positions - ref).max() < TOL_M
    # a point inside an interval: wellpathpy through the stations plus that md at our attitude
    rng = np.random.default_rng(seed + 10)
    for md_in in rng.uniform(md[0] + 1.0, md[-1] - 1.0, 5):
        pos, t = point_at(plan, md_in)
        i_in, a_in = math.atan2(math.hypot(t[0], t[1]), t[2]), math.atan2(t[1], t[0])
        k = int(np.searchsorted(md, md_in))
        md2 = np.insert(md, k, md_in)
        tvd2, n2, e2, _ = wellpathpy_mincurve.minimum_curvature(
            md2, np.insert(inc, k, i_in) * DEG_PER_RAD, np.insert(azi, k, a_in) * DEG_PER_RAD)
        assert np.allclose(pos, np.array([n2[k], e2[k], tvd2[k]]) + plan.positions[0], atol=TOL_M)
        # the rest of the path is unchanged: the point lies on the minimum-curvature arc
        assert np.allclose(np.delete(np.stack([n2, e2, tvd2], 1), k, 0) + plan.positions[0], plan.positions,
                           atol=TOL_M)


@pytest.mark.parametrize("seed", [4, 5, 6, 7])
def test_closest_point_is_the_nearest_of_a_dense_path(seed: int) -> None:
    """Nearest of every interval, normal to the plan, and no point of a 0.1 m sampling nearer."""
    rng = np.random.default_rng(seed)
    md, inc, azi = random_plan(rng)
    plan = plan_from_stations(md, inc, azi)
    dense = np.linspace(md[0], md[-1], 4001)
    cloud = np.array([point_at(plan, float(d))[0] for d in dense])
    for _ in range(5):
        q = cloud[rng.integers(200, 3800)] + rng.normal(0.0, 8.0, 3)
        md_c, pos, t = closest_point(plan, q)
        assert abs(float(np.dot(q - pos, t))) < TOL_M  # the offset is normal to the plan
        assert float(np.linalg.norm(q - pos)) <= float(np.min(np.linalg.norm(cloud - q, axis=1))) + 1e-12
        assert np.allclose(point_at(plan, md_c)[0], pos, atol=1e-12)


@pytest.mark.parametrize("seed", [8, 9])
def test_arc_back_dls_matches_wellpathpy_dogleg(seed: int) -> None:
    rng = np.random.default_rng(seed)
    md, inc, azi = random_plan(rng)
    plan = plan_from_stations(md, inc, azi)
    for _ in range(6):
        look = float(rng.uniform(10.0, 120.0))
        bit_inc, bit_azi = float(rng.uniform(0.1, 2.0)), float(rng.uniform(0.0, 2 * math.pi))
        arc = arc_back(plan, float(rng.uniform(md[0], md[-1] - look)), bit_inc, bit_azi, look)
        _, _, _, dls = wellpathpy_mincurve.minimum_curvature(
            np.array([0.0, look]), np.array([bit_inc, arc.target_inclination_rad]) * DEG_PER_RAD,
            np.array([bit_azi, arc.target_azimuth_rad]) * DEG_PER_RAD, course_length=DLS_COURSE_30M_M)
        ours = arc.curvature_per_m * DEG_PER_RAD * DLS_COURSE_30M_M
        assert ours == pytest.approx(float(dls[1]), abs=1e-6)


# --- refusals -------------------------------------------------------------------------------

def test_refusals_name_the_field() -> None:
    plan, _ = build_plan()
    with pytest.raises(InvalidInputError, match="stations"):
        plan_from_stations([0.0], [0.0], [0.0])
    with pytest.raises(InvalidInputError, match="position_ned_m"):
        offset_from_plan(plan, [0.0, math.nan, 1.0])
    with pytest.raises(InvalidInputError, match="sigma_high_m"):
        offset_from_plan(plan, [0.0, 0.0, 1.0], sigma_high_m=-1.0)
    with pytest.raises(InvalidInputError, match="look_ahead_m"):
        arc_back(plan, 100.0, 0.1, 0.1, 0.0)
    with pytest.raises(InvalidInputError, match="bit_inclination_rad"):
        arc_back(plan, 100.0, math.inf, 0.1, 30.0)


def test_arc_between_same_direction_is_zero() -> None:
    assert arc_between(0.4, 1.0, 0.4, 1.0, 30.0) == (0.0, 0.0, 0.0)


# --- the reader -----------------------------------------------------------------------------

stations = st.lists(
    st.tuples(st.floats(1.0, 100.0), st.floats(0.0, 120.0), st.floats(0.0, 359.9)), min_size=2, max_size=30)


def _csv(rows: list[tuple[float, float, float]]) -> tuple[str, np.ndarray]:
    md = np.cumsum([r[0] for r in rows])
    lines = ["md [m],inc [deg],azi [deg]"]
    lines += [f"{float(m)!r},{r[1]!r},{r[2]!r}" for m, r in zip(md, rows, strict=True)]
    return "\n".join(lines) + "\n", md


@settings(max_examples=40, deadline=None)
@given(rows=stations)
def test_csv_plan_round_trip(tmp_path_factory: pytest.TempPathFactory,
                             rows: list[tuple[float, float, float]]) -> None:
    text, md = _csv(rows)
    p = tmp_path_factory.mktemp("plan") / "plan.csv"
    p.write_text(text)
    plan = read_plan(p)
    assert np.allclose(plan.md_m, md)
    assert np.allclose(plan.path.inclination_rad, [r[1] * RAD_PER_DEG for r in rows])
    assert plan.positions.shape == (len(rows), 3) and np.isfinite(plan.positions).all()


@settings(max_examples=40, deadline=None)
@given(rows=stations, unit=st.sampled_from([("m", 1.0), ("ft", 0.3048)]))
def test_witsml_plan_round_trip(tmp_path_factory: pytest.TempPathFactory,
                                rows: list[tuple[float, float, float]], unit: tuple[str, float]) -> None:
    md = np.cumsum([r[0] for r in rows])
    body = "".join(
        f'<trajectoryStation uid="s{k}"><md uom="{unit[0]}">{float(m)!r}</md><incl uom="dega">{r[1]!r}</incl>'
        f'<azi uom="dega">{r[2]!r}</azi></trajectoryStation>'
        for k, (m, r) in enumerate(zip(md, rows, strict=True)))
    p = tmp_path_factory.mktemp("plan") / "plan.xml"
    p.write_text(f'<trajectorys xmlns="http://www.witsml.org/schemas/1series" version="1.4.1.1">'
                 f'<trajectory uid="t">{body}</trajectory></trajectorys>')
    plan = read_plan(p)
    assert np.allclose(plan.md_m, md * unit[1])
    assert np.allclose(plan.path.azimuth_rad, [r[2] * RAD_PER_DEG for r in rows])


@settings(max_examples=60, deadline=None)
@given(text=st.text(max_size=300))
def test_any_text_is_a_plan_or_a_named_error(tmp_path_factory: pytest.TempPathFactory, text: str) -> None:
    p = tmp_path_factory.mktemp("plan") / "plan.csv"
    p.write_bytes(text.encode("utf-8", "replace"))
    try:
        plan = read_plan(p)
    except (InvalidInputError, OSError) as exc:
        assert str(exc)
    else:
        assert plan.md_m.size >= 2


def test_one_station_plan_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "plan.csv"
    p.write_text("md [m],inc [deg],azi [deg]\n100,10,20\n")
    with pytest.raises(InvalidInputError, match="at least two stations"):
        read_plan(p)
    p.write_text("md [m],inc [deg],azi [deg]\n100,10,20\n200,180,20\n")
    with pytest.raises(InvalidInputError, match="inclination"):
        read_plan(p)


def test_station_position_sigma_of_a_straight_horizontal_well_closed_form() -> None:
    """Straight at 90 deg, spacing L: station k moves by (L/2)(1 + 2 (k - 1) + 1) per unit
    inclination error pattern, so var_k along h = sigma^2 L^2 (4k - 2) / 4 (k >= 1)."""
    n, spacing, sig = 8, 30.0, 0.002
    md = np.arange(n) * spacing
    inc = np.full(n, math.pi / 2)
    azi = np.full(n, 0.4)
    cov = station_position_sigmas(md, inc, azi, sig, 0.0)
    h, r = high_right(math.pi / 2, 0.4)
    assert sigma_along(cov[0], h) != sigma_along(cov[0], h)  # the tie-in: no sigma (NaN)
    for k in range(1, n):
        assert sigma_along(cov[k], h) == pytest.approx(sig * spacing * math.sqrt(4 * k - 2) / 2, rel=1e-6)
        assert math.isnan(sigma_along(cov[k], r))
    cov_r = station_position_sigmas(md, inc, azi, 0.0, sig)  # cross-axial: the same along r
    assert sigma_along(cov_r[5], r) == pytest.approx(sig * spacing * math.sqrt(18) / 2, rel=1e-6)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.floats(0.0, 50.0), look=st.floats(1.0, 200.0),
       bit_inc=st.floats(0.0, 3.0), bit_azi=st.floats(-7.0, 7.0))
def test_geometry_properties(seed: int, spread: float, look: float, bit_inc: float, bit_azi: float) -> None:
    """Any plan and point: the offset is normal to the plan inside it and reproduces the point;
    the arc back's end tangent is the plan's at the target md."""
    rng = np.random.default_rng(seed)
    md, inc, azi = random_plan(rng, int(rng.integers(2, 15)))
    plan = plan_from_stations(md, inc, azi)
    on, _ = point_at(plan, float(rng.uniform(md[0], md[-1])))
    q = on + rng.normal(0.0, 1.0, 3) * spread
    off = offset_from_plan(plan, q)
    pos, t = point_at(plan, off.plan_md_m)
    h, r = high_right(off.plan_inclination_rad, off.plan_azimuth_rad)
    assert np.allclose(pos + off.high_m * h + off.right_m * r + off.along_m * t, q, atol=1e-6)
    if md[0] < off.plan_md_m < md[-1]:
        assert abs(off.along_m) < 1e-6
    assert off.distance_m <= float(np.linalg.norm(q - on)) + 1e-9
    arc = arc_back(plan, off.plan_md_m, bit_inc, bit_azi, look)
    assert 0.0 <= arc.dogleg_rad <= math.pi and -math.pi <= arc.toolface_rad <= math.pi
    t0 = unit_tangent(bit_inc, bit_azi)
    hb, rb = high_right(bit_inc, bit_azi)
    g, b = arc.toolface_rad, arc.dogleg_rad
    end = math.cos(b) * t0 + math.sin(b) * (math.cos(g) * hb + math.sin(g) * rb)
    if b < math.pi - 1e-6:  # at 180 deg every toolface turns the bit round
        assert np.allclose(end, point_at(plan, off.plan_md_m + look)[1], atol=1e-6)
