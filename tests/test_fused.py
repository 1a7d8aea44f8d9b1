"""The fused (numba) solve equals the numpy path bit for bit, and refuses bad input alike.

``solve_dimensionless`` takes the compiled kernel of ``model/fused.py`` for arrays of at least
``FUSED_MIN_POINTS`` points. The reference is the numpy path (``BHA_ADVISOR_NUMBA=0``), the
vectorised arithmetic as it was before the kernel, and the scalar solve (floats in). Equality
is exact (``np.array_equal`` and equal signs of zero), never approximate. For bad input the
error must be the numpy path's, naming the same field, index and value, and must name what
an independent reading of the defect says.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.errors import InvalidInputError
from bha_advisor.model import StationaryModel, fused, solve_dimensionless
from bha_advisor.model import stationary as sta
from bha_advisor.params.config import CASE_STUDY_CONFIG, load_config

NAMES = ("k1", "k2", "k3", "k4", "lam", "eta", "chi", "pi_c", "upsilon", "phi", "theta_m",
         "gamma0", "gamma2")
CASES = [(u, f, m) for u in ("blocked", "free") for f in (True, False) for m in ("consistent", "thesis")]
N_MIN = sta.FUSED_MIN_POINTS


@contextlib.contextmanager
def numpy_path() -> Iterator[None]:
    """Run solve_dimensionless on the numpy path (the documented BHA_ADVISOR_NUMBA=0 switch)."""
    old = os.environ.get("BHA_ADVISOR_NUMBA")
    os.environ["BHA_ADVISOR_NUMBA"] = "0"
    try:
        yield
    finally:
        if old is None:
            del os.environ["BHA_ADVISOR_NUMBA"]
        else:
            os.environ["BHA_ADVISOR_NUMBA"] = old


def inputs(rng: np.random.Generator, n: int, scalar: set[str], gammas: str,
           wide_theta: bool) -> dict[str, Any]:
    """Valid random inputs: arrays of n points, or one float for the names in ``scalar``."""
    k1 = rng.uniform(0.02, 0.45, n)
    k2 = rng.uniform(0.0, 0.3, n)
    k4 = rng.uniform(0.0, 0.25, n)
    k3 = 1.0 - k1 - k2 - k4
    lam = k4 + rng.uniform(0.0, 1.0, n) * k3
    v: dict[str, Any] = dict(
        k1=k1, k2=k2, k3=k3, k4=k4, lam=lam, eta=rng.uniform(0.0, 100.0, n),
        chi=rng.uniform(0.0, 1.6, n), pi_c=rng.uniform(0.0, 63.0, n),
        upsilon=rng.uniform(1.0, 470.0, n), phi=rng.uniform(-3.0, 3.0, n),
        theta_m=rng.uniform(-1e4, 1e4, n) if wide_theta else rng.uniform(0.0, math.pi, n),
        gamma0=0.0, gamma2=0.0,
    )
    if gammas == "array":
        v["gamma0"], v["gamma2"] = rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n)
    elif gammas == "scalar":
        v["gamma0"], v["gamma2"] = float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.5, 0.5))
    geometry = {"k1", "k2", "k3", "k4", "lam"}
    if scalar & geometry:  # one assembly for all points keeps the geometry identities
        for g in geometry:
            v[g] = float(v[g][0])
    for name in scalar - geometry:
        v[name] = float(v[name][0])
    return v


def call(v: dict[str, Any], case: tuple[str, bool, str], given_sin: bool,
         out: tuple[np.ndarray, np.ndarray] | None = None) -> Any:
    upper, first, formulation = case
    pos = [v[n] for n in NAMES[:10]]
    kw: dict[str, Any] = dict(gamma0=v["gamma0"], gamma2=v["gamma2"], upper=upper,
                              first_stabilizer=first, formulation=formulation, out=out)
    if given_sin:
        return solve_dimensionless(*pos, None, sin_theta_m=np.sin(v["theta_m"]), **kw)
    return solve_dimensionless(*pos, v["theta_m"], **kw)


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal element for element, NaN where NaN, and the same sign of every zero."""
    return bool(np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a), np.signbit(b)))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), case=st.sampled_from(CASES),
       n=st.integers(N_MIN, N_MIN + 3000), scalar=st.sets(st.sampled_from(NAMES[:11]), max_size=4),
       gammas=st.sampled_from(["zero", "scalar", "array"]), given_sin=st.booleans(),
       wide_theta=st.booleans(), use_out=st.booleans())
def test_fused_equals_numpy_path_and_scalar_solve(seed: int, case: tuple[str, bool, str], n: int,
                                                  scalar: set[str], gammas: str, given_sin: bool,
                                                  wide_theta: bool, use_out: bool) -> None:
    rng = np.random.default_rng(seed)
    v = inputs(rng, n, scalar, gammas, wide_theta)
    out = (np.empty(n), np.empty(n)) if use_out else None
    got = call(v, case, given_sin, out)
    with numpy_path():
        want = call(v, case, given_sin)
    assert same_bits(got.kappa, want.kappa) and same_bits(got.beta, want.beta)
    if out is not None:
        assert got.kappa is out[0] and got.beta is out[1]
    for i in rng.integers(0, n, 3):  # the scalar solve (floats in, floats out): the same bits
        one = call({k: x if isinstance(x, float) else float(x[i]) for k, x in v.items()}, case, given_sin)
        assert (one.kappa, one.beta) == (got.kappa[i], got.beta[i])


def test_fused_kernel_runs_and_accepts_valid_input() -> None:
    """The large-array path really is the kernel (it accepts valid input: no fallback)."""
    rng = np.random.default_rng(3)
    n = N_MIN
    v = inputs(rng, n, set(), "zero", False)
    flat = [np.asarray(v[k], dtype=np.float64).reshape(-1) for k in NAMES]
    for x in flat:
        x.flags.writeable = False
    kappa, beta = np.empty(n), np.empty(n)
    for case in CASES:
        code = fused.case_of(*case)
        assert fused.solve_flat(code, flat, False, False, case[1], False,
                                sta.GEOMETRY_SUM_TOLERANCE, sta.ACTUATOR_POSITION_TOLERANCE, kappa, beta)
        with numpy_path():
            want = call(v, case, False)
        assert same_bits(kappa, want.kappa) and same_bits(beta, want.beta)
    flat[7] = flat[7].copy()
    flat[7][n - 1] = -1.0  # a negative Pi_c at the last point: the kernel says "not valid"
    flat[7].flags.writeable = False
    assert not fused.solve_flat(0, flat, False, False, True, False, sta.GEOMETRY_SUM_TOLERANCE,
                                sta.ACTUATOR_POSITION_TOLERANCE, kappa, beta)


def test_sin_in_the_kernel_is_the_scalar_sine() -> None:
    """sin(theta_m) taken in the kernel equals math.sin (the scalar path's) at special angles."""
    n = N_MIN
    theta = np.resize(np.array([0.0, -0.0, math.pi, math.pi / 2, 1e-300, 5e-324, 1e22, -3.0e5,
                                2.0**60, 0.7853981633974483]), n)
    g = dict(k1=0.15, k2=0.15, k3=0.55, k4=0.15, lam=0.425, eta=75.0, chi=0.04, pi_c=6.0,
             upsilon=14.0, phi=0.5)
    got = solve_dimensionless(*g.values(), theta)
    want = solve_dimensionless(*g.values(), None, sin_theta_m=np.array([math.sin(t) for t in theta]))
    assert same_bits(got.kappa, want.kappa) and same_bits(got.beta, want.beta)


# Bad values by kind, and the fields each applies to (the rule the numpy path checks).
NONNEG = ("k1", "k2", "k3", "k4", "eta", "chi", "pi_c")


def defect(kind: str, name: str, rng: np.random.Generator) -> float:
    if kind == "nan":
        return math.nan
    if kind == "inf":
        return math.inf if rng.integers(2) else -math.inf
    if kind == "negative":
        return -float(rng.uniform(1e-9, 10.0))
    if kind == "zero":
        return 0.0
    raise AssertionError(kind)


BAD_KINDS = [("nan", n) for n in NAMES] + [("inf", n) for n in NAMES] + \
    [("negative", n) for n in (*NONNEG, "upsilon")] + [("zero", "k1"), ("zero", "upsilon")] + \
    [("sin", "sin_theta_m"), ("sum", "k1+k2+k3+k4"), ("lam_low", "lam"), ("lam_high", "lam")]


@settings(max_examples=120, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), bad=st.sampled_from(BAD_KINDS),
       n=st.integers(N_MIN, N_MIN + 40000), broadcast=st.booleans(), case=st.sampled_from(CASES))
def test_bad_input_names_same_field_index_and_value(seed: int, bad: tuple[str, str], n: int,
                                                    broadcast: bool, case: tuple[str, bool, str]) -> None:
    """A defect at a random position (or in a broadcast scalar) raises the numpy path's error."""
    kind, name = bad
    if kind == "zero" and name == "k1" and not case[1]:
        case = (case[0], True, case[2])  # k1 = 0 is only refused with a first stabilizer
    rng = np.random.default_rng(seed)
    given_sin = kind == "sin"
    v = inputs(rng, n, set(), "array" if name.startswith("gamma") else "zero", False)
    pos = int(rng.integers(0, n))
    geometry = ("k1", "k2", "k3", "k4", "lam")
    field = name
    if kind == "sum":
        target = "k3"
    elif kind in ("lam_low", "lam_high"):
        target = "lam"
    else:
        target = "theta_m" if given_sin else name
    scalar_defect = broadcast and target not in geometry  # geometry scalars: one assembly
    if scalar_defect:
        v[target] = float(np.asarray(v[target]).reshape(-1)[pos])
    arr = v[target]
    if kind == "sum":
        arr[pos] += 1e-6
        value: float = float(v["k1"][pos] + v["k2"][pos] + (v["k3"][pos] + v["k4"][pos]))
    elif kind == "lam_low":
        arr[pos] = v["k4"][pos] - 1e-9
        value = float(arr[pos])
    elif kind == "lam_high":
        arr[pos] = v["k3"][pos] + v["k4"][pos] + 1e-9
        value = float(arr[pos])
    else:
        value = 1.5 if given_sin else defect(kind, name, rng)
        if scalar_defect:
            v[target] = value
        else:
            arr[pos] = value
    sin = None
    if given_sin:
        sin = np.sin(v["theta_m"]) if not scalar_defect else math.sin(v["theta_m"])
        if scalar_defect:
            sin = value
        else:
            sin[pos] = value

    def run() -> InvalidInputError:
        upper, first, formulation = case
        kw: dict[str, Any] = dict(gamma0=v["gamma0"], gamma2=v["gamma2"], upper=upper,
                                  first_stabilizer=first, formulation=formulation)
        with pytest.raises(InvalidInputError) as info:
            if given_sin:
                solve_dimensionless(*(v[k] for k in NAMES[:10]), None, sin_theta_m=sin, **kw)
            else:
                solve_dimensionless(*(v[k] for k in NAMES[:11]), **kw)
        return info.value

    got = run()
    with numpy_path():
        want = run()
    assert (got.field, str(got)) == (want.field, str(want))
    # What the defect itself says, read independently of either path:
    assert got.field == field
    got_value = float(got.value)  # type: ignore[arg-type]
    assert (math.isnan(value) and math.isnan(got_value)) or got_value == value
    if scalar_defect:
        assert "index" not in str(got)
    else:
        assert f"index ({pos},)" in str(got)


@pytest.mark.parametrize("upper", ["blocked", "free"])
@pytest.mark.parametrize("formulation", ["consistent", "thesis"])
@pytest.mark.parametrize("first", [True, False])
def test_fused_equals_stationary_model_predict(upper: str, formulation: str, first: bool) -> None:
    """The kernel's curvature and bit angle are StationaryModel.predict's, bit for bit."""
    cfg = load_config(CASE_STUDY_CONFIG)
    asm = cfg.assembly if first else dataclasses.replace(
        cfg.assembly, lambda1_m=cfg.assembly.lambda1_m + cfg.assembly.lambda2_m, lambda2_m=0.0,
        first_stabilizer=False)
    m = StationaryModel(asm, cfg.bit, formulation=formulation, upper=upper)
    rng = np.random.default_rng(12)
    n = N_MIN + 5
    # W > G1 (at Pi_c = 0 the free, no-first-stabilizer system is singular: predict divides by 0)
    wob, force, inc = rng.uniform(20e3, 250e3, n), rng.uniform(-7.5e3, 7.5e3, n), rng.uniform(0.0, math.pi, n)
    pi_c = np.maximum(wob / m.w_ell_n - m.gamma1, 0.0)
    sol = solve_dimensionless(m.k1, m.k2, m.k3, m.k4, m.lam, m.eta, m.chi, pi_c, m.upsilon,
                              force / m.w_ell_n, inc, gamma0=m.gamma0, gamma2=m.gamma2, upper=upper,
                              formulation=formulation, first_stabilizer=first)
    for i in rng.integers(0, n, 300):
        d = m.predict(float(wob[i]), float(force[i]), float(inc[i])).dimensionless
        assert (d.kappa, d.beta) == (sol.kappa[i], sol.beta[i])
