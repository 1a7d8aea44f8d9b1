"""The dimensional layer: scaling, outputs, inverse, sensitivity and validity flags."""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import typing

import numpy as np
import pytest

from bha_advisor.errors import InvalidInputError
from bha_advisor.model import StationaryModel, ValidityFlag, region_of, solve_dimensionless
from bha_advisor.model.coefficients import (
    FORMULATIONS,
    UPPER_CONDITIONS,
    Formulation,
    UpperCondition,
    check_options,
)
from bha_advisor.model.stationary import BLOCK_SIZE
from bha_advisor.params.config import CASE_STUDY_CONFIG, load_config
from bha_advisor.units import DEG_PER_RAD, N_PER_TONNE_FORCE

CFG = load_config(CASE_STUDY_CONFIG)
INC = math.pi / 8


@pytest.fixture(params=["consistent", "thesis"])
def model(request: pytest.FixtureRequest) -> StationaryModel:
    return CFG.build_model(formulation=request.param)


def test_case_study_dimensionless_numbers() -> None:
    """docs/model.md §5: w = 1888.9 N/m, EI = 1.1744e7 N m^2, Upsilon = 14.05, Gamma1 = 0.695,
    eta = 75, chi = 0.0402 (to the digits printed)."""
    m = CFG.build_model()
    assert CFG.assembly.weight_per_length_n_per_m == pytest.approx(1888.9, abs=0.05)
    assert CFG.assembly.bending_stiffness_n_m2 == pytest.approx(1.1744e7, rel=5e-5)
    assert m.upsilon == pytest.approx(14.05, abs=0.005)
    assert m.gamma1 == pytest.approx(0.695, abs=5e-4)
    assert m.eta == pytest.approx(75.0)
    assert m.chi == pytest.approx(0.0402, abs=5e-5)
    assert (m.k1, m.k2, m.k4, m.lam) == pytest.approx((0.15, 0.15, 0.15, 0.425))


def test_prediction_matches_dimensionless_solve(model: StationaryModel) -> None:
    wob, force = 15 * N_PER_TONNE_FORCE, 5e3
    p = model.predict(wob, force, INC)
    d = p.dimensionless
    sol = solve_dimensionless(model.k1, model.k2, model.k3, model.k4, model.lam, model.eta, model.chi,
                              d.pi_c, model.upsilon, d.phi, INC, formulation=model.formulation)
    assert d.kappa == pytest.approx(sol.kappa, rel=1e-12)
    assert p.curvature_per_m == pytest.approx(sol.kappa / model.length_m, rel=1e-12)
    assert p.build_rate_deg_per_30m == pytest.approx(p.curvature_per_m * DEG_PER_RAD * 30.0, rel=1e-12)
    assert p.dls_deg_per_100ft == pytest.approx(abs(p.curvature_per_m) * DEG_PER_RAD * 30.48, rel=1e-12)
    assert p.bit_tilt_rad == -p.penetration_inclination_rad == pytest.approx(-sol.beta, rel=1e-12)
    nu = 2.0
    assert p.overgauge == pytest.approx((2 / math.pi) * nu * abs(sol.beta), rel=1e-12)
    assert d.pi == pytest.approx(wob / (CFG.assembly.weight_per_length_n_per_m * model.length_m))
    assert d.psi == pytest.approx(d.pi_c / d.upsilon)
    assert p.formulation == model.formulation and p.flags == ValidityFlag.NONE


def test_tendency_and_region(model: StationaryModel) -> None:
    build = model.predict(15 * N_PER_TONNE_FORCE, 7.5e3, INC)
    assert build.tendency == "build" and build.region == 1  # case study: Region I
    drop = model.predict(15 * N_PER_TONNE_FORCE, -7.5e3, INC)
    assert drop.tendency == "drop" and drop.build_rate_deg_per_30m < 0 < drop.dls_deg_per_30m
    vertical = model.predict(15 * N_PER_TONNE_FORCE, 0.0, 0.0)
    assert vertical.tendency == "hold" and vertical.curvature_per_m == 0.0


def test_steer_reaches_target_and_range_matches_predict(model: StationaryModel) -> None:
    wob = 15 * N_PER_TONNE_FORCE
    lo = model.predict(wob, -model.force_max_n, INC).build_rate_deg_per_30m
    hi = model.predict(wob, model.force_max_n, INC).build_rate_deg_per_30m
    target = lo + 0.3 * (hi - lo)
    s = model.steer(wob, INC, target)
    assert not s.clamped and abs(s.force_n) < model.force_max_n
    assert model.predict(wob, s.force_n, INC).build_rate_deg_per_30m == pytest.approx(target, rel=1e-10)
    assert (s.achievable_min_deg_per_30m, s.achievable_max_deg_per_30m) == pytest.approx((lo, hi), rel=1e-10)
    over = model.steer(wob, INC, 2 * hi)
    assert over.clamped and over.force_n == model.force_max_n
    assert over.flags & ValidityFlag.TARGET_UNREACHABLE and "target_dls_deg_per_30m" in over.reasons[-1]
    under = model.steer(wob, INC, 2 * lo - abs(hi))
    assert under.clamped and under.force_n == -model.force_max_n


def test_steer_from_any_force_equals_steer(model: StationaryModel) -> None:
    wob = 15 * N_PER_TONNE_FORCE
    ref = model.steer(wob, INC, 0.1)
    for force in (-7e3, 0.0, 2.5e3, 9e3):
        s = model.steer_from(model.predict(wob, force, INC), 0.1)
        assert s.force_n == pytest.approx(ref.force_n, rel=1e-10)
        assert s.achievable_min_deg_per_30m == pytest.approx(ref.achievable_min_deg_per_30m, rel=1e-10)
        assert s.achievable_max_deg_per_30m == pytest.approx(ref.achievable_max_deg_per_30m, rel=1e-10)
        assert not s.flags & ValidityFlag.FORCE_BEYOND_LIMIT


def test_wob_and_force_sensitivities_match_finite_differences(model: StationaryModel) -> None:
    wob, force, h_w, h_f = 15 * N_PER_TONNE_FORCE, 2.5e3, 10.0, 1.0
    p = model.predict(wob, force, INC)
    fd_w = (model.predict(wob + h_w, force, INC).curvature_per_m
            - model.predict(wob - h_w, force, INC).curvature_per_m) / (2 * h_w)
    fd_f = (model.predict(wob, force + h_f, INC).curvature_per_m
            - model.predict(wob, force - h_f, INC).curvature_per_m) / (2 * h_f)
    assert p.curvature_per_newton_wob == pytest.approx(fd_w, rel=1e-6)
    assert p.curvature_per_newton_force == pytest.approx(fd_f, rel=1e-8)
    assert p.curvature_per_newton_wob < 0  # more WOB, less curvature (thesis (91))


def test_flag_wob_at_or_below_g1(model: StationaryModel) -> None:
    p = model.predict(CFG.bit.g1_n, 0.0, INC)
    assert p.flags & ValidityFlag.WOB_AT_OR_BELOW_G1
    assert any("weight on bit 10 kN" in r and "G1" in r for r in p.reasons)
    assert p.dimensionless.pi_c == 0.0 and math.isfinite(p.curvature_per_m)


def test_flag_large_bit_angle() -> None:
    asm = dataclasses.replace(CFG.assembly, od_m=0.05, id_m=0.0, actuator_force_max_n=1e9)
    m = StationaryModel(asm, CFG.bit)
    p = m.predict(20e3, 5e5, INC)
    assert abs(p.penetration_inclination_rad) > 0.05
    assert p.flags & ValidityFlag.LARGE_BIT_ANGLE and any("|β|" in r for r in p.reasons)


def test_flag_short_bit_to_stabilizer() -> None:
    asm = dataclasses.replace(CFG.assembly, lambda1_m=0.1, lambda3_m=CFG.assembly.lambda3_m
                              + CFG.assembly.lambda1_m - 0.1, actuator_from_upper_stabilizer_m=None)
    p = StationaryModel(asm, CFG.bit).predict(15e4, 0.0, INC)
    assert p.flags & ValidityFlag.SHORT_BIT_TO_STABILIZER and any("(k1 = " in r for r in p.reasons)


def test_flag_buckling(model: StationaryModel) -> None:
    ei, ell = CFG.assembly.bending_stiffness_n_m2, CFG.assembly.length_m
    euler = math.pi**2 * ei / ell**2
    below = model.predict(CFG.bit.g1_n + 0.99 * euler, 0.0, INC)
    above = model.predict(CFG.bit.g1_n + 1.01 * euler, 0.0, INC)
    assert not below.flags & ValidityFlag.BUCKLING
    assert above.flags & ValidityFlag.BUCKLING and any("buckling" in r for r in above.reasons)


def test_flag_out_of_field_range(model: StationaryModel) -> None:
    p = model.predict(3e6, 0.0, INC)  # Pi ~ 208 > 63.5
    assert p.flags & ValidityFlag.OUT_OF_FIELD_RANGE and any("(Π = 208" in r for r in p.reasons)
    assert not model.predict(15 * N_PER_TONNE_FORCE, 0.0, INC).flags & ValidityFlag.OUT_OF_FIELD_RANGE


def test_flag_force_beyond_limit(model: StationaryModel) -> None:
    p = model.predict(15e4, -8e3, INC)
    assert p.flags & ValidityFlag.FORCE_BEYOND_LIMIT and any("steering force -8 kN" in r for r in p.reasons)


def test_buoyancy_option_scales_weight() -> None:
    asm = dataclasses.replace(CFG.assembly, mud_density_kg_m3=1200.0)
    assert asm.weight_per_length_n_per_m == pytest.approx(
        CFG.assembly.weight_per_length_n_per_m * (1 - 1200 / 8000))


def test_direct_ei_and_weight_equal_collar() -> None:
    a = CFG.assembly
    direct = dataclasses.replace(a, od_m=None, ei_n_m2=a.bending_stiffness_n_m2,
                                 weight_n_per_m=a.weight_per_length_n_per_m)
    p1 = StationaryModel(a, CFG.bit).predict(15e4, 3e3, INC)
    p2 = StationaryModel(direct, CFG.bit).predict(15e4, 3e3, INC)
    assert p1.curvature_per_m == pytest.approx(p2.curvature_per_m, rel=1e-14)


def test_scalar_in_scalar_out_and_broadcasting() -> None:
    s = solve_dimensionless(0.15, 0.15, 0.55, 0.15, 0.425, 75.0, 0.04, 6.0, 14.0, 0.5, 0.4)
    assert isinstance(s.kappa, float) and isinstance(s.beta, float)
    pi_c = np.linspace(0.5, 40, 3)[:, None]
    phi = np.linspace(-2, 2, 4)[None, :]
    grid = solve_dimensionless(0.15, 0.15, 0.55, 0.15, 0.425, 75.0, 0.04, pi_c, 14.0, phi, 0.4)
    assert grid.kappa.shape == (3, 4) and grid.psi.shape == (3, 4)
    for i in range(3):
        for j in range(4):
            one = solve_dimensionless(0.15, 0.15, 0.55, 0.15, 0.425, 75.0, 0.04, float(pi_c[i, 0]), 14.0,
                                      float(phi[0, j]), 0.4)
            assert grid.kappa[i, j] == pytest.approx(one.kappa, rel=1e-14)


@pytest.mark.parametrize("upper", ["blocked", "free"])
@pytest.mark.parametrize("formulation", ["consistent", "thesis"])
def test_blocked_array_path_equals_scalar_path(upper: str, formulation: str) -> None:
    """More points than one block, every argument varying: each equals the scalar solve."""
    n = 2 * BLOCK_SIZE + 17
    rng = np.random.default_rng(3)
    k1 = rng.uniform(0.05, 0.4, n)
    k2 = rng.uniform(0.0, 0.25, n)
    k4 = rng.uniform(0.0, 0.25, n)
    k3 = 1 - k1 - k2 - k4
    lam = k4 + rng.uniform(0, 1, n) * k3
    args = [k1, k2, k3, k4, lam, rng.uniform(1, 100, n), rng.uniform(1e-3, 1.5, n), rng.uniform(0.5, 60, n),
            rng.uniform(3, 400, n), rng.uniform(-3, 3, n), rng.uniform(0, math.pi, n)]
    g0, g2 = rng.uniform(-0.01, 0.01, n), rng.uniform(-0.01, 0.01, n)
    sol = solve_dimensionless(*args, gamma0=g0, gamma2=g2, upper=upper, formulation=formulation)
    for i in (0, BLOCK_SIZE - 1, BLOCK_SIZE, n - 1):
        one = solve_dimensionless(*(float(a[i]) for a in args), gamma0=float(g0[i]), gamma2=float(g2[i]),
                                  upper=upper, formulation=formulation)
        assert sol.kappa[i] == pytest.approx(one.kappa, rel=1e-12)
        assert sol.beta[i] == pytest.approx(one.beta, rel=1e-12)


@pytest.mark.parametrize("upper", ["blocked", "free"])
@pytest.mark.parametrize("formulation", ["consistent", "thesis"])
@pytest.mark.parametrize("first", [True, False])
def test_predict_and_vectorised_solve_share_one_factorisation(upper: str, formulation: str,
                                                              first: bool) -> None:
    """predict and solve_dimensionless run the same arithmetic: equal bit for bit (not approx)."""
    asm = CFG.assembly if first else dataclasses.replace(
        CFG.assembly, lambda1_m=CFG.assembly.lambda1_m + CFG.assembly.lambda2_m, lambda2_m=0.0,
        first_stabilizer=False)
    m = StationaryModel(asm, CFG.bit, formulation=formulation, upper=upper)
    rng = np.random.default_rng(11)
    n = BLOCK_SIZE + 5
    wob, force, inc = rng.uniform(20e3, 250e3, n), rng.uniform(-7.5e3, 7.5e3, n), rng.uniform(0.01, 3.1, n)
    pi_c = np.maximum(wob / m.w_ell_n - m.gamma1, 0.0)
    sol = solve_dimensionless(m.k1, m.k2, m.k3, m.k4, m.lam, m.eta, m.chi, pi_c, m.upsilon,
                              force / m.w_ell_n, inc, upper=upper, formulation=formulation,
                              first_stabilizer=first)
    for i in range(0, n, 97):
        d = m.predict(float(wob[i]), float(force[i]), float(inc[i])).dimensionless
        assert (d.kappa, d.beta) == (sol.kappa[i], sol.beta[i])


def test_region_of_vectorised_equals_scalar() -> None:
    values = [-2.0, -1e-300, 0.0, 1e-300, 3.0]
    by_phi, by_sin = np.meshgrid(values, values)
    grid = region_of(by_phi, by_sin)
    assert grid.dtype.kind == "i" and grid.shape == (5, 5)
    for i, j in np.ndindex(5, 5):
        assert grid[i, j] == region_of(float(by_phi[i, j]), float(by_sin[i, j]))
    assert {region_of(1.0, 1.0), region_of(1.0, -1.0), region_of(-1.0, -1.0), region_of(-1.0, 1.0),
            region_of(0.0, 1.0)} == {1, 2, 3, 4, 0}


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"formulation": "Consistent"}, "formulation = 'Consistent'"),
    ({"upper": "pinned"}, "upper = 'pinned'"),
    ({"first_stabilizer": 1}, "first_stabilizer = 1"),
])
def test_options_checked_in_one_place(kwargs: dict[str, object], needle: str) -> None:
    opts: dict[str, object] = {"formulation": "consistent", "upper": "blocked", "first_stabilizer": True}
    opts.update(kwargs)
    with pytest.raises(InvalidInputError, match=re.escape(needle)):
        check_options(opts["formulation"], opts["upper"], opts["first_stabilizer"])
    with pytest.raises(InvalidInputError, match=re.escape(needle)):
        solve_dimensionless(0.15, 0.15, 0.55, 0.15, 0.425, 75.0, 0.04, 6.0, 14.0, 0.5, 0.4,
                            **kwargs)  # type: ignore[arg-type]
    if "first_stabilizer" not in kwargs:
        with pytest.raises(InvalidInputError, match=re.escape(needle)):
            StationaryModel(CFG.assembly, CFG.bit, **kwargs)  # type: ignore[arg-type]
    assert FORMULATIONS == typing.get_args(Formulation)
    assert UPPER_CONDITIONS == typing.get_args(UpperCondition)


def test_grouped_geometry_equals_per_point_solve() -> None:
    """Runs of one assembly (constant blocks reuse that assembly's terms) give the same bits as
    the per-point solve, across block boundaries and in mixed blocks."""
    rng = np.random.default_rng(21)
    runs = [5000, 12000, 3000, 500, 700, 40, BLOCK_SIZE]  # runs shorter than MIN_RUN too
    geoms = []
    for _ in runs:
        k1, k2, k4 = rng.uniform(0.05, 0.3), rng.uniform(0.0, 0.2), rng.uniform(0.0, 0.2)
        k3 = 1 - k1 - k2 - k4
        geoms.append((k1, k2, k3, k4, k4 + rng.uniform(0, 1) * k3))
    g = [np.repeat([geo[i] for geo in geoms], runs) for i in range(5)]
    n = sum(runs)
    rest = [rng.uniform(1, 100, n), rng.uniform(1e-3, 1.5, n), rng.uniform(0.5, 60, n),
            rng.uniform(3, 400, n), rng.uniform(-3, 3, n), rng.uniform(0, math.pi, n)]
    for upper, formulation in itertools.product(("blocked", "free"), ("consistent", "thesis")):
        sol = solve_dimensionless(*g, *rest, upper=upper, formulation=formulation)
        edges = np.cumsum(runs)
        for i in [*range(0, n, 331), *edges[:-1] - 1, *edges[:-1], 8191, 8192, n - 1]:
            one = solve_dimensionless(*(float(a[i]) for a in g + rest), upper=upper, formulation=formulation)
            assert (sol.kappa[i], sol.beta[i]) == (one.kappa, one.beta), (i, upper, formulation)
