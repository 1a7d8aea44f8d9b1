"""Toolface superposition (docs/model.md §8): the force split into build and right planes, and its inverse.

The beam is axisymmetric, the model linear and, with Gamma0 = Gamma2 = 0, the bit-rock laws
isotropic, so the two transverse planes decouple exactly within the linear theory:

- build plane (vertical, through the hole axis): gravity and Phi_b = Phi cos(tau);
- right plane (horizontal, normal to the hole axis): no gravity, Phi_r = Phi sin(tau).

Both planes share the per-unit-force curvature K_Phi, so K_b = K_w + K_Phi F_b and
K_r = K_Phi F_r. tau is the steering toolface, measured like a gravity toolface: 0 is the
high side (build), pi/2 the right (turn right), clockwise looking down the hole. A NaN
toolface means a planar command: the signed force acts in the build plane (tau = 0).

Every function here takes floats or numpy arrays (which broadcast) and returns the same kind.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ..errors import InvalidInputError
from ..units import DEG_PER_RAD, DLS_COURSE_30M_M

TOOLFACE_SUPERPOSITION_LABEL = "3D (toolface superposition, Γ0 = Γ2 = 0)"
PLANAR_LABEL = "planar (build plane only)"
# |sin(inclination)| below which the turn rate K_r / sin(theta) is reported as undefined (NaN):
# the azimuth is undefined at vertical (sin 1e-6 is an inclination of 0.2 millidegree).
NEAR_VERTICAL_SIN = 1e-6


class ForceSplit(NamedTuple):
    """The actuator force resolved into the build plane and the right plane (N)."""

    build_n: Any  # F cos(tau): > 0 points the bit to the high side (builds for Region I/II)
    right_n: Any  # F sin(tau): > 0 points the bit to the right


class ToolfaceSolution(NamedTuple):
    """The force and toolface that reach a target (K_b, K_r), clamped to the actuator limit.

    ``force_n`` is the magnitude (>= 0) at ``toolface_rad`` = atan2(F_r, F_b) in (-pi, pi];
    ``build_n``/``right_n`` are its signed components. When the target needs more than
    ``force_max_n`` the magnitude is clamped and the toolface kept: that is the closest
    achievable (K_b, K_r), since the achievable set is a disc of radius |K_Phi| F_max about
    (K_w, K_r0) (K_r0 = 0 in the physics).
    """

    force_n: Any
    toolface_rad: Any
    build_n: Any
    right_n: Any
    unclamped_force_n: Any  # the magnitude the target needs (inf when K_Phi = 0)
    clamped: Any  # bool (array of bool for array inputs)


def _check(name: str, value: Any, allow_nan: bool = False) -> np.ndarray:
    x = np.asarray(value, dtype=np.float64)
    bad = np.isinf(x) if allow_nan else ~np.isfinite(x)
    if np.any(bad):
        idx = np.unravel_index(int(np.argmax(bad)), bad.shape) if bad.ndim else ()
        where = f"at index {tuple(int(i) for i in idx)}" if bad.ndim else ""
        allowed = "a finite number or NaN (planar)" if allow_nan else "a finite number"
        raise InvalidInputError(name, float(x[idx]), allowed, where)
    return x


def _out(x: np.ndarray, scalar: bool) -> Any:
    return float(x) if scalar else x


def split_force(force_n: Any, toolface_rad: Any) -> ForceSplit:
    """Resolve the force into (F cos tau, F sin tau); a NaN toolface is planar (F, 0).

    Raises:
        InvalidInputError: a non-finite force, or an infinite toolface, naming the index.
    """
    f = _check("force_n", force_n)
    tau = _check("toolface_rad", toolface_rad, allow_nan=True)
    scalar = f.ndim == 0 and tau.ndim == 0
    if scalar:
        tf = float(tau)
        if math.isnan(tf):
            return ForceSplit(float(f), 0.0)
        return ForceSplit(float(f) * math.cos(tf), float(f) * math.sin(tf) + 0.0)
    planar = np.isnan(tau)
    t = np.where(planar, 0.0, tau)
    build = np.where(planar, f, f * np.cos(t))
    right = np.where(planar, 0.0, f * np.sin(t)) + 0.0  # + 0.0: no signed zeros
    return ForceSplit(build, right)


def invert_toolface(
    target_build_curvature_per_m: Any, target_right_curvature_per_m: Any,
    weight_per_m: Any, per_force_per_m_n: Any, force_max_n: Any, right_weight_per_m: Any = 0.0,
) -> ToolfaceSolution:
    """The 3D inverse (docs/model.md §8): F_b = (K_b* - K_w)/K_Phi, F_r = (K_r* - K_r0)/K_Phi, |F| <= F_max.

    Args:
        target_build_curvature_per_m: K_b*, signed (> 0 builds), 1/m.
        target_right_curvature_per_m: K_r*, signed (> 0 turns right), 1/m.
        weight_per_m: K_w, the build curvature at zero force (1/m).
        per_force_per_m_n: K_Phi = dK/dF (1/(m N)), the same in both planes.
        force_max_n: The actuator limit F_max (N, > 0).
        right_weight_per_m: K_r0, the right curvature at zero force: 0 in the physics (no
            gravity in the right plane); a calibrated walk bias (1/m) where there is one.

    Returns:
        A :class:`ToolfaceSolution`. With K_Phi = 0 no force moves the hole: the force is
        0 when the target is already met, else F_max toward the target (clamped).

    Raises:
        InvalidInputError: a non-finite argument, or F_max <= 0.
    """
    kb = _check("target_build_curvature_per_m", target_build_curvature_per_m)
    kr = _check("target_right_curvature_per_m", target_right_curvature_per_m)
    kw = _check("weight_per_m", weight_per_m)
    kf = _check("per_force_per_m_n", per_force_per_m_n)
    fmax = _check("force_max_n", force_max_n)
    kr0 = _check("right_weight_per_m", right_weight_per_m)
    if np.any(fmax <= 0.0):
        raise InvalidInputError("force_max_n", float(np.min(fmax)), "> 0")
    scalar = all(a.ndim == 0 for a in (kb, kr, kw, kf, fmax, kr0))
    nb = kb - kw
    nr = kr - kr0
    n_mag = np.hypot(nb, nr)
    abs_kf = np.abs(kf)
    with np.errstate(divide="ignore", invalid="ignore"):
        raw = np.where(n_mag == 0.0, 0.0, n_mag / abs_kf)
        fb_raw = np.where(n_mag == 0.0, 0.0, nb / kf)
        fr_raw = np.where(n_mag == 0.0, 0.0, nr / kf)
    sign = np.where(kf < 0.0, -1.0, 1.0)
    tau = np.arctan2(sign * nr, sign * nb)
    clamped = raw > fmax
    force = np.minimum(raw, fmax)
    build = np.where(clamped, fmax * np.cos(tau), fb_raw) + 0.0
    right = np.where(clamped, fmax * np.sin(tau), fr_raw) + 0.0
    return ToolfaceSolution(
        force_n=_out(force, scalar), toolface_rad=_out(tau, scalar), build_n=_out(build, scalar),
        right_n=_out(right, scalar), unclamped_force_n=_out(raw, scalar),
        clamped=bool(clamped) if scalar else clamped,
    )


def turn_rate_deg_per_30m(right_curvature_per_m: Any, inclination_rad: Any) -> Any:
    """The turn rate d(azimuth)/ds = K_r / sin(theta) in deg/30 m (> 0 turns right).

    NaN where |sin theta| < NEAR_VERTICAL_SIN: the azimuth is undefined at vertical (use
    K_r, the right curvature, there).
    """
    kr = np.asarray(right_curvature_per_m, dtype=np.float64)
    s = np.sin(np.asarray(inclination_rad, dtype=np.float64))
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.where(np.abs(s) < NEAR_VERTICAL_SIN, math.nan,
                        kr / s * (DEG_PER_RAD * DLS_COURSE_30M_M))
    return float(rate) if rate.ndim == 0 else rate


def turn_rate_target_curvature(turn_rate_deg_per_30m: Any, inclination_rad: Any) -> Any:
    """The right curvature K_r* = (d azimuth/ds) sin(theta) (1/m) for a target turn rate."""
    t = np.asarray(turn_rate_deg_per_30m, dtype=np.float64)
    k = t / (DEG_PER_RAD * DLS_COURSE_30M_M) * np.sin(np.asarray(inclination_rad, dtype=np.float64))
    return float(k) if k.ndim == 0 else k

