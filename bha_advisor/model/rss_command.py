"""A point-the-bit RSS command as the rig downlinks it: a steering ratio and a toolface (MODEL.md §11).

The tool is commanded a steering ratio r (0-100 %, here the fraction 0-1) and a toolface tau
(from the high side, clockwise looking down the hole: 0 builds, pi/2 turns right; MODEL.md §9).
The tool's rating K_rated is its curvature at r = 1 (``actuator.rated_dls_deg_per_30m``).

- **The commanded curvature** is r K_rated in the toolface direction,
  (K_b, K_r) = r K_rated (cos tau, sin tau), on top of the assembly's own tendency (its build
  and walk at zero command).
- **The model's force.** Full command is the actuator at its limit, F = r force_max_n at the
  toolface tau. The beam model stays inside the force range it is stated for; the rating
  enters through the steering gain, whose prior g_Phi0 = K_rated / K_Phi(force_max_n) is the
  rated curvature at full command over the model's curvature at full force (MODEL.md §11). A
  force of r K_rated / K_Phi would put the rating into the force as well and count it twice.

This module is the one home of that conversion; the importers and the tool-response check
use it. Every function takes floats.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ..errors import InvalidInputError

RATIO_MIN = 0.0  # fraction: the tool in neutral (no net steering)
RATIO_MAX = 1.0  # fraction: 100 %, the tool's rated curvature
TOOLFACE_LIMIT_RAD = 2.0 * math.pi  # |toolface| beyond one turn either way is not a setting


class RssCommand(NamedTuple):
    """A downlinked setting: steering ratio (fraction 0-1) and toolface (rad, in (-pi, pi])."""

    ratio: float
    toolface_rad: float


def wrap_toolface_rad(toolface_rad: float) -> float:
    """The toolface in (-pi, pi] (342 deg -> -18 deg, 270 deg -> -90 deg)."""
    t = math.remainder(toolface_rad, 2.0 * math.pi)
    return math.pi if t == -math.pi else t


def check_command(ratio: float, toolface_rad: float, where: str) -> RssCommand:
    """Refuse a ratio outside [0, 1] or a toolface beyond one turn, naming ``where``.

    Raises:
        InvalidInputError: naming ``where`` and the field (``ratio``, ``toolface_rad``).
    """
    if not (math.isfinite(ratio) and RATIO_MIN <= ratio <= RATIO_MAX):
        raise InvalidInputError(f"{where} steering ratio", ratio, "[0, 1] (0-100 %)",
                                "a ratio is the share of the tool's rated curvature")
    if not (math.isfinite(toolface_rad) and abs(toolface_rad) <= TOOLFACE_LIMIT_RAD):
        raise InvalidInputError(f"{where} toolface_rad", toolface_rad,
                                "finite, |toolface| <= 2 pi rad (360 deg)")
    return RssCommand(ratio, wrap_toolface_rad(toolface_rad))


def full_command_force_n(force_max_n: float) -> float:
    """The model's actuator force (N) at a ratio of 1: the actuator limit. A ratio r is r times this."""
    if not (math.isfinite(force_max_n) and force_max_n > 0.0):
        raise InvalidInputError("actuator.force_max_n", force_max_n, "> 0 N")
    return force_max_n


def command_force_n(command: RssCommand, force_max_n: float) -> float:
    """The model's actuator force (N, >= 0, at the command's toolface) for a ratio: r force_max_n."""
    return command.ratio * full_command_force_n(force_max_n)


def command_ratio(force_n: float, force_max_n: float) -> float:
    """The inverse of :func:`command_force_n`: the ratio of a force magnitude (may exceed 1)."""
    return abs(force_n) / full_command_force_n(force_max_n)


def commanded_curvature_per_m(command: RssCommand, rated_curvature_per_m: float) -> tuple[float, float]:
    """(K_b, K_r) in 1/m that the command asks of the tool, beyond the assembly's own tendency."""
    k = command.ratio * rated_curvature_per_m
    return k * math.cos(command.toolface_rad), k * math.sin(command.toolface_rad)
