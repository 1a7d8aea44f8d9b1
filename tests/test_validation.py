"""One test per validation rule: invalid input raises InvalidInputError naming field and value."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bha_advisor.errors import InvalidInputError
from bha_advisor.model import Assembly, Bit, StationaryModel, solve_dimensionless

GOOD = dict(k1=0.15, k2=0.15, k3=0.55, k4=0.15, lam=0.425, eta=75.0, chi=0.04, pi_c=6.0,
            upsilon=14.0, phi=0.5, theta_m=0.4)


def call(**over: object):
    kw = dict(GOOD)
    kw.update(over)
    opts = {k: kw.pop(k) for k in ("gamma0", "gamma2", "upper", "first_stabilizer", "formulation") if k in kw}
    return solve_dimensionless(*kw.values(), **opts)


def raises(field: str, **over: object) -> InvalidInputError:
    with pytest.raises(InvalidInputError) as info:
        call(**over)
    assert info.value.field == field
    assert field in str(info.value)
    return info.value


@pytest.mark.parametrize("name", [*list(GOOD), "gamma0", "gamma2"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_is_named(name: str, bad: float) -> None:
    err = raises(name, **{name: bad})
    assert "finite" in err.allowed


def test_non_finite_element_in_array_names_index() -> None:
    eta = np.full(5, 75.0)
    eta[3] = np.nan
    err = raises("eta", eta=eta)
    assert "index (3,)" in str(err)


def test_geometry_sum_not_one() -> None:
    err = raises("k1+k2+k3+k4", k3=0.6)
    assert err.value == pytest.approx(1.05)


@pytest.mark.parametrize(("lam", "detail"), [(0.1, "above"), (0.75, "below")])
def test_actuator_outside_housing(lam: float, detail: str) -> None:
    err = raises("lam", lam=lam)
    assert err.value == lam and detail in str(err)


@pytest.mark.parametrize("name", ["k1", "k2", "k3", "k4"])
def test_negative_length(name: str) -> None:
    over = {name: -0.05}
    # keep the sum at 1 so the negative-length rule (not the sum rule) fires
    other = "k3" if name != "k3" else "k2"
    over[other] = GOOD[other] + GOOD[name] + 0.05
    if name in ("k4",):
        over["lam"] = 0.3
    raises(name, **over)


def test_k1_zero_with_first_stabilizer() -> None:
    err = raises("k1", k1=0.0, k3=0.7)
    assert "first stabilizer" in err.allowed


def test_k1_zero_without_first_stabilizer_is_valid() -> None:
    sol = call(k1=0.0, k3=0.7, first_stabilizer=False)
    assert math.isfinite(sol.kappa)


def test_zero_lambda2_and_lambda4_are_legitimate() -> None:
    sol = call(k2=0.0, k4=0.0, k3=0.85, lam=0.425)
    assert math.isfinite(sol.kappa) and sol.kappa != 0.0


@pytest.mark.parametrize("name", ["eta", "chi", "pi_c"])
def test_negative_resistance_or_cutting_wob(name: str) -> None:
    raises(name, **{name: -1.0})


@pytest.mark.parametrize("value", [0.0, -3.0])
def test_non_positive_stiffness(value: float) -> None:
    raises("upsilon", upsilon=value)


@pytest.mark.parametrize(("name", "value"), [("upper", "pinned"), ("formulation", "printed"),
                                             ("first_stabilizer", "yes")])
def test_unknown_option(name: str, value: str) -> None:
    raises(name, **{name: value})


# --- Dimensional layer -------------------------------------------------------------------------

ASM = Assembly(length_m=7.62, lambda1_m=1.143, lambda2_m=1.143, lambda3_m=4.191, lambda4_m=1.143,
               od_m=0.18415, id_m=0.05715)
BIT = Bit(radius_m=0.10795, gauge_height_m=0.2159, xi=75.0)


def asm_raises(field: str, **over: object) -> InvalidInputError:
    with pytest.raises(InvalidInputError) as info:
        dataclasses.replace(ASM, **over)
    assert info.value.field == field, str(info.value)
    return info.value


def test_assembly_lengths_must_sum_to_ell() -> None:
    err = asm_raises("lambda1_m+lambda2_m+lambda3_m+lambda4_m", lambda3_m=5.0)
    assert "k1+k2+k3+k4" in str(err)


@pytest.mark.parametrize("name", ["lambda1_m", "lambda2_m", "lambda3_m", "lambda4_m"])
def test_assembly_negative_length(name: str) -> None:
    over = {name: -0.5}
    other = "lambda3_m" if name != "lambda3_m" else "lambda2_m"
    over[other] = getattr(ASM, other) + getattr(ASM, name) + 0.5
    asm_raises(name, **over)


def test_assembly_zero_ell() -> None:
    asm_raises("length_m", length_m=0.0)


def test_assembly_lambda1_zero_with_first_stabilizer() -> None:
    asm_raises("lambda1_m", lambda1_m=0.0, lambda3_m=4.191 + 1.143)


def test_assembly_actuator_outside_lambda3() -> None:
    asm_raises("actuator_from_upper_stabilizer_m", actuator_from_upper_stabilizer_m=0.5)


@pytest.mark.parametrize(("over", "field"), [
    ({"od_m": -0.1}, "od_m"), ({"id_m": 0.2}, "id_m"), ({"od_m": None}, "od_m"),
    ({"od_m": None, "ei_n_m2": -1.0, "weight_n_per_m": 1000.0}, "ei_n_m2"),
    ({"od_m": None, "ei_n_m2": 1e7, "weight_n_per_m": 0.0}, "weight_n_per_m"),
    ({"ei_n_m2": 1e7}, "weight_n_per_m"),
    ({"youngs_modulus_pa": -2e11}, "youngs_modulus_pa"),
    ({"mud_density_kg_m3": 9000.0}, "mud_density_kg_m3"),
    ({"actuator_force_max_n": 0.0}, "actuator_force_max_n"),
    ({"od_m": math.nan}, "od_m"),
])
def test_assembly_material_rules(over: dict[str, object], field: str) -> None:
    asm_raises(field, **over)


@pytest.mark.parametrize(("over", "field"), [
    ({"radius_m": 0.0}, "radius_m"), ({"gauge_height_m": -0.1}, "gauge_height_m"),
    ({"xi": math.inf}, "xi"), ({"g1_n": -5.0}, "g1_n"), ({"g2_n": math.nan}, "g2_n"),
])
def test_bit_rules(over: dict[str, object], field: str) -> None:
    with pytest.raises(InvalidInputError) as info:
        dataclasses.replace(BIT, **over)
    assert info.value.field == field


@pytest.mark.parametrize(("wob", "force", "inc", "field"), [
    (-1.0, 0.0, 0.4, "wob_n"), (math.nan, 0.0, 0.4, "wob_n"), (1e5, math.inf, 0.4, "force_n"),
    (1e5, 0.0, -0.1, "inclination_rad"), (1e5, 0.0, 3.2, "inclination_rad"),
    (1e5, 0.0, math.nan, "inclination_rad"),
])
def test_operating_point_rules(wob: float, force: float, inc: float, field: str) -> None:
    model = StationaryModel(ASM, BIT)
    with pytest.raises(InvalidInputError) as info:
        model.predict(wob, force, inc)
    assert info.value.field == field


def test_unknown_model_options() -> None:
    with pytest.raises(InvalidInputError, match="formulation"):
        StationaryModel(ASM, BIT, formulation="printed")
    with pytest.raises(InvalidInputError, match="upper"):
        StationaryModel(ASM, BIT, upper="hinged")


# The blocked solve validates each block while it is in cache and runs the exact validation of
# every input only on a failure: the error must name the same field, value and index as the
# exact validation, wherever the bad element sits (first block, a later block, the last one).
BIG = (3, 7000)  # 21,000 points: three blocks of BLOCK_SIZE, a 2-D index in the message


def _big(over: dict[str, float], flat_index: int) -> dict[str, object]:
    kw: dict[str, object] = {k: np.full(BIG, v) for k, v in GOOD.items()}
    for name, value in over.items():
        arr = np.array(kw[name], dtype=float)
        arr.reshape(-1)[flat_index] = value
        kw[name] = arr
    return kw


@pytest.mark.parametrize("name", list(GOOD))
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("flat_index", [0, 9000, 20999])
def test_blocked_validation_names_the_element(name: str, bad: float, flat_index: int) -> None:
    with pytest.raises(InvalidInputError) as info:
        call(**_big({name: bad}, flat_index))
    idx = np.unravel_index(flat_index, BIG)
    assert info.value.field == name and "finite" in info.value.allowed
    assert f"index ({idx[0]}, {idx[1]})" in str(info.value)


@pytest.mark.parametrize(("name", "value", "field"), [
    ("eta", -1.0, "eta"), ("chi", -1e-3, "chi"), ("pi_c", -0.5, "pi_c"), ("upsilon", 0.0, "upsilon"),
    ("k2", -0.01, "k2"), ("k1", 0.0, "k1"), ("lam", 0.05, "lam"), ("k3", 0.6, "k1+k2+k3+k4"),
])
@pytest.mark.parametrize("flat_index", [5, 16400])
def test_blocked_rules_name_the_element(name: str, value: float, field: str, flat_index: int) -> None:
    with pytest.raises(InvalidInputError) as info:
        call(**_big({name: value}, flat_index))
    assert info.value.field == field
    assert str(flat_index % BIG[1] if name not in ("lam", "k3") else "index") in str(info.value)


@pytest.mark.parametrize("name", ["k1", "k3", "lam"])
def test_one_assembly_block_with_bad_geometry_names_the_index(name: str) -> None:
    bad = {"k1": -0.01, "k3": 0.7, "lam": 0.9}[name]
    kw: dict[str, object] = {k: np.full(20000, v) for k, v in GOOD.items()}
    geometry = np.array(kw[name])
    geometry[8192:] = bad  # the second block is one (bad) assembly
    kw[name] = geometry
    with pytest.raises(InvalidInputError) as info:
        call(**kw)
    assert "index (8192,)" in str(info.value)


def test_sin_theta_given_equals_theta_and_is_checked() -> None:
    rng = np.random.default_rng(8)
    theta = rng.uniform(0.0, math.pi, 20000)
    args = [np.full(20000, v) for v in list(GOOD.values())[:10]]
    args[9] = rng.uniform(-3, 3, 20000)
    a = solve_dimensionless(*args, theta)
    b = solve_dimensionless(*args, None, sin_theta_m=np.sin(theta))
    assert np.array_equal(a.kappa, b.kappa) and np.array_equal(a.beta, b.beta)
    one = solve_dimensionless(*(float(x[7]) for x in args), None, sin_theta_m=math.sin(theta[7]))
    assert (one.kappa, one.beta) == (a.kappa[7], a.beta[7])
    s = np.sin(theta)
    s[12345] = 1.5
    with pytest.raises(InvalidInputError, match=r"sin_theta_m = 1\.5.*index \(12345,\)"):
        solve_dimensionless(*args, None, sin_theta_m=s)
    with pytest.raises(InvalidInputError, match="sin_theta_m"):
        solve_dimensionless(*args, None, sin_theta_m=-1.01)
    with pytest.raises(InvalidInputError, match="exactly one of theta_m and sin_theta_m"):
        solve_dimensionless(*args, theta, sin_theta_m=s)
    with pytest.raises(InvalidInputError, match="exactly one of theta_m and sin_theta_m"):
        solve_dimensionless(*args, None)


def test_out_buffers_receive_the_same_bits_and_are_checked() -> None:
    rng = np.random.default_rng(9)
    args = [np.full((4, 5000), v) for v in GOOD.values()]
    args[9] = rng.uniform(-3, 3, (4, 5000))
    want = solve_dimensionless(*args)
    out = (np.empty((4, 5000)), np.empty((4, 5000)))
    got = solve_dimensionless(*args, out=out)
    assert got.kappa is out[0] and got.beta is out[1]
    assert np.array_equal(out[0], want.kappa) and np.array_equal(out[1], want.beta)
    for bad, needle in [((np.empty((4, 5000)), np.empty(5)), "out\\[1\\]"),
                        ((np.empty((5000, 4)).T, np.empty((4, 5000))), "out\\[0\\]"),
                        ((np.empty((4, 5000), dtype=np.float32), np.empty((4, 5000))), "out\\[0\\]"),
                        ((args[9], np.empty((4, 5000))), "overlapping"),
                        ((out[0], out[0]), "overlapping")]:
        with pytest.raises(InvalidInputError, match=needle):
            solve_dimensionless(*args, out=bad)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="None for scalar inputs"):
        solve_dimensionless(*GOOD.values(), out=out)
