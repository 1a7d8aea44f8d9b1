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

- **The setting for a required curvature.** To bring the curvature to a required (K_b, K_r),
  the tool adds D = required - own tendency: ratio = |D| / K_rated at toolface atan2(D_r, D_b).
  A ratio above 1 is beyond the tool; the best it reaches is full command in that toolface
  (own + K_rated D/|D|, the point of the reachable disc nearest the required curvature).

This module is the one home of that conversion; the importers, the tool-response check and the
advisor use it. :func:`steering_setting` takes floats or numpy arrays; the others floats.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from ..errors import InvalidInputError
from . import stationary as ops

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


class SteeringSetting(NamedTuple):
    """The setting that brings the curvature to a required one (floats or arrays).

    ``required_ratio`` is unclamped (> 1: beyond the tool, by that factor); ``ratio`` is the one
    to downlink, clamped to [0, 1]; ``toolface_rad`` in (-pi, pi] (0 high side, pi/2 right; 0
    when nothing is to be added). ``reach_build_per_m``/``reach_right_per_m`` is the curvature
    that setting gives (the required one when within the tool, else the nearest reachable).
    NaN throughout where the inputs are not finite or the rating is not > 0.
    """

    required_ratio: Any
    ratio: Any
    toolface_rad: Any
    reach_build_per_m: Any
    reach_right_per_m: Any


def steering_setting(required_build_per_m: Any, required_right_per_m: Any, own_build_per_m: Any,
                     own_right_per_m: Any, rated_curvature_per_m: float) -> SteeringSetting:
    """The ratio and toolface of a point-the-bit tool rated at ``rated_curvature_per_m`` (1/m at 100 %)
    that turn the assembly's own curvature (build, right; 1/m) into the required one."""
    d_b = required_build_per_m - own_build_per_m
    d_r = required_right_per_m - own_right_per_m
    size = ops.hypot(d_b, d_r)
    rated_ok = math.isfinite(rated_curvature_per_m) and rated_curvature_per_m > 0.0
    rated = rated_curvature_per_m if rated_ok else math.nan
    need = size / rated
    ratio = ops.clip(need, RATIO_MIN, RATIO_MAX)
    toolface = ops.atan2(d_r, d_b)
    toolface = ops.where(toolface == -math.pi, math.pi, toolface)
    shrink = ops.where(need > RATIO_MAX, RATIO_MAX / ops.where(need > RATIO_MAX, need, 1.0), 1.0)
    known = ops.isfinite(need)
    return SteeringSetting(need, ratio, ops.where(known, toolface, math.nan),
                           own_build_per_m + d_b * shrink, own_right_per_m + d_r * shrink)
