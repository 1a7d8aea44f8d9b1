"""The stationary solve against the independent FEM beam + bit-rock solution."""

from __future__ import annotations

import itertools
import math

import pytest
from beam_fem import BeamProblem, Geometry, fem_stationary, solve_beam

from bha_advisor.model import solve_dimensionless

GEOMS = [Geometry(0.15, 0.15, 0.55, 0.15, 0.425), Geometry(0.05, 0.0, 0.95, 0.0, 0.3),
         Geometry(0.3, 0.1, 0.4, 0.2, 0.5)]
POINTS = [  # eta, chi, pi_c, upsilon, phi, theta_m, gamma0, gamma2
    (75.0, 0.0402, 6.0, 14.05, 0.52, math.pi / 8, 0.0, 0.0),
    (10.0, 1.0, 25.0, 100.0, -2.0, math.pi / 4, 0.0, 0.0),
    (1.0, 1e-3, 0.5, 5.0, 3.0, math.pi / 2, 0.01, -0.02),
]
# Tolerance: the FEM is nodally exact; differences are float64 round-off in two solves.
RTOL = 1e-8


@pytest.mark.parametrize(
    ("geom", "point", "upper", "formulation", "first"),
    list(itertools.product(GEOMS, POINTS, ["blocked", "free"], ["consistent", "thesis"], [True, False])),
)
def test_stationary_matches_fem(geom: Geometry, point: tuple[float, ...], upper: str,
                                formulation: str, first: bool) -> None:
    eta, chi, pi_c, ups, phi, theta, g0, g2 = point
    want_k, want_b = fem_stationary(geom, eta, chi, pi_c, ups, phi, math.sin(theta), upper, first,
                                    formulation, gamma0=g0, gamma2=g2)
    got = solve_dimensionless(geom.k1, geom.k2, geom.k3, geom.k4, geom.lam, eta, chi, pi_c, ups, phi,
                              theta, gamma0=g0, gamma2=g2, upper=upper, first_stabilizer=first,
                              formulation=formulation)
    assert got.kappa == pytest.approx(want_k, rel=RTOL, abs=1e-14)
    assert got.beta == pytest.approx(want_b, rel=RTOL, abs=1e-14)
    assert got.psi == -got.beta


@pytest.mark.parametrize("k1", [0.05, 0.15, 0.3])
def test_fem_bent_shaft_carries_no_shear(k1: float) -> None:
    """The FEM smooth beam laid on the arc: f2 = 0 and m = Upsilon*kappa, blocked upper."""
    ups, kappa = 20.0, 2e-3
    f2, m = solve_beam(BeamProblem(slope0=-ups * kappa / 2, slope1=ups * kappa / 2, support=1 - k1,
                                   support_disp=-ups * kappa * k1 * (1 - k1) / 2))
    assert f2 == pytest.approx(0.0, abs=1e-10)
    assert m == pytest.approx(ups * kappa, rel=1e-9)
