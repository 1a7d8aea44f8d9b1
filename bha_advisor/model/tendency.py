"""The drilling-tendency map of thesis §3.1: the region I-IV over (k1, eta Psi) for one assembly.

The region is the sign pair of d(kappa)/d(Phi) and d(kappa)/d(sin theta_m), computed with the
model's own formulation and upper-stabilizer condition by
:func:`~bha_advisor.model.stationary.solve_dimensionless` and classified by
:func:`~bha_advisor.model.dimensional.region_of`. Along the k1 axis the bit-to-first-stabilizer
span changes while k2, k4 and the actuator keep their proportions of the rest of the assembly;
along the eta Psi axis the steering number Pi_c = eta Psi Upsilon / eta changes. At the
model's own k1 the map is the model: :func:`region_at` of :func:`operating_point` is the
``region`` of :meth:`~bha_advisor.model.dimensional.StationaryModel.predict`.

Pure numpy; the pictures of the map are drawn by the views.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from bha_advisor.model.dimensional import StationaryModel, region_of
from bha_advisor.model.stationary import solve_dimensionless

K1_RANGE = (0.0, 0.4)  # the k1 axis (Table 5 range)
LOG_ETA_PSI_RANGE = (-1.0, 3.0)  # the log10(eta Psi) axis: 0.1 to 1000
GRID_SIZE = 160  # cells per side of the map
UNIT_FORCE_PHI = 1.0  # Phi of the force-only solution (its kappa has the sign of C_Phi,kappa)
GRAVITY_ONLY_THETA_RAD = math.pi / 2  # theta_m of the gravity-only solution (sin = 1: C_w,kappa)

REGION_NAMES = (
    "boundary",
    "I: C_Phi>0, C_w>0",
    "II: C_Phi>0, C_w<0",
    "III: C_Phi<0, C_w<0",
    "IV: C_Phi<0, C_w>0",
)  # index = region (0 on a boundary)


def region_at(model: StationaryModel, k1: npt.ArrayLike, eta_psi: npt.ArrayLike) -> npt.NDArray[np.int_]:
    """The region (0-4) of the model's assembly moved to ``k1`` at ``eta_psi`` (arrays broadcast).

    Raises:
        InvalidInputError: the stationary system has no solution there (from the solver).
    """
    k1_a = np.asarray(k1, dtype=np.float64)
    pi_c = np.asarray(eta_psi, dtype=np.float64) / model.eta * model.upsilon
    rest = 1.0 - model.k1
    k2 = model.k2 / rest * (1.0 - k1_a)
    k4 = model.k4 / rest * (1.0 - k1_a)
    k3 = 1.0 - k1_a - k2 - k4
    lam = k4 + (model.lam - model.k4) / model.k3 * k3
    first = model.assembly.first_stabilizer

    def kappa(phi: float, theta_rad: float) -> np.ndarray:
        sol = solve_dimensionless(
            k1_a, k2, k3, k4, lam, model.eta, model.chi, pi_c, model.upsilon, phi, theta_rad,
            upper=model.upper, formulation=model.formulation, first_stabilizer=first,
        )  # fmt: skip
        return np.asarray(sol.kappa, dtype=np.float64)

    by_phi = kappa(UNIT_FORCE_PHI, 0.0)  # the force term alone: the sign of C_Phi,kappa
    by_sin = kappa(0.0, GRAVITY_ONLY_THETA_RAD)  # the gravity term alone: the sign of C_w,kappa
    return np.asarray(region_of(by_phi, by_sin))


@dataclass(frozen=True)
class TendencyGrid:
    """The regions on a grid: ``region[row, col]`` at (``k1[col]``, ``eta_psi[row]``), rows from the
    top (largest eta Psi first), as an image is stored."""

    k1: np.ndarray  # (W,) column centres
    eta_psi: np.ndarray  # (H,) row centres, decreasing
    region: npt.NDArray[np.int_]  # (H, W), 0-4


def tendency_grid(model: StationaryModel, size: int = GRID_SIZE) -> TendencyGrid:
    """The regions on ``size`` x ``size`` cells over :data:`K1_RANGE` and :data:`LOG_ETA_PSI_RANGE`.

    The first k1 column is one step above K1_RANGE[0] (k1 = 0 has no first span).
    """
    k1 = np.linspace(*K1_RANGE, size + 1)[1:]
    eta_psi = 10.0 ** np.linspace(LOG_ETA_PSI_RANGE[1], LOG_ETA_PSI_RANGE[0], size)
    return TendencyGrid(k1, eta_psi, region_at(model, k1[None, :], eta_psi[:, None]))


def tendency_regions(model: StationaryModel) -> npt.NDArray[np.int_]:
    """The regions (0-4) of :func:`tendency_grid` at its default size."""
    return tendency_grid(model).region


def operating_point(model: StationaryModel, pi_c: float) -> tuple[float, float]:
    """The operating point (k1, eta Psi) of the model at a steering number Pi_c."""
    return model.k1, model.eta * pi_c / model.upsilon
