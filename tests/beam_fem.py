"""An independent finite-element solution of the near-bit beam (test helper, not the product).

Euler-Bernoulli beam u'''' = q on xi in [0, 1] (dimensionless, EI = 1) with two-node Hermite
cubic elements. Hermite elements are nodally exact for point loads at nodes and uniform load
with consistent nodal forces, so the end shear and moment read off the residual K u - f are
exact to round-off. Supports, prescribed slopes, the kink (a slope jump) and prescribed
displacements are imposed with Lagrange multipliers.

By the weak form, int u'' v'' - int q v = -u'''(1) v(1) + u''(1) v'(1) + (terms at 0), so the
residual at the bit's displacement DOF is f2 = -u'''(1) and at its rotation DOF is m = u''(1).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

ELEMENTS_PER_SPAN = 2


@dataclass
class BeamProblem:
    """Loads and conditions of one beam solve (all dimensionless)."""

    q: float = 0.0  # uniform transverse load (gravity gives -sin(theta_m))
    point_loads: list[tuple[float, float]] = field(default_factory=list)  # (xi, load)
    slope0: float | None = None  # u'(0); None means u''(0) = 0 (free rotation)
    slope1: float = 0.0  # u'(1)
    support: float | None = None  # xi of the first stabilizer (u = disp there), or None
    support_disp: float = 0.0  # prescribed u at the support
    kink_drop: float = 0.0  # u' drops by this across the support (Upsilon * theta_k)


def solve_beam(p: BeamProblem) -> tuple[float, float]:
    """Return (f2, m) = (-u'''(1), u''(1)) for the problem."""
    keys = {0.0, 1.0} | {x for x, _ in p.point_loads}
    if p.support is not None:
        keys.add(p.support)
    stations = sorted(keys)
    nodes: list[float] = []
    for a, b in itertools.pairwise(stations):
        if b - a < 1e-14:
            continue
        nodes.extend(np.linspace(a, b, ELEMENTS_PER_SPAN + 1)[:-1].tolist())
    nodes.append(1.0)
    # DOFs: w per node, theta per node, plus a second theta at the kink node.
    n = len(nodes)
    w_dof = list(range(n))
    th_left = list(range(n, 2 * n))
    th_right = list(th_left)
    ndof = 2 * n
    kink_node = None
    if p.support is not None:
        kink_node = int(np.argmin([abs(x - p.support) for x in nodes]))
        th_right[kink_node] = ndof
        ndof += 1
    K = np.zeros((ndof, ndof))
    f = np.zeros(ndof)
    for e in range(n - 1):
        h = nodes[e + 1] - nodes[e]
        ke = np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                       [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]]) / h**3
        fe = p.q * h * np.array([0.5, h / 12.0, 0.5, -h / 12.0])
        dofs = [w_dof[e], th_right[e], w_dof[e + 1], th_left[e + 1]]
        K[np.ix_(dofs, dofs)] += ke
        f[dofs] += fe
    for x, load in p.point_loads:
        f[w_dof[int(np.argmin([abs(x - y) for y in nodes]))]] += load
    rows: list[np.ndarray] = []
    vals: list[float] = []

    def fix(coeffs: dict[int, float], value: float) -> None:
        r = np.zeros(ndof)
        for d, c in coeffs.items():
            r[d] += c
        rows.append(r)
        vals.append(value)

    fix({w_dof[0]: 1.0}, 0.0)
    if p.slope0 is not None:
        fix({th_left[0]: 1.0}, p.slope0)
    fix({w_dof[-1]: 1.0}, 0.0)
    fix({th_left[-1]: 1.0}, p.slope1)
    if kink_node is not None:
        fix({w_dof[kink_node]: 1.0}, p.support_disp)
        fix({th_right[kink_node]: 1.0, th_left[kink_node]: -1.0}, -p.kink_drop)
    C = np.array(rows)
    A = np.block([[K, C.T], [C, np.zeros((len(rows), len(rows)))]])
    sol = np.linalg.solve(A, np.concatenate([f, vals]))
    u = sol[:ndof]
    r = K @ u - f
    return float(r[w_dof[-1]]), float(r[th_left[-1]])


@dataclass(frozen=True)
class Geometry:
    k1: float
    k2: float
    k3: float
    k4: float
    lam: float


def housing_loads(g: Geometry, phi: float) -> list[tuple[float, float]]:
    """Loads on the shaft from the housing (docs/model.md §2): +Phi_l, -Phi, +Phi_r."""
    phil = phi * (g.k3 + g.k4 - g.lam) / g.k3
    phir = phi * (g.lam - g.k4) / g.k3
    return [(g.k4, phil), (g.lam, -phi), (g.k3 + g.k4, phir)]


def fem_coefficients(g: Geometry, upper: str, first_stabilizer: bool) -> dict[str, float]:
    """Read every Table 1 / C.1 coefficient off unit-load FEM solves."""
    support = 1.0 - g.k1 if first_stabilizer else None
    blocked = upper == "blocked"

    def run(**kw: object) -> tuple[float, float]:
        base: dict[str, object] = {"support": support, "slope0": 0.0 if blocked else None}
        base.update(kw)
        return solve_beam(BeamProblem(**base))  # type: ignore[arg-type]

    out: dict[str, float] = {}
    out["fb"], out["mb"] = run(slope1=1.0)
    out["fs"], out["ms"] = run(slope0=1.0) if blocked else (0.0, 0.0)
    out["fk"], out["mk"] = run(kink_drop=1.0) if first_stabilizer else (0.0, 0.0)
    out["fw"], out["mw"] = run(q=-1.0)
    out["fr"], out["mr"] = run(point_loads=housing_loads(g, 1.0))
    return out


def fem_stationary(
    g: Geometry, eta: float, chi: float, pi_c: float, upsilon: float, phi: float,
    sin_theta: float, upper: str, first_stabilizer: bool, formulation: str,
    gamma0: float = 0.0, gamma2: float = 0.0,
) -> tuple[float, float]:
    """Stationary (kappa, beta) from FEM beam solves plus the bit-rock laws.

    'consistent' (and no first stabilizer) uses a smooth beam on the curved hole: chord slopes
    u'(0) = -U k/2, u'(1) = U(k/2 - b) and the stabilizer displaced to the hole,
    u(1-k1) = -U k k1 (1-k1)/2, with no kink. 'thesis' uses the printed kinked beam:
    s1 = U(k/2 - b), s0 = -U k/2, slope drop U k/2 at the stabilizer, u(1-k1) = 0.
    f2 and m are affine in (kappa, beta): three solves give them exactly; then
    f2 = -Gamma2 - eta Pi_c beta and m = -Gamma0 - chi Pi_c kappa fix (kappa, beta).
    """
    blocked = upper == "blocked"
    support = 1.0 - g.k1 if first_stabilizer else None
    loads = housing_loads(g, phi)

    def response(kappa: float, beta: float) -> np.ndarray:
        if formulation == "thesis" and first_stabilizer:
            prob = BeamProblem(q=-sin_theta, point_loads=loads,
                               slope0=-upsilon * kappa / 2 if blocked else None,
                               slope1=upsilon * (kappa / 2 - beta), support=support,
                               kink_drop=upsilon * kappa / 2)
        else:
            disp = -upsilon * kappa * g.k1 * (1 - g.k1) / 2 if first_stabilizer else 0.0
            prob = BeamProblem(q=-sin_theta, point_loads=loads,
                               slope0=-upsilon * kappa / 2 if blocked else None,
                               slope1=upsilon * (kappa / 2 - beta), support=support,
                               support_disp=disp)
        return np.array(solve_beam(prob))

    r0 = response(0.0, 0.0)
    jac = np.column_stack([response(1.0, 0.0) - r0, response(0.0, 1.0) - r0])
    # unknown x = (kappa, beta): jac x + r0 = (-gamma2 - eta pi_c beta, -gamma0 - chi pi_c kappa)
    law = np.array([[0.0, -eta * pi_c], [-chi * pi_c, 0.0]])
    x = np.linalg.solve(jac - law, np.array([-gamma2, -gamma0]) - r0)
    return float(x[0]), float(x[1])
