"""The thesis's closed forms come out of the general solve (docs/model.md §3-§4).

Tolerances: exact identities are checked to rtol 1e-10 (float64 round-off of rational
functions); limits are evaluated at a small/large parameter value and checked to a tolerance
of the order of the neglected term, stated at each test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bha_advisor.model import solve_dimensionless

EXACT = 1e-10


def grid(**axes: list[float]) -> dict[str, np.ndarray]:
    """A dense grid over named axes, as broadcastable flat arrays."""
    names = list(axes)
    mesh = np.meshgrid(*[np.asarray(axes[n], dtype=float) for n in names], indexing="ij")
    return {n: m.ravel() for n, m in zip(names, mesh, strict=False)}


def rss_geometry(k1: np.ndarray, k2: np.ndarray | float) -> tuple:
    """RSS geometry of thesis eqs 73-75: k4 = k2, Lambda = k2 + k3/2."""
    k3 = 1.0 - k1 - 2.0 * k2
    return k1, k2 + 0.0 * k1, k3, k2 + 0.0 * k1, k2 + k3 / 2.0


def solve(k1, k2, eta, chi, pi_c, ups, phi, theta, upper="blocked", formulation="thesis"):
    return solve_dimensionless(*rss_geometry(k1, k2), eta, chi, pi_c, ups, phi, theta,
                               upper=upper, formulation=formulation)


G = grid(k1=[0.03, 0.1, 0.15, 0.26, 0.34, 0.4], eta=[1.0, 10.0, 75.0], chi=[1e-3, 0.04, 1.5],
         pi_c=[0.5, 6.0, 40.0], ups=[5.0, 14.05, 200.0], theta=[math.pi / 8, math.pi / 3, math.pi / 2])
K1, ETA, CHI, PIC, UPS, TH = G["k1"], G["eta"], G["chi"], G["pi_c"], G["ups"], G["theta"]
PSI = PIC / UPS
S = np.sin(TH)
DEN_B = 2 * ETA * PSI**2 * CHI * K1**2 + 3 * PSI * (ETA * K1 + 2 * CHI * (K1 + 1)) + 6
DEN_F = ETA * PSI**2 * CHI * (4 - K1) * K1**2 + 3 * PSI * (ETA * (2 - K1) * K1 + 2 * CHI * (K1 + 2)) + 18


# --- Section 2, no RSS force: (76)-(79) -------------------------------------------------------

def test_eq76_77_curvature_without_rss() -> None:
    kb = -(ETA * PSI * (1 - 3 * K1) * K1**2 + 6 * (K1**3 + 3 * K1**2 + 3 * K1 - 1)) * S / (12 * UPS * DEN_B)
    kf = -(ETA * PSI * (K1**2 - 3 * K1 + 1) * K1**2 + 6 * (K1**2 + 3 * K1 - 1)) * S / (4 * UPS * DEN_F)
    np.testing.assert_allclose(solve(K1, 0.1, ETA, CHI, PIC, UPS, 0.0, TH).kappa, kb, rtol=EXACT)
    np.testing.assert_allclose(solve(K1, 0.1, ETA, CHI, PIC, UPS, 0.0, TH, "free").kappa, kf, rtol=EXACT)


def test_eq78_79_bit_tilt_without_rss() -> None:
    pb = (CHI * PSI * K1 * (2 * K1**2 + 3 * K1 - 1) + (3 * K1**2 + 3 * K1 - 1)) * S / (4 * UPS * DEN_B)
    pf = -(CHI * PSI * K1 * (K1**3 - K1**2 - 9 * K1 + 3) + 3 * (K1**3 - K1**2 - 3 * K1 + 1)) * S / (
        4 * UPS * DEN_F)
    np.testing.assert_allclose(solve(K1, 0.1, ETA, CHI, PIC, UPS, 0.0, TH).psi, pb, rtol=EXACT)
    np.testing.assert_allclose(solve(K1, 0.1, ETA, CHI, PIC, UPS, 0.0, TH, "free").psi, pf, rtol=EXACT)


# --- Boundaries (80)-(83) ----------------------------------------------------------------------

def _always_drops(k1: float, upper: str) -> bool:
    """kappa < 0 for every eta*Psi in a wide sweep (gravity only)."""
    ups, eta = 20.0, 50.0
    return all(float(solve(k1, 0.1, eta, 0.3, ep / eta * ups, ups, 0.0, 0.7, upper).kappa) < 0.0
               for ep in np.geomspace(1e-3, 1e5, 41))


def test_eq80_81_blocked_hold_boundary() -> None:
    """(80) is the hold line; inside the window (81) it has no positive eta*Psi: always drops."""
    lo, hi = 2 ** (1 / 3) - 1, 1 / 3  # (81): ~[0.260, 0.333]
    assert lo == pytest.approx(0.260, abs=5e-4) and hi == pytest.approx(0.333, abs=5e-4)
    for k1 in np.linspace(0.05, 0.45, 41):
        eta_psi = 6 * (k1**3 + 3 * k1**2 + 3 * k1 - 1) / (k1**2 * (3 * k1 - 1))  # (80)
        inside = lo < k1 < hi
        assert (eta_psi < 0) == inside, k1
        if inside:
            assert _always_drops(k1, "blocked"), k1
            continue
        eta, ups = 50.0, 20.0
        pi_c = eta_psi / eta * ups
        for chi in (1e-3, 0.5, 20.0):  # the hold line does not depend on chi
            sol = solve(k1, 0.1, eta, chi, pi_c, ups, 0.0, 0.7)
            off = solve(k1, 0.1, eta, chi, 1.5 * pi_c, ups, 0.0, 0.7)
            assert abs(sol.kappa) < 1e-10 * abs(off.kappa), (k1, chi)


def test_eq82_83_free_hold_boundary() -> None:
    lo, hi = (math.sqrt(13) - 3) / 2, (3 - math.sqrt(5)) / 2  # (83), erratum: 0.303
    assert lo == pytest.approx(0.303, abs=5e-4) and hi == pytest.approx(0.382, abs=5e-4)
    for k1 in np.linspace(0.05, 0.45, 41):
        eta_psi = -6 * (k1**2 + 3 * k1 - 1) / (k1**2 * (k1**2 - 3 * k1 + 1))  # (82)
        inside = lo < k1 < hi
        assert (eta_psi < 0) == inside, k1
        if inside:
            assert _always_drops(k1, "free"), k1
            continue
        eta, ups = 50.0, 20.0
        sol = solve(k1, 0.1, eta, 0.3, eta_psi / eta * ups, ups, 0.0, 0.7, "free")
        off = solve(k1, 0.1, eta, 0.3, 1.5 * eta_psi / eta * ups, ups, 0.0, 0.7, "free")
        assert abs(sol.kappa) < 1e-10 * abs(off.kappa), k1


# --- Limits (86)-(89): k1 -> 0 -----------------------------------------------------------------

def test_eq86_89_short_bit_stabilizer_limits() -> None:
    """At k1 = 1e-9: neglected terms O(eta Psi k1) <= 5e-7 relative, tolerance 1e-6."""
    k1 = 1e-9
    g = grid(eta=[1.0, 75.0], chi=[1e-3, 1.0], pi_c=[0.5, 30.0], ups=[5.0, 200.0], theta=[0.3, 1.5])
    psi, s = g["pi_c"] / g["ups"], np.sin(g["theta"])
    kb = solve(k1, 0.1, g["eta"], g["chi"], g["pi_c"], g["ups"], 0.0, g["theta"])
    kf = solve(k1, 0.1, g["eta"], g["chi"], g["pi_c"], g["ups"], 0.0, g["theta"], "free")
    np.testing.assert_allclose(kb.kappa, s / (12 * g["ups"] * (g["chi"] * psi + 1)), rtol=1e-6)  # (86)
    np.testing.assert_allclose(kb.beta, s / (24 * g["ups"] * (g["chi"] * psi + 1)), rtol=1e-6)  # (87)
    np.testing.assert_allclose(kf.kappa, s / (4 * g["ups"] * (2 * g["chi"] * psi + 3)), rtol=1e-6)  # (88)
    np.testing.assert_allclose(kf.beta, s / (8 * g["ups"] * (2 * g["chi"] * psi + 3)), rtol=1e-6)  # (89)
    # (90), corrected: kappa/beta = 2 (not beta/kappa).
    np.testing.assert_allclose(kb.kappa / kb.beta, 2.0, rtol=1e-6)
    np.testing.assert_allclose(kf.kappa / kf.beta, 2.0, rtol=1e-6)


# --- Limits (91)-(94): Pi_c -> infinity and Pi_c -> 0 ------------------------------------------

def test_eq91_large_wob_curvature_vanishes() -> None:
    """kappa -> 0 like 1/Pi_c: kappa*Pi_c converges to a finite limit."""
    for upper in ("blocked", "free"):
        k = [float(solve(0.15, 0.1, 75.0, 0.04, p, 14.0, 0.0, 0.4, upper).kappa) for p in (1e6, 1e8, 1e10)]
        assert abs(k[2]) < 1e-3 * abs(k[0])
        assert k[2] * 1e10 == pytest.approx(k[1] * 1e8, rel=1e-4)


def test_eq92_94_zero_cutting_limits() -> None:
    """Pi_c = 1e-12: the neglected terms are O(Pi_c), tolerance 1e-9."""
    s = np.sin(TH)
    kb = solve(K1, 0.1, ETA, CHI, 1e-12, UPS, 0.0, TH).kappa
    kf = solve(K1, 0.1, ETA, CHI, 1e-12, UPS, 0.0, TH, "free").kappa
    np.testing.assert_allclose(kb, -(K1**3 + 3 * K1**2 + 3 * K1 - 1) * s / (12 * UPS), rtol=1e-9)  # (92)
    np.testing.assert_allclose(kf, -(K1**2 + 3 * K1 - 1) * s / (12 * UPS), rtol=1e-9)  # (93)
    for upper in ("blocked", "free"):  # (94): both limits give sin/(12 U); O(k1) at k1 = 1e-7
        k = solve(1e-7, 0.1, 75.0, 0.04, 1e-12, 14.0, 0.0, 0.5, upper).kappa
        assert k == pytest.approx(math.sin(0.5) / (12 * 14.0), rel=1e-5)


# --- Special values (95)-(100) -----------------------------------------------------------------

def test_eq97_99_blocked_wob_independent_k1() -> None:
    k1 = (math.sqrt(21) - 3) / 6  # (97), the root of (95) in [0, 1]
    assert 3 * k1**3 + 12 * k1**2 + 8 * k1 - 3 == pytest.approx(0.0, abs=1e-14)
    assert k1 == pytest.approx(0.264, abs=5e-4)
    ups, s = 14.0, math.sin(0.6)
    want = -(2 * math.sqrt(21) - 9) * s / (108 * ups)  # (99), exact in the chi -> 0 limit
    assert want * ups / s == pytest.approx(-0.0015, abs=5e-5)
    for eta in (1.0, 30.0, 100.0):
        for pi_c in (0.5, 10.0, 50.0):  # independent of the WOB when chi -> 0
            k = solve(k1, 0.1, eta, 1e-12, pi_c, ups, 0.0, 0.6).kappa
            assert k == pytest.approx(want, rel=1e-9)


def test_eq98_100_free_wob_independent_k1() -> None:
    a = math.atan(3 * math.sqrt(111)) / 3
    k1 = 1 / 3 + math.sqrt(10 / 3) * math.sin(a) - math.sqrt(10) / 3 * math.cos(a)  # (98)
    assert -(k1**3) + k1**2 + 3 * k1 - 1 == pytest.approx(0.0, abs=1e-13)  # root of (96)
    ups, s = 14.0, math.sin(0.6)
    want = -(k1**2 + 3 * k1 - 1) * s / (12 * ups)  # (93) at this k1
    assert want * ups / s == pytest.approx(-0.0025, abs=5e-5)  # (100), printed to 2 s.f.
    for eta in (1.0, 30.0, 100.0):
        for pi_c in (0.5, 10.0, 50.0):
            k = solve(k1, 0.1, eta, 1e-12, pi_c, ups, 0.0, 0.6, "free").kappa
            assert k == pytest.approx(want, rel=1e-9)


# --- Limits (101)-(105): stiffness -------------------------------------------------------------

def test_eq101_stiff_assembly_curvature_vanishes() -> None:
    for upper in ("blocked", "free"):
        k = [abs(float(solve(0.15, 0.1, 75.0, 0.04, 6.0, u, 0.0, 0.4, upper).kappa)) for u in (1e2, 1e5, 1e8)]
        assert k[2] < 1e-5 * k[0] and k[1] > k[2]


def test_eq102_103_flexible_assembly_limits() -> None:
    """Upsilon = 1e-17 at fixed Pi_c: neglected terms O(Upsilon/(k1^2 chi Pi_c)) < 1e-9."""
    g = grid(k1=[0.05, 0.15, 0.3, 0.4], eta=[1.0, 75.0], chi=[1e-3, 1.0], pi_c=[0.5, 30.0], theta=[0.3, 1.5])
    k1, s = g["k1"], np.sin(g["theta"])
    kb = solve(k1, 0.1, g["eta"], g["chi"], g["pi_c"], 1e-17, 0.0, g["theta"]).kappa
    kf = solve(k1, 0.1, g["eta"], g["chi"], g["pi_c"], 1e-17, 0.0, g["theta"], "free").kappa
    np.testing.assert_allclose(kb, (3 * k1 - 1) * s / (24 * g["pi_c"] * g["chi"]), rtol=1e-8)  # (102)
    np.testing.assert_allclose(kf, (k1**2 - 3 * k1 + 1) * s / (4 * g["pi_c"] * g["chi"] * (k1 - 4)),
                               rtol=1e-8)  # (103)


def test_eq104_105_corrected_order_of_limits() -> None:
    """Upsilon -> 0 first, then k1 -> 0: -sin/(24 Pi_c chi) and -sin/(16 Pi_c chi) (corrected).

    Upsilon = 1e-16 and k1 = 1e-4: neglected terms O(3 k1) = 3e-4 relative, tolerance 1e-3.
    """
    pi_c, chi, s = 6.0, 0.04, math.sin(0.5)
    kb = solve(1e-4, 0.1, 75.0, chi, pi_c, 1e-16, 0.0, 0.5).kappa
    kf = solve(1e-4, 0.1, 75.0, chi, pi_c, 1e-16, 0.0, 0.5, "free").kappa
    assert kb == pytest.approx(-s / (24 * pi_c * chi), rel=1e-3)
    assert kf == pytest.approx(-s / (16 * pi_c * chi), rel=1e-3)


# --- Limits (110)-(114): steering resistances --------------------------------------------------

def test_eq110_113_lateral_resistance_limits() -> None:
    g = grid(k1=[0.05, 0.15, 0.3], chi=[1e-3, 1.0], pi_c=[0.5, 30.0], ups=[5.0, 200.0], theta=[0.4])
    k1, chi, ups, s = g["k1"], g["chi"], g["ups"], np.sin(g["theta"])
    psi = g["pi_c"] / ups
    big = solve(k1, 0.1, 1e16, chi, g["pi_c"], ups, 0.0, g["theta"])  # O(U fb/(eta Pi_c)) < 1e-10
    bigf = solve(k1, 0.1, 1e16, chi, g["pi_c"], ups, 0.0, g["theta"], "free")
    np.testing.assert_allclose(big.kappa, -k1 * (1 - 3 * k1) * s / (12 * ups * (2 * chi * psi * k1 + 3)),
                               rtol=1e-8)  # (110)
    np.testing.assert_allclose(
        bigf.kappa, -k1 * (k1**2 - 3 * k1 + 1) * s / (4 * ups * (chi * psi * (4 - k1) * k1 + 3 * (2 - k1))),
        rtol=1e-8)  # (111)
    zero = solve(k1, 0.1, 0.0, chi, g["pi_c"], ups, 0.0, g["theta"])
    zerof = solve(k1, 0.1, 0.0, chi, g["pi_c"], ups, 0.0, g["theta"], "free")
    np.testing.assert_allclose(zero.kappa, -(k1**3 + 3 * k1**2 + 3 * k1 - 1) * s / (
        12 * ups * (chi * psi * (k1 + 1) + 1)), rtol=EXACT)  # (112)
    np.testing.assert_allclose(zerof.kappa, -(k1**2 + 3 * k1 - 1) * s / (
        4 * ups * (chi * psi * (k1 + 2) + 3)), rtol=EXACT)  # (113)


def test_eq114_angular_resistance_limit() -> None:
    for upper in ("blocked", "free"):
        k = [abs(float(solve(0.15, 0.1, 75.0, c, 6.0, 14.0, 0.0, 0.4, upper).kappa)) for c in (1.0, 1e4, 1e8)]
        assert k[2] < 1e-6 * k[0]


# --- With RSS: corrected (115)-(118), G.1-G.4, (119)-(122), (125)/(126), G.7/G.8 ----------------

GR = grid(k1=[0.03, 0.1, 0.15, 0.3], k2=[0.0, 0.05, 0.15, 0.3], eta=[1.0, 75.0], chi=[1e-3, 0.04, 1.0],
          pi_c=[0.5, 6.0, 40.0], ups=[5.0, 14.05, 200.0], phi=[-3.0, 0.5, 2.0], theta=[0.0, math.pi / 8, 1.2])
MASK = GR["k1"] + 2 * GR["k2"] < 1.0
R = {k: v[MASK] for k, v in GR.items()}
R_PSI = R["pi_c"] / R["ups"]


def _rss(upper: str):
    return solve(R["k1"], R["k2"], R["eta"], R["chi"], R["pi_c"], R["ups"], R["phi"], R["theta"], upper)


def test_eq115_118_corrected_blocked() -> None:
    k1, k2, eta, chi, ups, phi, psi = R["k1"], R["k2"], R["eta"], R["chi"], R["ups"], R["phi"], R_PSI
    s = np.sin(R["theta"])
    den = 2 * eta * psi**2 * chi * k1**2 + 3 * psi * (eta * k1 + 2 * chi * (k1 + 1)) + 6
    c_phi_k = 3 * (1 - k1 - 2 * k2) ** 2 * (6 - eta * psi * k1**2)  # corrected (116)
    c_w_k = -2 * (eta * psi * (1 - 3 * k1) * k1**2 + 6 * (k1**3 + 3 * k1**2 + 3 * k1 - 1))
    c_phi_b = 3 * (1 - k1 - 2 * k2) ** 2 * (chi * psi * k1 + 1)  # corrected (118)
    c_w_b = -2 * (chi * psi * (2 * k1**2 + 3 * k1 - 1) * k1 + 3 * k1**2 + 3 * k1 - 1)
    sol = _rss("blocked")
    scale = np.abs(sol.kappa).max()
    np.testing.assert_allclose(sol.kappa, (c_phi_k * phi + c_w_k * s) / (24 * den * ups), rtol=EXACT,
                               atol=EXACT * scale)
    np.testing.assert_allclose(sol.beta, (c_phi_b * phi + c_w_b * s) / (8 * den * ups), rtol=EXACT,
                               atol=EXACT * np.abs(sol.beta).max())


def test_eq_g1_g4_free() -> None:
    k1, k2, eta, chi, ups, phi, psi = R["k1"], R["k2"], R["eta"], R["chi"], R["ups"], R["phi"], R_PSI
    s = np.sin(R["theta"])
    den = 8 * (eta * psi**2 * chi * (4 - k1) * k1**2
               + 3 * psi * (eta * (2 - k1) * k1 + 2 * chi * (k1 + 2)) + 18)
    c_phi_k = 3 * (1 - k1 - 2 * k2) ** 2 * (6 - eta * psi * k1**2)  # (G.2)
    c_w_k = -2 * (eta * psi * (k1**2 - 3 * k1 + 1) * k1**2 + 6 * (k1**2 + 3 * k1 - 1))
    c_phi_b = 9 * (1 - k1 - 2 * k2) ** 2 * (chi * psi * k1 + 1)  # (G.4)
    c_w_b = 2 * (chi * psi * k1 * (k1**3 - k1**2 - 9 * k1 + 3) + 3 * (k1**3 - k1**2 - 3 * k1 + 1))
    sol = _rss("free")
    np.testing.assert_allclose(sol.kappa, (c_phi_k * phi + c_w_k * s) / (den * ups), rtol=EXACT,
                               atol=EXACT * np.abs(sol.kappa).max())
    np.testing.assert_allclose(sol.beta, (c_phi_b * phi + c_w_b * s) / (den * ups), rtol=EXACT,
                               atol=EXACT * np.abs(sol.beta).max())


def test_eq119_121_force_boundary_is_eta_psi_6_over_k1_squared() -> None:
    """At eta Psi = 6/k1^2 the curvature does not depend on Phi (corrected (119) = (121))."""
    for upper in ("blocked", "free"):
        for k1, k2 in ((0.1, 0.05), (0.2, 0.25), (0.3, 0.1)):
            eta, ups = 40.0, 20.0
            pi_c = 6 / k1**2 / eta * ups
            a = solve(k1, k2, eta, 0.3, pi_c, ups, -2.0, 0.5, upper).kappa
            b = solve(k1, k2, eta, 0.3, pi_c, ups, 2.5, 0.5, upper).kappa
            assert a == pytest.approx(b, rel=1e-9)


def test_eq120_122_gravity_boundary() -> None:
    """Where (120)/(122) give eta Psi > 0, gravity alone gives zero curvature (Phi = 0)."""
    cases = (("blocked", lambda k1: 6 * (k1**3 + 3 * k1**2 + 3 * k1 - 1) / (k1**2 * (3 * k1 - 1)), 0.15),
             ("free", lambda k1: -6 * (k1**2 + 3 * k1 - 1) / (k1**2 * (k1**2 - 3 * k1 + 1)), 0.2))
    for upper, boundary, k1 in cases:
        eta, ups = 30.0, 10.0
        k = solve(k1, 0.1, eta, 0.5, boundary(k1) / eta * ups, ups, 0.0, 0.8, upper).kappa
        ref = solve(k1, 0.1, eta, 0.5, 2 * boundary(k1) / eta * ups, ups, 0.0, 0.8, upper).kappa
        assert abs(k) < 1e-10 * abs(ref)


def test_eq125_126_g7_g8_corrected_short_k1_limits() -> None:
    """k1 = 1e-9 (neglected O(eta Psi k1) < 5e-7), with 3(1-2 k2)^2 Phi for the printed term."""
    g = grid(k2=[0.0, 0.1, 0.3], chi=[1e-3, 1.0], pi_c=[0.5, 30.0], ups=[5.0, 200.0], phi=[-2.0, 1.0],
             theta=[0.3, 1.5])
    k2, chi, ups, phi, s = g["k2"], g["chi"], g["ups"], g["phi"], np.sin(g["theta"])
    psi = g["pi_c"] / ups
    num = 3 * (1 - 2 * k2) ** 2 * phi + 2 * s
    b = solve(1e-9, k2, 75.0, chi, g["pi_c"], ups, phi, g["theta"])
    f = solve(1e-9, k2, 75.0, chi, g["pi_c"], ups, phi, g["theta"], "free")
    scale = np.abs(num / (24 * ups)).max()
    np.testing.assert_allclose(b.kappa, num / (24 * ups * (chi * psi + 1)), rtol=1e-6, atol=1e-7 * scale)
    np.testing.assert_allclose(b.beta, num / (48 * ups * (chi * psi + 1)), rtol=1e-6, atol=1e-7 * scale)
    np.testing.assert_allclose(f.kappa, num / (8 * ups * (2 * chi * psi + 3)), rtol=1e-6, atol=1e-7 * scale)
    np.testing.assert_allclose(f.beta, num / (16 * ups * (2 * chi * psi + 3)), rtol=1e-6, atol=1e-7 * scale)


# --- Consistent formulation, docs/model.md §4 -------------------------------------------------------

def test_consistent_blocked_closed_form() -> None:
    ep = ETA * PSI
    kappa = S * (3 * ep * K1**3 - ep * K1**2 - 6 * K1**3 - 18 * K1**2 - 18 * K1 + 6) / (
        24 * UPS * (CHI * PSI + 1) * (ep * K1**2 + 3 * K1 + 3))
    beta = -K1 * S * (2 * K1**2 + 3 * K1 - 1) / (8 * UPS * (ep * K1**2 + 3 * K1 + 3))
    sol = solve(K1, 0.1, ETA, CHI, PIC, UPS, 0.0, TH, formulation="consistent")
    np.testing.assert_allclose(sol.kappa, kappa, rtol=EXACT)
    np.testing.assert_allclose(sol.beta, beta, rtol=EXACT)


def test_formulations_share_tendency_boundaries() -> None:
    """docs/model.md §3: the sign boundaries are the same in both formulations."""
    cons = solve(K1, 0.1, ETA, CHI, PIC, UPS, 0.0, TH, formulation="consistent").kappa
    thes = solve(K1, 0.1, ETA, CHI, PIC, UPS, 0.0, TH, formulation="thesis").kappa
    np.testing.assert_array_equal(np.sign(cons), np.sign(thes))
