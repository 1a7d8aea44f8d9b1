"""3D by toolface superposition (docs/model.md §8): planar limit, planes, FEM in two planes, inverse."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from beam_fem import Geometry, fem_stationary
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.errors import InvalidInputError
from bha_advisor.model import (
    NEAR_VERTICAL_SIN,
    PLANAR_LABEL,
    TOOLFACE_SUPERPOSITION_LABEL,
    StationaryModel,
    ValidityFlag,
    invert_toolface,
    split_force,
    turn_rate_deg_per_30m,
)
from bha_advisor.params.config import CASE_STUDY_CONFIG, load_config
from bha_advisor.units import DEG_PER_RAD, N_PER_TONNE_FORCE

CFG = load_config(CASE_STUDY_CONFIG)
WOB = 15 * N_PER_TONNE_FORCE
INC = math.pi / 8
TO30 = DEG_PER_RAD * 30.0
# The FEM is nodally exact; differences are float64 round-off in its solves (as test_stationary_fem).
FEM_RTOL = 1e-8
# Two algebraically equal float64 evaluations of the same linear model (superposition vs solve).
ROUNDOFF_RTOL = 1e-11


def _models() -> list[StationaryModel]:
    no_first = dataclasses.replace(CFG.assembly, lambda1_m=CFG.assembly.lambda1_m + CFG.assembly.lambda2_m,
                                   lambda2_m=0.0, first_stabilizer=False)
    out = []
    for formulation, upper in itertools.product(("consistent", "thesis"), ("blocked", "free")):
        out.append(CFG.build_model(formulation, upper))
        out.append(StationaryModel(no_first, CFG.bit, formulation=formulation, upper=upper))
    return out


MODELS = _models()
CASE = MODELS[0]


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("force", [-7.5e3, -2e3, 0.0, 3e3, 7.5e3])
@pytest.mark.parametrize("inc", [0.0, INC, math.pi / 2, 2.5])
def test_toolface_zero_equals_planar_exactly(model: StationaryModel, force: float, inc: float) -> None:
    planar = model.predict(WOB, force, inc)
    tf0 = model.predict(WOB, force, inc, toolface_rad=0.0)
    for name in ("curvature_per_m", "build_rate_deg_per_30m", "build_rate_deg_per_100ft",
                 "dls_deg_per_30m", "dls_deg_per_100ft", "tendency", "bit_tilt_rad",
                 "penetration_inclination_rad", "overgauge", "region", "flags",
                 "curvature_per_newton_force", "curvature_per_newton_wob",
                 "build_curvature_per_m", "curvature_toolface_rad", "bit_tilt_magnitude_rad"):
        assert getattr(tf0, name) == getattr(planar, name), name
    assert tf0.right_curvature_per_m == 0.0 and tf0.right_penetration_inclination_rad == 0.0
    assert tf0.model_label == TOOLFACE_SUPERPOSITION_LABEL and planar.model_label == PLANAR_LABEL
    assert planar.right_curvature_per_m == 0.0 and planar.turn_rate_deg_per_30m == 0.0
    assert math.isnan(planar.steering_toolface_rad)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("force", [-7.5e3, 2e3, 7.5e3])
def test_toolface_right_angle_builds_by_gravity_and_turns_by_the_steering_term(
        model: StationaryModel, force: float) -> None:
    gravity_only = model.predict(WOB, 0.0, INC)
    planar = model.predict(WOB, force, INC)
    right = model.predict(WOB, force, INC, toolface_rad=math.pi / 2)
    steering_term = planar.curvature_per_m - gravity_only.curvature_per_m
    # cos(pi/2) = 6.1e-17, not 0: the build differs from gravity-only by 6e-17 of the steering term.
    assert right.build_curvature_per_m == pytest.approx(gravity_only.curvature_per_m, rel=1e-15,
                                                        abs=1e-15 * abs(steering_term))
    assert right.right_curvature_per_m == pytest.approx(steering_term, rel=ROUNDOFF_RTOL)
    assert right.turn_rate_deg_per_30m == pytest.approx(steering_term / math.sin(INC) * TO30,
                                                        rel=ROUNDOFF_RTOL)
    assert right.dls_deg_per_30m == pytest.approx(
        math.hypot(gravity_only.curvature_per_m, steering_term) * TO30, rel=ROUNDOFF_RTOL)
    assert right.curvature_toolface_rad == pytest.approx(
        math.atan2(steering_term, gravity_only.curvature_per_m), abs=1e-12)
    left = model.predict(WOB, force, INC, toolface_rad=-math.pi / 2)
    assert left.right_curvature_per_m == pytest.approx(-right.right_curvature_per_m, rel=1e-15)


def test_positive_force_to_the_right_turns_right_in_region_one() -> None:
    p = CASE.predict(WOB, 5e3, INC, toolface_rad=math.pi / 2)
    assert p.region == 1 and p.turn_rate_deg_per_30m > 0.0 and p.right_curvature_per_m > 0.0


@pytest.mark.parametrize(("model", "tau", "force", "inc"), list(itertools.product(
    MODELS, [0.3, 1.2, 2.0, -2.7], [4e3, -6e3], [INC, 1.3])))
def test_two_plane_fem_agrees(model: StationaryModel, tau: float, force: float, inc: float) -> None:
    """Build plane: FEM with gravity and F cos tau; right plane: FEM with F sin tau, no gravity."""
    p = model.predict(WOB, force, inc, toolface_rad=tau)
    d = p.dimensionless
    g = Geometry(model.k1, model.k2, model.k3, model.k4, model.lam)
    first = model.assembly.first_stabilizer
    phi = force / model.w_ell_n
    kb, bb = fem_stationary(g, model.eta, model.chi, d.pi_c, model.upsilon, phi * math.cos(tau),
                            math.sin(inc), model.upper, first, model.formulation,
                            gamma0=model.gamma0, gamma2=model.gamma2)
    kr, br = fem_stationary(g, model.eta, model.chi, d.pi_c, model.upsilon, phi * math.sin(tau),
                            0.0, model.upper, first, model.formulation)
    assert d.kappa == pytest.approx(kb, rel=FEM_RTOL, abs=1e-14)
    assert d.beta == pytest.approx(bb, rel=FEM_RTOL, abs=1e-14)
    assert d.kappa_right == pytest.approx(kr, rel=FEM_RTOL, abs=1e-14)
    assert d.beta_right == pytest.approx(br, rel=FEM_RTOL, abs=1e-14)
    assert p.bit_tilt_magnitude_rad == pytest.approx(math.hypot(bb, br), rel=FEM_RTOL)
    assert p.overgauge == pytest.approx(CFG.bit.overgauge0 + 2 / math.pi * model.nu * math.hypot(bb, br),
                                        rel=FEM_RTOL)


def test_turn_rate_is_nan_near_vertical_with_a_reason() -> None:
    p = CASE.predict(WOB, 5e3, 0.0, toolface_rad=1.0)
    assert math.isnan(p.turn_rate_deg_per_30m) and math.isnan(p.turn_rate_deg_per_100ft)
    assert p.right_curvature_per_m > 0.0
    assert any("turn rate undefined near vertical" in r for r in p.reasons)
    tilted = CASE.predict(WOB, 5e3, 2 * NEAR_VERTICAL_SIN, toolface_rad=1.0)
    assert math.isfinite(tilted.turn_rate_deg_per_30m)
    assert math.isnan(turn_rate_deg_per_30m(1e-3, 0.0))
    rates = turn_rate_deg_per_30m(np.array([1e-3, 1e-3]), np.array([0.0, 0.5]))
    assert np.isnan(rates).tolist() == [True, False]


def test_infinite_toolface_is_refused() -> None:
    with pytest.raises(InvalidInputError, match="toolface_rad"):
        CASE.predict(WOB, 5e3, INC, toolface_rad=math.inf)
    with pytest.raises(InvalidInputError, match="toolface_rad"):
        split_force(np.array([1.0, 2.0]), np.array([0.0, -math.inf]))
    with pytest.raises(InvalidInputError, match=r"force_n.*index \(1,\)"):
        split_force(np.array([1.0, math.nan]), 0.0)


def test_curvature_terms_vectorised_reproduce_predict() -> None:
    rng = np.random.default_rng(3)
    wob = rng.uniform(5e3, 250e3, 200)  # includes W <= G1 (10 kN)
    inc = rng.uniform(0.0, math.pi, 200)
    force = rng.uniform(-7.5e3, 7.5e3, 200)
    terms = CASE.curvature_terms(wob, inc)
    assert terms.weight_per_m.shape == terms.per_force_per_m_n.shape == (200,)
    for i in range(200):
        p = CASE.predict(float(wob[i]), float(force[i]), float(inc[i]))
        assert terms.per_force_per_m_n[i] == p.curvature_per_newton_force  # same arithmetic
        assert terms.weight_per_m[i] + terms.per_force_per_m_n[i] * force[i] == pytest.approx(
            p.curvature_per_m, rel=ROUNDOFF_RTOL, abs=1e-18)
        assert bool(terms.in_regime_ii[i]) == (not p.flags & ValidityFlag.WOB_AT_OR_BELOW_G1)
    scalar = CASE.curvature_terms(WOB, INC)
    assert isinstance(scalar.weight_per_m, float)
    assert scalar.weight_per_m == CASE.predict(WOB, 0.0, INC).curvature_per_m
    with pytest.raises(InvalidInputError, match=r"inclination_rad.*index \(1,\)"):
        CASE.curvature_terms(WOB, np.array([0.1, 4.0]))
    with pytest.raises(InvalidInputError, match="wob_n"):
        CASE.curvature_terms(np.array([-1.0]), INC)


def test_split_force_planar_and_3d() -> None:
    assert split_force(5e3, math.nan) == (5e3, 0.0)
    assert split_force(-5e3, math.nan) == (-5e3, 0.0)
    b, r = split_force(5e3, math.pi / 2)
    assert b == pytest.approx(0.0, abs=1e-12) and r == 5e3
    arr = split_force(np.array([5e3, 5e3, -2e3]), np.array([math.nan, 0.0, math.pi / 3]))
    assert arr.build_n.tolist() == pytest.approx([5e3, 5e3, -1e3])
    assert arr.right_n.tolist() == pytest.approx([0.0, 0.0, -2e3 * math.sin(math.pi / 3)])


@pytest.mark.parametrize("model", MODELS[:4])
@pytest.mark.parametrize(("build", "turn"), [(0.1, 0.05), (-0.02, -0.08), (0.0, 0.0), (0.05, 0.0)])
def test_steer_3d_round_trips(model: StationaryModel, build: float, turn: float) -> None:
    g = model.predict(WOB, 0.0, INC).build_rate_deg_per_30m
    s = model.steer(WOB, INC, g + build, g * 0 + turn)
    assert not s.clamped and s.force_n <= model.force_max_n
    assert s.model_label == TOOLFACE_SUPERPOSITION_LABEL
    p = model.predict(WOB, s.force_n, INC, toolface_rad=s.toolface_rad)
    assert p.build_rate_deg_per_30m == pytest.approx(g + build, rel=1e-9, abs=1e-12)
    assert p.turn_rate_deg_per_30m == pytest.approx(turn, rel=1e-9, abs=1e-12)
    assert s.achieved_turn_deg_per_30m == pytest.approx(turn, rel=1e-9, abs=1e-12)
    assert s.force_n == pytest.approx(math.hypot(s.build_force_n, s.right_force_n), rel=1e-12)


def test_steer_planar_default_is_unchanged_and_turn_zero_matches_it() -> None:
    planar = CASE.steer(WOB, INC, 0.05)
    assert math.isnan(planar.toolface_rad) and planar.model_label == PLANAR_LABEL
    assert planar.build_force_n == planar.force_n
    zero_turn = CASE.steer(WOB, INC, 0.05, 0.0)
    assert zero_turn.build_force_n == planar.force_n and zero_turn.right_force_n == 0.0
    assert zero_turn.force_n == abs(planar.force_n)
    assert zero_turn.toolface_rad == (0.0 if planar.force_n >= 0 else math.pi)


def test_steer_3d_clamps_to_the_closest_achievable_point() -> None:
    s = CASE.steer(WOB, INC, 5.0, 5.0)  # far beyond 7.5 kN
    assert s.clamped and s.force_n == CASE.force_max_n and s.unclamped_force_n > CASE.force_max_n
    assert s.flags & ValidityFlag.TARGET_UNREACHABLE
    assert "force clamped at toolface" in s.reasons[-1] and "closest achievable" in s.reasons[-1]
    # The clamped point minimises the distance to the target over the disc |F| <= F_max.
    terms = CASE.curvature_terms(WOB, INC)
    kb_t, kr_t = 5.0 / TO30, 5.0 / TO30 * math.sin(INC)
    tau = np.linspace(-math.pi, math.pi, 3601)
    kb = terms.weight_per_m + terms.per_force_per_m_n * CASE.force_max_n * np.cos(tau)
    kr = terms.per_force_per_m_n * CASE.force_max_n * np.sin(tau)
    best = float(np.min(np.hypot(kb - kb_t, kr - kr_t)))
    got_kb = terms.weight_per_m + terms.per_force_per_m_n * s.build_force_n
    got_kr = terms.per_force_per_m_n * s.right_force_n
    assert math.hypot(got_kb - kb_t, got_kr - kr_t) <= best * (1 + 1e-9)


def test_invert_toolface_zero_gain_and_bad_input() -> None:
    met = invert_toolface(1e-4, 0.0, 1e-4, 0.0, 7.5e3)
    assert met.force_n == 0.0 and not met.clamped
    stuck = invert_toolface(2e-4, 1e-4, 1e-4, 0.0, 7.5e3)
    assert stuck.clamped and stuck.force_n == 7.5e3 and math.isinf(stuck.unclamped_force_n)
    assert stuck.toolface_rad == pytest.approx(math.pi / 4)
    with pytest.raises(InvalidInputError, match="force_max_n"):
        invert_toolface(0.0, 0.0, 0.0, 1e-9, 0.0)
    with pytest.raises(InvalidInputError, match="target_right_curvature_per_m"):
        invert_toolface(0.0, math.nan, 0.0, 1e-9, 1.0)


def test_invert_toolface_vectorised_equals_scalar() -> None:
    rng = np.random.default_rng(5)
    kb, kr, kw = (rng.normal(0, 1e-4, 50) for _ in range(3))
    kf = rng.normal(0, 2e-8, 50)
    vec = invert_toolface(kb, kr, kw, kf, 7.5e3)
    for i in range(50):
        one = invert_toolface(float(kb[i]), float(kr[i]), float(kw[i]), float(kf[i]), 7.5e3)
        assert (one.force_n, one.toolface_rad, one.build_n, one.right_n, one.clamped) == (
            vec.force_n[i], vec.toolface_rad[i], vec.build_n[i], vec.right_n[i], vec.clamped[i])


@settings(max_examples=200, deadline=None)
@given(force=st.floats(-7.4e3, 7.4e3), tau=st.floats(-math.pi, math.pi), inc=st.floats(0.05, 3.09),
       wob=st.floats(20e3, 250e3), model_index=st.integers(0, len(MODELS) - 1))
def test_superposition_properties(force: float, tau: float, inc: float, wob: float,
                                  model_index: int) -> None:
    """Linear superposition: K_b = K_w + K_Phi F cos tau, K_r = K_Phi F sin tau; rotating the
    toolface by pi equals negating the force; the inverse of a prediction returns its command."""
    model = MODELS[model_index]
    p = model.predict(wob, force, inc, toolface_rad=tau)
    terms = model.curvature_terms(wob, inc)
    scale = abs(terms.weight_per_m) + abs(terms.per_force_per_m_n) * model.force_max_n
    assert p.build_curvature_per_m == pytest.approx(
        terms.weight_per_m + terms.per_force_per_m_n * force * math.cos(tau), abs=1e-12 * scale)
    assert p.right_curvature_per_m == pytest.approx(
        terms.per_force_per_m_n * force * math.sin(tau), abs=1e-12 * scale)
    flipped = model.predict(wob, -force, inc, toolface_rad=tau + math.pi)
    assert flipped.build_curvature_per_m == pytest.approx(p.build_curvature_per_m, abs=1e-12 * scale)
    assert flipped.right_curvature_per_m == pytest.approx(p.right_curvature_per_m, abs=1e-12 * scale)
    assert p.dls_deg_per_30m >= abs(p.build_rate_deg_per_30m) * (1 - 1e-15)
    s = model.steer(wob, inc, p.build_rate_deg_per_30m, p.turn_rate_deg_per_30m)
    assert not s.clamped  # |F| < F_max was commanded (margin for round-off at the limit)
    assert s.build_force_n == pytest.approx(force * math.cos(tau), abs=1e-6 * model.force_max_n)
    assert s.right_force_n == pytest.approx(force * math.sin(tau), abs=1e-6 * model.force_max_n)


@settings(max_examples=200, deadline=None)
@given(kb=st.floats(-1e-3, 1e-3), kr=st.floats(-1e-3, 1e-3), kw=st.floats(-1e-4, 1e-4),
       kf=st.floats(-1e-7, 1e-7).filter(lambda v: abs(v) > 1e-12), fmax=st.floats(1e2, 1e5))
def test_invert_toolface_properties(kb: float, kr: float, kw: float, kf: float, fmax: float) -> None:
    sol = invert_toolface(kb, kr, kw, kf, fmax)
    assert 0.0 <= sol.force_n <= fmax and -math.pi <= sol.toolface_rad <= math.pi
    assert sol.force_n == pytest.approx(math.hypot(sol.build_n, sol.right_n), rel=1e-12, abs=1e-9)
    if not sol.clamped:
        assert kw + kf * sol.build_n == pytest.approx(kb, rel=1e-9, abs=1e-15)
        assert kf * sol.right_n == pytest.approx(kr, rel=1e-9, abs=1e-15)
    else:
        assert sol.force_n == fmax and sol.unclamped_force_n > fmax
        # the achieved point lies on the ray from (K_w, 0) toward the target
        ab, ar = kf * sol.build_n, kf * sol.right_n
        tb, tr = kb - kw, kr
        assert ab * tr - ar * tb == pytest.approx(0.0, abs=1e-9 * math.hypot(ab, ar) * math.hypot(tb, tr))
        assert ab * tb + ar * tr > 0.0


def test_invert_toolface_with_a_right_bias() -> None:
    """K_r = K_r0 + K_Phi F_r (a calibrated walk bias K_r0): the inverse lands the target and
    clamps toward it from the disc's centre (K_w, K_r0)."""
    kw, kf, kr0, fmax = 1e-4, 2e-8, -3e-5, 7.5e3
    sol = invert_toolface(1.2e-4, 4e-5, kw, kf, fmax, right_weight_per_m=kr0)
    assert not sol.clamped
    assert kw + kf * sol.build_n == pytest.approx(1.2e-4, rel=1e-12)
    assert kr0 + kf * sol.right_n == pytest.approx(4e-5, rel=1e-12)
    far = invert_toolface(1e-4, 1.0, kw, kf, fmax, right_weight_per_m=kr0)
    assert far.clamped and far.force_n == fmax and far.toolface_rad == pytest.approx(math.pi / 2)
    assert invert_toolface(1e-4, 0.0, kw, kf, fmax, right_weight_per_m=kr0).right_n == pytest.approx(
        -kr0 / kf, rel=1e-12)  # zero turn needs the force that cancels the bias
