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


class NumberWords(NamedTuple):
    """How a reason names one governing number: its symbol, and what a value below or above its
    field range means for the driller."""

    symbol: str
    below: str
    above: str


# The words of each governing number of Table 5 (docs/model.md §1 gives the definitions).
NUMBER_WORDS: dict[str, NumberWords] = {
    "eta": NumberWords("η", "weak gauge interaction for this bit", "strong gauge interaction for this bit"),
    "chi": NumberWords("χ", "small bit for this span", "large bit (or long gauge) for this span"),
    "gamma1": NumberWords("Γ1", "low bit threshold G1 for this span's weight",
                          "high bit threshold G1 for this span's weight"),
    "pi": NumberWords("Π", "light weight on bit for this assembly", "heavy weight on bit for this assembly"),
    "abs_phi": NumberWords("|Φ|", "small steering force for this span's weight",
                           "large steering force for this span's weight"),
    "upsilon": NumberWords("Υ", "flexible span: long bit-to-stabilizer or slim collar",
                           "stiff span: short bit-to-stabilizer or thick collar"),
    "pi_c": NumberWords("Π_c", "little cutting weight (WOB above G1) for this assembly",
                        "much cutting weight (WOB above G1) for this assembly"),
    "psi": NumberWords("Ψ", "cutting weight low against the span's stiffness",
                       "cutting weight high against the span's stiffness"),
    "k1": NumberWords("k1", "first stabilizer very close to the bit",
                      "long bit-to-first-stabilizer for this span"),
    "k2": NumberWords("k2", "lower bearing very close to the first stabilizer",
                      "long first-stabilizer-to-bearing section for this span"),
    "lam": NumberWords("Λ", "actuator close to the upper stabilizer", "actuator close to the bit"),
}
N_PER_KN = 1000.0  # N / kN: the reasons give forces in kN
DEG_PER_RAD = 180.0 / math.pi  # deg / rad: the reasons give angles in degrees


def number_text(name: str, value: float) -> str:
    """One governing number in a reason: ``Π = 0.63, field 4.5–63.5``."""
    rng = FIELD_RANGES[name]
    return f"{NUMBER_WORDS[name].symbol} = {value:.3g}, field {rng.low:g}–{rng.high:g}"


def out_of_range(values: dict[str, float]) -> list[str]:
    """Reasons, in words with the number in brackets, for each value outside its field range:
    ``light weight on bit for this assembly (Π = 0.63, field 4.5–63.5)``."""
    reasons = []
    for name, value in values.items():
        rng = FIELD_RANGES[name]
        if not rng.low <= value <= rng.high:
            words = NUMBER_WORDS[name]
            side = words.below if value < rng.low else words.above
            reasons.append(f"{side} ({number_text(name, value)})")
    return reasons


def below_g1_text(wob_n: float, g1_n: float) -> str:
    """Why the model does not apply at a WOB at or below the bit's threshold G1."""
    return (f"weight on bit {wob_n / N_PER_KN:.4g} kN at or below the bit's threshold G1 = "
            f"{g1_n / N_PER_KN:.4g} kN: the bit is not cutting, the model does not apply (Π_c taken as 0)")


def large_tilt_text(tilt_rad: float) -> str:
    """Why the small-angle model is stretched: the bit tilt."""
    return (f"bit tilt {tilt_rad * DEG_PER_RAD:.3g}° beyond the small-angle model "
            f"(|β| = {tilt_rad:.3g} rad, limit {MAX_SMALL_BETA_RAD:g})")


def buckling_text(wob_n: float, pi_c: float, limit: float) -> str:
    """Why the span buckles: the cutting weight against the Euler load."""
    return (f"weight on bit {wob_n / N_PER_KN:.4g} kN buckles the bit-to-stabilizer span "
            f"(Π_c = {pi_c:.4g} ≥ π²Υ = {limit:.4g}, Euler buckling)")


def force_beyond_text(force_n: float, force_max_n: float) -> str:
    """Why the recorded steering force is beyond the tool."""
    return (f"steering force {force_n / N_PER_KN:+.4g} kN beyond the tool's rating "
            f"±{force_max_n / N_PER_KN:.4g} kN")


def short_k1_text(k1: float) -> str:
    """Why the first stabilizer and the bit act as one tool."""
    return (f"first stabilizer too close to the bit: the two act as one tool "
            f"(k1 = {k1:.3g}, minimum {MIN_K1:g})")
