"""The accepted ranges of the advisor's inputs, and the one-line reason a value is outside them.

One home for these rules: the advisor rejects a sample whose :func:`wob_problem`,
:func:`steering_problem` or :func:`survey_problem` is not empty (the last good value stays in
use), and the WITS bridge
drops such a value at the edge, by the same reason, before it is ever published.

Every function takes SI values (N, m, rad) and returns ``""`` for a good value, else the
reason, naming the field and the value.

A depth beyond :data:`MAX_MD_M` is an *implausible depth* (said in the reason). The advisor
also rejects a depth further ahead of its reference than the bit can drill in the time since
(:func:`max_drilled_m`: :data:`MAX_PLAUSIBLE_ROP_M_PER_H` times the time, plus
:data:`DEPTH_JUMP_SLACK_M`), an *implausible depth jump*: no single sample can send the
projection marching through hole that was never drilled.
"""

from __future__ import annotations

import math

from bha_advisor.units import DEG_PER_RAD
from bha_advisor.well.geometry import TWO_PI

MAX_MD_M = 50_000.0  # m: deeper than any well (the deepest are about 12 km)
MAX_PLAUSIBLE_ROP_M_PER_H = 1_000.0  # m/h: faster than any bit drills (fast top holes make a few 100 m/h)
DEPTH_JUMP_SLACK_M = 100.0  # m: on top of ROP x time (skipped surveys, coarse stamps, compressed tests)
S_PER_H = 3600.0  # s per hour
IMPLAUSIBLE_DEPTH = "implausible depth"  # the words every depth rejection ends with
INCLINATION_MAX_RAD = math.pi  # rad: straight up
AZIMUTH_MAX_RAD = TWO_PI  # rad: a full turn
DEGREES_AS_RADIANS_MAX = (180.0, 360.0)  # deg: an inclination/azimuth in (pi, 180] / (2 pi, 360] rad


def fmt(value: float) -> str:
    """A value as it appears in a reason."""
    return f"{value:.6g}"


def _depth_problem(name: str, value: float) -> str:
    if value < 0.0:
        return f"{name}={fmt(value)} m is negative"
    if value > MAX_MD_M:
        return (f"{name}={fmt(value)} m is beyond {fmt(MAX_MD_M)} m (deeper than any well): "
                f"{IMPLAUSIBLE_DEPTH}")
    return ""


def max_drilled_m(elapsed_s: float) -> float:
    """The most hole (m) that can be drilled in ``elapsed_s`` (negative: none), plus the slack."""
    return MAX_PLAUSIBLE_ROP_M_PER_H / S_PER_H * max(elapsed_s, 0.0) + DEPTH_JUMP_SLACK_M


def wob_problem(wob_n: float, bit_depth_m: float) -> str:
    """Why a WOB sample is refused (``""``: it is good). ``bit_depth_m`` is NaN when unknown."""
    if 0.0 <= wob_n < math.inf and (bit_depth_m != bit_depth_m or 0.0 <= bit_depth_m <= MAX_MD_M):
        return ""  # the common case, decided without a call per test
    if not math.isfinite(wob_n):
        return f"wob_n={fmt(wob_n)} is not finite"
    if wob_n < 0.0:
        return f"wob_n={fmt(wob_n)} N is negative (allowed >= 0 N)"
    if math.isinf(bit_depth_m) or (math.isfinite(bit_depth_m) and not 0.0 <= bit_depth_m <= MAX_MD_M):
        return (f"bit_depth_m={fmt(bit_depth_m)} m is invalid (allowed 0 to {fmt(MAX_MD_M)} m, "
                "or NaN if unknown)" + (f": {IMPLAUSIBLE_DEPTH}" if bit_depth_m > MAX_MD_M else ""))
    return ""


def steering_problem(force_n: float, toolface_rad: float) -> str:
    """Why a steering command is refused (``""``: it is good). ``toolface_rad`` is NaN when not given."""
    if not math.isfinite(force_n):
        return f"force_n={fmt(force_n)} is not finite"
    if math.isinf(toolface_rad):
        return f"toolface_rad={fmt(toolface_rad)} is not finite (NaN when not given)"
    return ""


def survey_problem(md_m: float, inclination_rad: float, azimuth_rad: float) -> str:
    """Why a survey station is refused on its own values (``""``: it is good).

    The order of stations (an md that does not increase) is the advisor's to judge: it needs
    the station before.
    """
    for name, value in (("md_m", md_m), ("inclination_rad", inclination_rad), ("azimuth_rad", azimuth_rad)):
        if not math.isfinite(value):
            return f"survey.{name}={fmt(value)} is not finite"
    if not 0.0 <= inclination_rad <= INCLINATION_MAX_RAD:
        problem = f"survey.inclination_rad={fmt(inclination_rad)} outside [0, pi] rad"
        if INCLINATION_MAX_RAD < inclination_rad <= DEGREES_AS_RADIANS_MAX[0]:
            problem += (f" (degrees sent as radians? {fmt(inclination_rad)} deg = "
                        f"{fmt(inclination_rad / DEG_PER_RAD)} rad)")
        return problem
    if not 0.0 <= azimuth_rad <= AZIMUTH_MAX_RAD:
        problem = f"survey.azimuth_rad={fmt(azimuth_rad)} outside [0, 2 pi] rad"
        if AZIMUTH_MAX_RAD < azimuth_rad <= DEGREES_AS_RADIANS_MAX[1]:
            problem += " (degrees sent as radians?)"
        return problem
    return _depth_problem("survey.md_m", md_m)
