"""Table 1 / Table C.1 against an independent FEM beam solution; simplified matrix terms."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from beam_fem import Geometry, fem_coefficients

from bha_advisor.model import generic_matrix_terms, matrix_terms, table1, table_c1

# (k1, k2, k4, actuator fraction inside lambda3). Includes zero lambda2 and lambda4
# (legitimate designs, thesis Part III §3.2.2), an off-centre actuator and actuators on the
# bearings themselves.
GEOMETRIES = [
    (0.15, 0.15, 0.15, 0.5),  # the case study
    (0.05, 0.05, 0.05, 0.5),
    (0.25, 0.0, 0.0, 0.5),
    (0.10, 0.30, 0.10, 0.3),
    (0.35, 0.10, 0.20, 0.8),
    (0.02, 0.20, 0.0, 0.0),
    (0.30, 0.0, 0.25, 1.0),
]


def _geometry(k1: float, k2: float, k4: float, frac: float) -> Geometry:
    k3 = 1.0 - k1 - k2 - k4
    return Geometry(k1, k2, k3, k4, k4 + frac * k3)


# Tolerance: FEM and closed forms are both exact up to float64 round-off of O(1/k1^2) terms.
RTOL = 1e-9
ATOL = 1e-9


@pytest.mark.parametrize(("geom", "upper"), list(itertools.product(GEOMETRIES, ["blocked", "free"])))
def test_table1_matches_fem(geom: tuple[float, ...], upper: str) -> None:
    g = _geometry(*geom)
    fem = fem_coefficients(g, upper, first_stabilizer=True)
    tab = table1(g.k1, g.k2, g.k3, g.k4, g.lam, upper)._asdict()
    scale = max(abs(v) for v in fem.values())
    for name, value in fem.items():
        assert float(tab[name]) == pytest.approx(value, rel=RTOL, abs=ATOL * scale), name


@pytest.mark.parametrize(("geom", "upper"), list(itertools.product(GEOMETRIES, ["blocked", "free"])))
def test_table_c1_matches_fem(geom: tuple[float, ...], upper: str) -> None:
    g = _geometry(*geom)
    fem = fem_coefficients(g, upper, first_stabilizer=False)
    tab = table_c1(g.k3, g.k4, g.lam, upper)._asdict()
    for name, value in fem.items():
        assert float(tab[name]) == pytest.approx(value, rel=RTOL, abs=ATOL), name


@pytest.mark.parametrize("upper", ["blocked", "free"])
@pytest.mark.parametrize("formulation", ["consistent", "thesis"])
@pytest.mark.parametrize("first", [True, False])
def test_simplified_terms_equal_generic_combination(upper: str, formulation: str, first: bool) -> None:
    """The hand-simplified Mbk/Mkk terms equal docs/model.md §3's literal combinations."""
    rng = np.random.default_rng(7)
    k1 = rng.uniform(0.01, 0.45, 200)
    k2 = rng.uniform(0.0, 0.25, 200)
    k4 = rng.uniform(0.0, 0.25, 200)
    k3 = 1.0 - k1 - k2 - k4
    lam = k4 + rng.uniform(0.0, 1.0, 200) * k3
    fast = matrix_terms(k1, k2, k3, k4, lam, upper, first, formulation)
    coeffs = table1(k1, k2, k3, k4, lam, upper) if first else table_c1(k3, k4, lam, upper)
    ref = generic_matrix_terms(coeffs, k1, formulation, first)
    for name in fast._fields:
        got = np.broadcast_to(np.asarray(getattr(fast, name), dtype=float), k1.shape)
        want = np.broadcast_to(np.asarray(getattr(ref, name), dtype=float), k1.shape)
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-11, err_msg=name)


@pytest.mark.parametrize("k1", [0.02, 0.1, 0.15, 0.3, 0.4])
def test_bent_shaft_invariant_consistent(k1: float) -> None:
    """A shaft bent exactly to the hole, no loads: f2 = 0 and m = Upsilon*kappa (consistent)."""
    upsilon, kappa = 14.0, 3e-3
    c = table1(k1, 0.1, 1.0 - k1 - 0.2, 0.1, 0.1 + (0.8 - k1) / 2, "blocked")
    s1 = upsilon * k1 * kappa / 2.0  # consistent, beta = 0
    s0 = -upsilon * (1.0 - k1) * kappa / 2.0
    kink = upsilon * kappa / 2.0  # Upsilon * theta_k, theta_k = kappa/2
    f2 = c.fb * s1 + c.fs * s0 + c.fk * kink
    m = c.mb * s1 + c.ms * s0 + c.mk * kink
    assert f2 == pytest.approx(0.0, abs=1e-12)
    assert m == pytest.approx(upsilon * kappa, rel=1e-12)
    # The thesis formulation does not have this property (docs/model.md §3).
    s1t, s0t = upsilon * kappa / 2.0, -upsilon * kappa / 2.0
    f2t = c.fb * s1t + c.fs * s0t + c.fk * kink
    mt = c.mb * s1t + c.ms * s0t + c.mk * kink
    assert f2t == pytest.approx(-3 * upsilon * kappa / (2 * k1**2), rel=1e-12)
    assert mt == pytest.approx(3 * upsilon * kappa / (2 * k1), rel=1e-12)
