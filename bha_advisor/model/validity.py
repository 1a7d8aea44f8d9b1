"""Validity limits of the stationary model (docs/model.md §6), reported as flags, never raised."""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

MAX_SMALL_BETA_RAD = 0.05  # rad: beta is meant to be << 1 (docs/model.md §6)
MIN_K1 = 0.02  # below this the first stabilizer and the bit act as one tool (docs/model.md §6)
EULER_BUCKLING_FACTOR = math.pi**2  # Pi_c >= pi^2 Upsilon <=> W_c >= pi^2 EI / ell^2


class ValidityFlag(enum.IntFlag):
    """Bits of the validity mask carried by every prediction and advisory."""

    NONE = 0
    WOB_AT_OR_BELOW_G1 = 1  # W <= G1: not in regime II, the model does not apply
    LARGE_BIT_ANGLE = 2  # |beta| > MAX_SMALL_BETA_RAD
    SHORT_BIT_TO_STABILIZER = 4  # k1 < MIN_K1
    BUCKLING = 8  # Pi_c >= pi^2 Upsilon
    OUT_OF_FIELD_RANGE = 16  # a governing number outside Table 5's field ranges
    FORCE_BEYOND_LIMIT = 32  # |F| > actuator limit
    TARGET_UNREACHABLE = 64  # steering target outside the achievable DLS range


class FieldRange(NamedTuple):
    """An inclusive field range of one governing number (Table 5, all hole sizes)."""

    low: float
    high: float


# Table 5 of the thesis, union over the 6 1/4, 8 1/2 and 12 1/4 in hole sizes. The chi range
# printed there is wrong: (71) gives about 1e-5 to 1.6 (docs/model.md §6).
FIELD_RANGES: dict[str, FieldRange] = {
    "eta": FieldRange(1.0, 100.0),
    "chi": FieldRange(1e-5, 1.6),
    "gamma1": FieldRange(0.2, 4.3),
    "pi": FieldRange(4.5, 63.5),
    "abs_phi": FieldRange(0.0, 3.0),
    "upsilon": FieldRange(3.0, 470.0),
    "pi_c": FieldRange(0.4, 63.0),
    "psi": FieldRange(0.004, 22.5),
    "k1": FieldRange(0.0, 0.4),
    "k2": FieldRange(0.0, 0.3),
    "lam": FieldRange(0.3, 0.5),
}


def out_of_range(values: dict[str, float]) -> list[str]:
    """Reasons (``name=value outside [lo, hi]``) for each value outside its field range."""
    reasons = []
    for name, value in values.items():
        rng = FIELD_RANGES[name]
        if not rng.low <= value <= rng.high:
            reasons.append(f"{name}={value:.4g} outside field range [{rng.low:g}, {rng.high:g}]")
    return reasons
