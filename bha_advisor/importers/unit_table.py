"""The importers' unit table: a file's own unit names to SI factors, unknown names refused.

Each dimension maps lower-cased unit spellings (as LAS, WITSML, WITS and CSV headers write
them) to the factor that takes a value to SI. Nothing is guessed: a unit not in the table,
or one of another dimension (a WOB column in ``m/h``), is an error naming the file, the
field and the unit.
"""

from __future__ import annotations

from bha_advisor.errors import InvalidInputError
from bha_advisor.units import M_PER_FT, M_PER_IN, N_PER_KDN, N_PER_KLB, N_PER_KN, N_PER_LBF, RAD_PER_DEG

STANDARD_GRAVITY_EXACT_M_PER_S2 = 9.80665  # m/s^2, the CGPM value that defines kgf and lbf
N_PER_KGF = STANDARD_GRAVITY_EXACT_M_PER_S2  # N per kilogram-force (exact)
N_PER_DAN = 10.0  # N per decanewton
M_PER_US_SURVEY_FT = 1200.0 / 3937.0  # m per US survey foot (exact)
S_PER_MIN = 60.0
S_PER_H = 3600.0
RAD_PER_GON = 3.141592653589793 / 200.0  # rad per gon (grad)
PERCENT = 0.01  # fraction per %

LENGTH = "length"
ANGLE = "angle"
FORCE = "force"
SPEED = "speed"
TIME = "time"
RATIO = "ratio"

_LENGTH = {"m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
           "km": 1000.0, "cm": 0.01, "mm": 0.001,
           "ft": M_PER_FT, "f": M_PER_FT, "feet": M_PER_FT, "foot": M_PER_FT, "intl ft": M_PER_FT,
           "usft": M_PER_US_SURVEY_FT, "ft[us]": M_PER_US_SURVEY_FT, "us ft": M_PER_US_SURVEY_FT,
           "in": M_PER_IN, "inch": M_PER_IN}
_ANGLE = {"rad": 1.0, "radian": 1.0, "radians": 1.0,
          "deg": RAD_PER_DEG, "dega": RAD_PER_DEG, "degree": RAD_PER_DEG, "degrees": RAD_PER_DEG,
          "dd": RAD_PER_DEG, "°": RAD_PER_DEG, "gon": RAD_PER_GON, "grad": RAD_PER_GON}
_FORCE = {"n": 1.0, "newton": 1.0, "dan": N_PER_DAN, "kn": N_PER_KN, "kdan": N_PER_KDN,
          "kdn": N_PER_KDN, "mn": 1e6,
          "kgf": N_PER_KGF, "kkgf": 1000.0 * N_PER_KGF, "tf": 1000.0 * N_PER_KGF,
          "tonf[metric]": 1000.0 * N_PER_KGF,
          "lbf": N_PER_LBF, "klbf": N_PER_KLB, "klb": N_PER_KLB, "1000 lbf": N_PER_KLB, "kip": N_PER_KLB}
_SPEED = {"m/s": 1.0, "m/h": 1.0 / S_PER_H, "m/hr": 1.0 / S_PER_H, "m/min": 1.0 / S_PER_MIN,
          "ft/h": M_PER_FT / S_PER_H, "ft/hr": M_PER_FT / S_PER_H, "f/hr": M_PER_FT / S_PER_H,
          "f/h": M_PER_FT / S_PER_H, "ft/min": M_PER_FT / S_PER_MIN, "ft/s": M_PER_FT}
_TIME = {"s": 1.0, "sec": 1.0, "second": 1.0, "seconds": 1.0, "ms": 0.001,
         "min": S_PER_MIN, "h": S_PER_H, "hr": S_PER_H, "hour": S_PER_H, "hours": S_PER_H}
_RATIO = {"%": PERCENT, "percent": PERCENT, "pct": PERCENT, "fraction": 1.0, "unitless": 1.0}

UNITS: dict[str, dict[str, float]] = {LENGTH: _LENGTH, ANGLE: _ANGLE, FORCE: _FORCE, SPEED: _SPEED,
                                      TIME: _TIME, RATIO: _RATIO}


def normalize_unit(unit: str) -> str:
    """The table key of a unit spelling: stripped, lower-cased, inner blanks collapsed."""
    return " ".join(unit.strip().lower().split())


def factor_to_si(unit: str, dimension: str, where: str) -> float:
    """The factor taking a value in ``unit`` to SI for ``dimension``.

    Args:
        unit: The unit as the file declares it (``"kkgf"``, ``"M"``, ``"dega"``).
        dimension: One of the keys of :data:`UNITS`.
        where: File and field, for the error message (``"log.las curve 'WOB'"``).

    Raises:
        InvalidInputError: the unit is unknown, or belongs to another dimension.
    """
    key = normalize_unit(unit)
    table = UNITS[dimension]
    if key in table:
        return table[key]
    other = [d for d, t in UNITS.items() if key in t]
    if other:
        raise InvalidInputError(f"{where} unit", unit, f"a {dimension} unit ({', '.join(sorted(table))})",
                                f"'{unit}' is a {other[0]} unit")
    raise InvalidInputError(f"{where} unit", unit, f"a known {dimension} unit ({', '.join(sorted(table))})")
