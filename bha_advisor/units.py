"""The project's unit constants and conversions: SI inside, converted only at the edges with these."""

from __future__ import annotations

import math
from dataclasses import dataclass

M_PER_FT: float = 0.3048  # m / ft (exact)
M_PER_IN: float = 0.0254  # m / in (exact)
FT_PER_M: float = 1.0 / M_PER_FT  # ft / m
DEG_PER_RAD: float = 180.0 / math.pi  # deg / rad
RAD_PER_DEG: float = math.pi / 180.0  # rad / deg
N_PER_KN: float = 1000.0  # N / kN
NS_PER_S: int = 1_000_000_000  # ns / s, of message stamps and bag log times
STANDARD_GRAVITY_M_PER_S2: float = 9.81  # m/s^2, the value docs/model.md uses (reproduces Tables 3-5)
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


# --- Unit systems of the command-line outputs and reports (--units si|field) ---
DEG_PER_100FT_PER_DEG_PER_30M: float = DLS_COURSE_100FT_M / DLS_COURSE_30M_M  # same curvature
UNIT_SYSTEMS = ("si", "field")


@dataclass(frozen=True)
class UnitSystem:
    """How a report or a command prints depth, force and dog-leg rates (SI inside)."""

    name: str
    depth: str  # unit label of depths and positions
    depth_per_m: float
    force: str  # unit label of the weight on bit
    force_per_n: float
    steer_force: str  # unit label of the RSS actuator force
    steer_force_per_n: float
    rate: str  # unit label of build, turn and dog-leg rates
    rate_per_deg_per_30m: float


def unit_system(name: str) -> UnitSystem:
    """``si`` (m, kN, deg/30 m) or ``field`` (ft, klbf, deg/100 ft).

    Raises:
        ValueError: another name.
    """
    if name == "si":
        return UnitSystem("si", "m", 1.0, "kN", 1.0 / N_PER_KN, "kN", 1.0 / N_PER_KN, "deg/30 m", 1.0)
    if name == "field":
        return UnitSystem("field", "ft", FT_PER_M, "klbf", 1.0 / N_PER_KLB, "klbf", 1.0 / N_PER_KLB,
                          "deg/100 ft", DEG_PER_100FT_PER_DEG_PER_30M)
    raise ValueError(f"units {name!r}: expected one of {', '.join(UNIT_SYSTEMS)}")


# --- Units of the command-line inputs: an option per unit (``--wob-kn`` or ``--wob-klbf``) ---
# option suffix -> factor to SI (N) for forces, to deg/30 m for dog-leg rates.
FORCE_INPUT_UNITS: dict[str, float] = {"kn": N_PER_KN, "klbf": N_PER_KLB}
RATE_INPUT_UNITS: dict[str, float] = {"deg-per-30m": 1.0,
                                     "deg-per-100ft": 1.0 / DEG_PER_100FT_PER_DEG_PER_30M}
FIELD_INPUT_SUFFIXES = frozenset({"klbf", "deg-per-100ft"})  # an input in these: print in field units


def force_to_n(value: float, suffix: str) -> float:
    """A force given in the unit ``suffix`` of :data:`FORCE_INPUT_UNITS`, in N."""
    return value * FORCE_INPUT_UNITS[suffix]


def rate_to_deg_per_30m(value: float, suffix: str) -> float:
    """A dog-leg rate given in the unit ``suffix`` of :data:`RATE_INPUT_UNITS`, in deg/30 m."""
    return value * RATE_INPUT_UNITS[suffix]


def curvature_in(curvature_per_m: float, units: UnitSystem) -> float:
    """Curvature (1/m) as a dog-leg rate in the unit system's rate unit."""
    return curvature_to_dls_deg_per_30m(curvature_per_m) * units.rate_per_deg_per_30m


def degrees(angle_rad: float) -> float:
    """An angle in rad, in degrees."""
    return angle_rad * DEG_PER_RAD
INPUT_UNIT_LABELS: dict[str, str] = {"kn": "kN", "klbf": "klbf", "deg-per-30m": "deg/30 m",
                                     "deg-per-100ft": "deg/100 ft"}
