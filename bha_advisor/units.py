"""Named unit constants. SI inside; convert only at the edges."""

from __future__ import annotations

import math

M_PER_FT: float = 0.3048  # m / ft (exact)
M_PER_IN: float = 0.0254  # m / in (exact)
FT_PER_M: float = 1.0 / M_PER_FT  # ft / m
DEG_PER_RAD: float = 180.0 / math.pi  # deg / rad
RAD_PER_DEG: float = math.pi / 180.0  # rad / deg
N_PER_KN: float = 1000.0  # N / kN
STANDARD_GRAVITY_M_PER_S2: float = 9.81  # m/s^2, the value MODEL.md uses (reproduces Tables 3-5)
N_PER_TONNE_FORCE: float = 1000.0 * STANDARD_GRAVITY_M_PER_S2  # N per metric tonne-force

DLS_COURSE_30M_M: float = 30.0  # m, course length of the deg/30 m dog-leg severity
DLS_COURSE_100FT_M: float = 100.0 * M_PER_FT  # m (30.48), course length of deg/100 ft


def curvature_to_dls_deg_per_30m(curvature_per_m: float) -> float:
    """Curvature (1/m) to dog-leg severity (deg/30 m)."""
    return curvature_per_m * DEG_PER_RAD * DLS_COURSE_30M_M


def curvature_to_dls_deg_per_100ft(curvature_per_m: float) -> float:
    """Curvature (1/m) to dog-leg severity (deg/100 ft)."""
    return curvature_per_m * DEG_PER_RAD * DLS_COURSE_100FT_M


def dls_deg_per_30m_to_curvature(dls_deg_per_30m: float) -> float:
    """Dog-leg severity (deg/30 m) to curvature (1/m)."""
    return dls_deg_per_30m / (DEG_PER_RAD * DLS_COURSE_30M_M)

# WITS units (WITS.md): the kilo-decanewton and the kilopound-force.
N_PER_KDN: float = 10.0 * N_PER_KN  # N / kDN (1 kDN = 10 kN)
N_PER_LBF: float = 4.4482216152605  # N / lbf (exact, from the pound and standard gravity)
N_PER_KLB: float = 1000.0 * N_PER_LBF  # N / klbf
