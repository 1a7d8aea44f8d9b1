"""The dimensional layer: assembly, bit and operating point in SI, to predictions and advice.

Construct a :class:`StationaryModel` once per assembly/bit/options (it validates and caches
every geometry-only term), then call :meth:`StationaryModel.predict` per operating point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple, overload

import numpy as np
import numpy.typing as npt

from ..errors import InvalidInputError, SingularModelError
from ..units import (
    DEG_PER_RAD,
    DLS_COURSE_30M_M,
    DLS_COURSE_100FT_M,
    STANDARD_GRAVITY_M_PER_S2,
    dls_deg_per_30m_to_curvature,
)
from . import stationary as ops
from .coefficients import check_options, matrix_terms
from .stationary import ACTUATOR_POSITION_TOLERANCE, factorise, solve_factored
from .toolface import (
    NEAR_VERTICAL_SIN,
    PLANAR_LABEL,
    TOOLFACE_SUPERPOSITION_LABEL,
    invert_toolface,
    turn_rate_target_curvature,
)
from .validity import (
    EULER_BUCKLING_FACTOR,
    FIELD_RANGES,
    MAX_SMALL_BETA_RAD,
    MIN_K1,
    ValidityFlag,
    below_g1_text,
    buckling_text,
    force_beyond_text,
    large_tilt_text,
    out_of_range,
    short_k1_text,
)

STEEL_YOUNGS_MODULUS_PA = 210e9  # Pa (docs/model.md §1)
STEEL_DENSITY_KG_M3 = 8000.0  # kg/m^3 (docs/model.md §1)
LENGTH_SUM_RELATIVE_TOLERANCE = 1e-6  # |sum(lambda_i) - ell| / ell allowed
HOLD_BAND_DEG_PER_30M = 0.01  # deg/30 m: |build rate| below this is reported as "hold"


def _finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(name, value, "a finite number") from None
    if not math.isfinite(v):
        raise InvalidInputError(name, v, "a finite number")
    return v


def _nonneg(name: str, value: float) -> float:
    v = _finite(name, value)
    if v < 0.0:
        raise InvalidInputError(name, v, ">= 0", "negative")
    return v


def _positive(name: str, value: float) -> float:
    v = _finite(name, value)
    if v <= 0.0:
        raise InvalidInputError(name, v, "> 0")
    return v


@dataclass(frozen=True)
class Assembly:
    """The near-bit assembly between the bit and the upper (second) stabilizer, SI units.

    Segments run bit -> upper stabilizer as lambda1 (bit -> first stabilizer), lambda2
    (first stabilizer -> lower housing bearing), lambda3 (between the housing bearings,
    carrying the actuator) and lambda4 (upper housing bearing -> upper stabilizer).

    Give either ``od_m`` (and ``id_m``) for a steel collar, or ``ei_n_m2`` and
    ``weight_n_per_m`` directly.
    """

    length_m: float
    lambda1_m: float
    lambda2_m: float
    lambda3_m: float
    lambda4_m: float
    actuator_from_upper_stabilizer_m: float | None = None  # None: the middle of lambda3
    od_m: float | None = None
    id_m: float = 0.0
    ei_n_m2: float | None = None
    weight_n_per_m: float | None = None
    youngs_modulus_pa: float = STEEL_YOUNGS_MODULUS_PA
    steel_density_kg_m3: float = STEEL_DENSITY_KG_M3
    mud_density_kg_m3: float | None = None  # None: no buoyancy (reproduces Tables 3-5)
    first_stabilizer: bool = True
    actuator_force_max_n: float = 7.5e3

    def __post_init__(self) -> None:
        validate_assembly(self)

    @property
    def actuator_position_m(self) -> float:
        """Actuator distance from the upper stabilizer (m)."""
        if self.actuator_from_upper_stabilizer_m is None:
            return self.lambda4_m + 0.5 * self.lambda3_m
        return self.actuator_from_upper_stabilizer_m

    @property
    def bending_stiffness_n_m2(self) -> float:
        """EI (N m^2)."""
        if self.ei_n_m2 is not None:
            return self.ei_n_m2
        return self.youngs_modulus_pa * math.pi * (_od(self) ** 4 - self.id_m**4) / 64.0

    @property
    def weight_per_length_n_per_m(self) -> float:
        """w (N/m), buoyed by 1 - rho_mud/rho_steel when a mud density is given."""
        if self.weight_n_per_m is not None:
            w = self.weight_n_per_m
        else:
            w = (self.steel_density_kg_m3 * STANDARD_GRAVITY_M_PER_S2 * math.pi
                 * (_od(self) ** 2 - self.id_m**2) / 4.0)
        if self.mud_density_kg_m3 is not None:
            w *= 1.0 - self.mud_density_kg_m3 / self.steel_density_kg_m3
        return w


def _od(a: Assembly) -> float:
    """The collar OD (m); validate_assembly guarantees it when EI and w are not given."""
    if a.od_m is None:
        raise InvalidInputError("od_m", None, "> 0 (or give ei_n_m2 and weight_n_per_m)")
    return a.od_m


def validate_assembly(a: Assembly) -> None:
    """Raise InvalidInputError naming the field, value and allowed range."""
    ell = _positive("length_m", a.length_m)
    lengths = {}
    for name in ("lambda1_m", "lambda2_m", "lambda3_m", "lambda4_m"):
        lengths[name] = _nonneg(name, getattr(a, name))
    total = sum(lengths.values())
    if abs(total - ell) > LENGTH_SUM_RELATIVE_TOLERANCE * ell:
        raise InvalidInputError(
            "lambda1_m+lambda2_m+lambda3_m+lambda4_m", total, f"= length_m = {ell:g}",
            "k1+k2+k3+k4 must equal 1")
    if a.first_stabilizer and lengths["lambda1_m"] <= 0.0:
        raise InvalidInputError("lambda1_m", lengths["lambda1_m"], "> 0 with a first stabilizer")
    if a.actuator_from_upper_stabilizer_m is not None:
        pos = _nonneg("actuator_from_upper_stabilizer_m", a.actuator_from_upper_stabilizer_m)
        lo, hi = lengths["lambda4_m"], lengths["lambda4_m"] + lengths["lambda3_m"]
        slack = ACTUATOR_POSITION_TOLERANCE * ell
        if not lo - slack <= pos <= hi + slack:
            raise InvalidInputError("actuator_from_upper_stabilizer_m", pos,
                                    f"[{lo:g}, {hi:g}] (inside lambda3)")
    if a.ei_n_m2 is not None or a.weight_n_per_m is not None:
        if a.ei_n_m2 is None or a.weight_n_per_m is None:
            missing = "ei_n_m2" if a.ei_n_m2 is None else "weight_n_per_m"
            raise InvalidInputError(missing, None, "a number when the other of ei_n_m2 / "
                                    "weight_n_per_m is given")
        _positive("ei_n_m2", a.ei_n_m2)
        _positive("weight_n_per_m", a.weight_n_per_m)
    else:
        if a.od_m is None:
            raise InvalidInputError("od_m", None, "> 0 (or give ei_n_m2 and weight_n_per_m)")
        od = _positive("od_m", a.od_m)
        idm = _nonneg("id_m", a.id_m)
        if idm >= od:
            raise InvalidInputError("id_m", idm, f"[0, od_m={od:g})")
        _positive("youngs_modulus_pa", a.youngs_modulus_pa)
    rho = _positive("steel_density_kg_m3", a.steel_density_kg_m3)
    if a.mud_density_kg_m3 is not None:
        mud = _nonneg("mud_density_kg_m3", a.mud_density_kg_m3)
        if mud >= rho:
            raise InvalidInputError("mud_density_kg_m3", mud, f"[0, steel density {rho:g})")
    _positive("actuator_force_max_n", a.actuator_force_max_n)


@dataclass(frozen=True)
class Bit:
    """A simple PDC bit and its interaction with the rock (docs/model.md §1), SI units.

    Attributes:
        radius_m: Bit radius a.
        gauge_height_m: Gauge height b (so nu = b/a).
        xi: Ratio xi_r = zeta/zeta' (O(10) active gauge, O(100) passive).
        g1_n: Frictional threshold force G1 (about 10 kN).
        g0_n_m: Bit-rock moment offset G0 (0 in the thesis).
        g2_n: Bit-rock lateral offset G2 (0 in the thesis).
        overgauge0: Baseline overgauge Xi0 (dimensionless).
    """

    radius_m: float
    gauge_height_m: float
    xi: float
    g1_n: float = 10e3
    g0_n_m: float = 0.0
    g2_n: float = 0.0
    overgauge0: float = 0.0

    def __post_init__(self) -> None:
        _positive("radius_m", self.radius_m)
        _nonneg("gauge_height_m", self.gauge_height_m)
        _nonneg("xi", self.xi)
        _nonneg("g1_n", self.g1_n)
        _finite("g0_n_m", self.g0_n_m)
        _finite("g2_n", self.g2_n)
        _nonneg("overgauge0", self.overgauge0)


@dataclass(frozen=True)
class DimensionlessNumbers:
    """The governing numbers of one prediction (docs/model.md §1)."""

    upsilon: float
    pi: float
    gamma1: float
    pi_c: float
    psi: float
    phi: float
    eta: float
    chi: float
    gamma0: float
    gamma2: float
    kappa: float
    beta: float
    phi_build: float  # Phi cos(tau) (= phi when planar)
    phi_right: float  # Phi sin(tau) (0 when planar)
    kappa_right: float  # right-plane kappa = kappa_Phi * phi_right
    beta_right: float  # right-plane beta = beta_Phi * phi_right


class CurvatureTerms(NamedTuple):
    """The force-affine split of the build curvature: K_b = weight_per_m + per_force_per_m_n * F_b.

    Floats for scalar inputs, arrays for array inputs. The right plane has no weight term:
    K_r = per_force_per_m_n * F_r (docs/model.md §8).
    """

    weight_per_m: Any  # K_w (1/m): the build curvature at zero force (gravity, Gamma terms)
    per_force_per_m_n: Any  # K_Phi = dK/dF (1/(m N)), the same in both planes
    in_regime_ii: Any  # W > G1 (else Pi_c is taken as 0 and the model does not apply)


@dataclass(frozen=True)
class Prediction:
    """One stationary prediction at one operating point. SI units, signed build rates.

    ``build_rate_*`` are signed (> 0 builds inclination, < 0 drops); ``dls_*`` are the total
    dog-leg severity sqrt(K_b^2 + K_r^2) (the build magnitude when planar). ``region`` is the
    tendency region I-IV of thesis §3.1 (1-4), 0 on a region boundary.

    ``curvature_per_m``, ``penetration_inclination_rad`` and ``bit_tilt_rad`` are the build
    plane's (signed, as in the planar model); ``build_curvature_per_m`` equals
    ``curvature_per_m``. With a toolface (docs/model.md §8) the right plane adds
    ``right_curvature_per_m`` (> 0 turns right) and ``turn_rate_*`` = K_r / sin(theta) (NaN near
    vertical, with a reason); ``curvature_toolface_rad`` = atan2(K_r, K_b) is the toolface of
    the hole curvature; the overgauge and the small-angle flag use
    ``bit_tilt_magnitude_rad`` = sqrt(beta_b^2 + beta_r^2). ``curvature_per_newton_wob`` is
    the build plane's.
    """

    curvature_per_m: float
    build_rate_deg_per_30m: float
    build_rate_deg_per_100ft: float
    dls_deg_per_30m: float
    dls_deg_per_100ft: float
    tendency: str
    bit_tilt_rad: float
    penetration_inclination_rad: float
    overgauge: float
    region: int
    flags: ValidityFlag
    reasons: tuple[str, ...]
    curvature_per_newton_force: float  # dK/dF (1/(m N)) at this WOB
    curvature_per_newton_wob: float  # dK/dW (1/(m N)) at this force
    dimensionless: DimensionlessNumbers
    formulation: str
    upper: str
    steering_toolface_rad: float  # the commanded toolface tau (NaN: planar)
    build_curvature_per_m: float  # K_b (1/m), signed, > 0 builds
    right_curvature_per_m: float  # K_r (1/m), signed, > 0 turns right (0 when planar)
    turn_rate_deg_per_30m: float  # K_r / sin(theta), > 0 turns right; NaN near vertical
    turn_rate_deg_per_100ft: float
    curvature_toolface_rad: float  # atan2(K_r, K_b): toolface of the hole curvature
    right_penetration_inclination_rad: float  # beta_r (0 when planar)
    bit_tilt_magnitude_rad: float  # sqrt(beta_b^2 + beta_r^2)
    model_label: str  # PLANAR_LABEL or TOOLFACE_SUPERPOSITION_LABEL
    inclination_rad: float  # the chord inclination theta_m of this prediction


@dataclass(frozen=True)
class SteeringAdvice:
    """The RSS command that reaches a target, clamped to the actuator limit.

    Planar (no turn target, ``toolface_rad`` NaN): ``force_n`` is the signed build-plane force,
    as a SteeringCommand with no toolface. 3D (a turn target, docs/model.md §8): ``force_n`` is the
    magnitude (>= 0) at ``toolface_rad``; ``build_force_n``/``right_force_n`` are its signed
    components; when clamped the toolface is kept (the closest achievable build and turn).
    ``achievable_*`` is the build-rate range at zero turn.
    """

    force_n: float
    unclamped_force_n: float
    clamped: bool
    target_dls_deg_per_30m: float
    achieved_dls_deg_per_30m: float
    achievable_min_deg_per_30m: float
    achievable_max_deg_per_30m: float
    flags: ValidityFlag
    reasons: tuple[str, ...] = field(default=())
    toolface_rad: float = math.nan  # NaN: planar command (signed force_n)
    build_force_n: float = math.nan  # F cos(tau) (= force_n when planar)
    right_force_n: float = 0.0  # F sin(tau)
    target_turn_deg_per_30m: float = math.nan  # NaN: planar inverse
    achieved_turn_deg_per_30m: float = math.nan
    model_label: str = PLANAR_LABEL


def tendency_of(build_rate_deg_per_30m: float, hold_band_deg_per_30m: float) -> str:
    """'build', 'drop' or 'hold' for a signed build rate and a hold band."""
    if build_rate_deg_per_30m > hold_band_deg_per_30m:
        return "build"
    if build_rate_deg_per_30m < -hold_band_deg_per_30m:
        return "drop"
    return "hold"


@overload
def region_of(kappa_per_phi: float, kappa_per_sin: float) -> int: ...
@overload
def region_of(kappa_per_phi: np.ndarray, kappa_per_sin: np.ndarray | float) -> npt.NDArray[np.int_]: ...
@overload
def region_of(kappa_per_phi: float, kappa_per_sin: np.ndarray) -> npt.NDArray[np.int_]: ...
def region_of(kappa_per_phi: Any, kappa_per_sin: Any) -> Any:
    """Tendency region of thesis §3.1 from the signs of C_Phi,kappa and C_w,kappa.

    I: C_Phi>0, C_w>0; II: C_Phi>0, C_w<0; III: C_Phi<0, C_w<0; IV: C_Phi<0, C_w>0;
    0 on a boundary. Floats give an int; arrays (which broadcast) give an int array.
    """
    if isinstance(kappa_per_phi, float) and isinstance(kappa_per_sin, float):
        if kappa_per_phi == 0.0 or kappa_per_sin == 0.0:
            return 0
        if kappa_per_phi > 0.0:
            return 1 if kappa_per_sin > 0.0 else 2
        return 3 if kappa_per_sin < 0.0 else 4
    by_phi = np.asarray(kappa_per_phi, dtype=np.float64)
    by_sin = np.asarray(kappa_per_sin, dtype=np.float64)
    region = np.where(by_phi > 0.0, np.where(by_sin > 0.0, 1, 2), np.where(by_sin < 0.0, 3, 4))
    return np.where((by_phi == 0.0) | (by_sin == 0.0), 0, region)


class PointSolution(NamedTuple):
    """The planar stationary solve at one or many operating points (floats or arrays).

    ``curvature_per_m`` = kappa/ell, ``curvature_per_newton_force`` = dK/dF (1/(m N));
    ``matrix`` is the factorised system (its ``det`` is 0 where the system is singular).
    """

    pi: Any
    pi_c: Any
    phi: Any
    kappa: Any
    beta: Any
    kappa_phi: Any
    beta_phi: Any
    kappa_sin: Any
    matrix: Any
    curvature_per_m: Any
    curvature_per_newton_force: Any


def _below_g1(m: StationaryModel, pi: Any, pi_c: Any, tilt: Any, force_n: Any, phi: Any) -> Any:
    return pi <= m.gamma1


def _large_tilt(m: StationaryModel, pi: Any, pi_c: Any, tilt: Any, force_n: Any, phi: Any) -> Any:
    return tilt > MAX_SMALL_BETA_RAD


def _buckling(m: StationaryModel, pi: Any, pi_c: Any, tilt: Any, force_n: Any, phi: Any) -> Any:
    return pi_c >= EULER_BUCKLING_FACTOR * m.upsilon


def _force_beyond(m: StationaryModel, pi: Any, pi_c: Any, tilt: Any, force_n: Any, phi: Any) -> Any:
    return ops.absolute(force_n) > m.force_max_n


def _point_ranges(m: StationaryModel, pi: Any, pi_c: Any, phi: Any) -> tuple[tuple[str, Any], ...]:
    return (("pi", pi), ("pi_c", pi_c), ("psi", pi_c / m.upsilon), ("abs_phi", ops.absolute(phi)))


def _out_of_field(m: StationaryModel, pi: Any, pi_c: Any, tilt: Any, force_n: Any, phi: Any) -> Any:
    hit: Any = False
    for name, value in _point_ranges(m, pi, pi_c, phi):
        rng = FIELD_RANGES[name]
        hit = hit | ops.outside(value, rng.low, rng.high)
    return hit


def _text_below_g1(m: StationaryModel, w: float, pi: float, pi_c: float, tilt: float, f: float,
                   phi: float) -> list[str]:
    return [below_g1_text(w, m.bit.g1_n)]


def _text_large_tilt(m: StationaryModel, w: float, pi: float, pi_c: float, tilt: float, f: float,
                     phi: float) -> list[str]:
    return [large_tilt_text(tilt)]


def _text_buckling(m: StationaryModel, w: float, pi: float, pi_c: float, tilt: float, f: float,
                   phi: float) -> list[str]:
    return [buckling_text(w, pi_c, EULER_BUCKLING_FACTOR * m.upsilon)]


def _text_force_beyond(m: StationaryModel, w: float, pi: float, pi_c: float, tilt: float, f: float,
                       phi: float) -> list[str]:
    return [force_beyond_text(f, m.force_max_n)]


def _text_out_of_field(m: StationaryModel, w: float, pi: float, pi_c: float, tilt: float, f: float,
                       phi: float) -> list[str]:
    return out_of_range(dict(_point_ranges(m, pi, pi_c, phi)))


# The point-dependent validity checks, in the order their reasons appear: (flag, the reason
# texts of one point, the test on floats or arrays).
POINT_CHECKS = (
    (ValidityFlag.WOB_AT_OR_BELOW_G1, _text_below_g1, _below_g1),
    (ValidityFlag.LARGE_BIT_ANGLE, _text_large_tilt, _large_tilt),
    (ValidityFlag.BUCKLING, _text_buckling, _buckling),
    (ValidityFlag.FORCE_BEYOND_LIMIT, _text_force_beyond, _force_beyond),
    (ValidityFlag.OUT_OF_FIELD_RANGE, _text_out_of_field, _out_of_field),
)


class StationaryModel:
    """A compiled stationary model of one assembly and bit, with its options.

    Args:
        assembly: The near-bit assembly.
        bit: The bit.
        formulation: "consistent" (default) or "thesis".
        upper: "blocked" (default) or "free" upper-stabilizer rotation.
        hold_band_deg_per_30m: |build rate| below which the tendency is "hold".

    Raises:
        InvalidInputError: for an unknown option (the dataclasses validated themselves).
    """

    def __init__(
        self, assembly: Assembly, bit: Bit, *, formulation: str = "consistent",
        upper: str = "blocked", hold_band_deg_per_30m: float = HOLD_BAND_DEG_PER_30M,
    ) -> None:
        form, up, _ = check_options(formulation, upper)
        self.hold_band_deg_per_30m = _nonneg("hold_band_deg_per_30m", hold_band_deg_per_30m)
        self.assembly = assembly
        self.bit = bit
        self.formulation = form
        self.upper = up
        ell = assembly.length_m
        self.length_m = ell
        w = assembly.weight_per_length_n_per_m
        ei = assembly.bending_stiffness_n_m2
        self.w_ell_n = w * ell  # force scale (N)
        self.upsilon = ei / (w * ell**3)
        self.gamma1 = bit.g1_n / self.w_ell_n
        self.gamma0 = bit.g0_n_m / (w * ell**2)
        self.gamma2 = bit.g2_n / self.w_ell_n
        nu = bit.gauge_height_m / bit.radius_m
        self.nu = nu
        self.eta = bit.xi * nu / 2.0
        self.chi = (bit.radius_m / ell) ** 2 / 6.0 + (2.0 / 3.0) * (bit.gauge_height_m / ell) ** 2 * self.eta
        self.k1 = assembly.lambda1_m / ell
        self.k2 = assembly.lambda2_m / ell
        self.k3 = assembly.lambda3_m / ell
        self.k4 = 1.0 - self.k1 - self.k2 - self.k3  # exact sum; validated to 1e-6
        self.lam = assembly.actuator_position_m / ell
        self.terms = matrix_terms(self.k1, self.k2, self.k3, self.k4, self.lam, up,
                                  assembly.first_stabilizer, form)
        self.force_max_n = assembly.actuator_force_max_n
        static = {"eta": self.eta, "chi": self.chi, "gamma1": self.gamma1,
                  "upsilon": self.upsilon, "k1": self.k1, "k2": self.k2, "lam": self.lam}
        self._static_reasons = tuple(out_of_range(static))
        self._static_flags = ValidityFlag.OUT_OF_FIELD_RANGE if self._static_reasons else ValidityFlag.NONE
        if assembly.first_stabilizer and self.k1 < MIN_K1:
            self._static_flags |= ValidityFlag.SHORT_BIT_TO_STABILIZER
            self._static_reasons += (short_k1_text(self.k1),)

    def _validate_point(self, wob_n: float, force_n: float, inclination_rad: float,
                        toolface_rad: float = math.nan) -> None:
        for name, v in (("wob_n", wob_n), ("force_n", force_n), ("inclination_rad", inclination_rad)):
            if not math.isfinite(v):
                raise InvalidInputError(name, v, "a finite number")
        if wob_n < 0.0:
            raise InvalidInputError("wob_n", wob_n, ">= 0 N", "negative weight on bit")
        if not 0.0 <= inclination_rad <= math.pi:
            raise InvalidInputError("inclination_rad", inclination_rad, "[0, pi] rad")
        if math.isinf(toolface_rad):
            raise InvalidInputError("toolface_rad", toolface_rad, "a finite number or NaN (planar)")

    def solve_point(self, wob_n: Any, phi: Any, sin_theta: Any) -> PointSolution:
        """The planar stationary solve at operating points; inputs trusted, floats or arrays.

        ``phi`` is the dimensionless force F/(w ell), ``sin_theta`` the sine of the chord
        inclination. One code for one point and for a column of them: the scalar prediction
        (:meth:`predict`) and a replay's columns evaluate the same expressions.

        Raises:
            SingularModelError: for floats, when the system is singular at this WOB (arrays
                give inf/NaN there: :attr:`PointSolution.det` is 0).
        """
        pi = wob_n / self.w_ell_n
        pi_c = ops.maximum(pi - self.gamma1, 0.0)
        t = self.terms
        m = factorise(t, self.eta, self.chi, pi_c, self.upsilon)
        array = ops.is_array(m.det)
        if not array and m.det == 0.0:
            raise self.singular_error(wob_n, pi_c)
        if array:
            with np.errstate(divide="ignore", invalid="ignore"):
                return self._solve(m, pi, pi_c, phi, sin_theta)
        return self._solve(m, pi, pi_c, phi, sin_theta)

    def _solve(self, m: Any, pi: Any, pi_c: Any, phi: Any, sin_theta: Any) -> PointSolution:
        t = self.terms
        nb = self.gamma2 + t.fw * sin_theta + t.fr * phi
        nk = self.gamma0 + t.mw * sin_theta + t.mr * phi
        kappa, beta = solve_factored(m, nb, nk)
        kappa_phi, beta_phi = solve_factored(m, t.fr, t.mr)
        kappa_sin, _ = solve_factored(m, t.fw, t.mw)
        ell = self.length_m
        return PointSolution(pi, pi_c, phi, kappa, beta, kappa_phi, beta_phi, kappa_sin, m,
                             kappa / ell, kappa_phi / (ell * self.w_ell_n))

    def singular_error(self, wob_n: float, pi_c: float) -> SingularModelError:
        """The error of a WOB at which the stationary system is singular (no prediction)."""
        return SingularModelError(
            "wob_n", wob_n, f"> G1 = {self.bit.g1_n:.6g} N for this assembly (first_stabilizer "
            f"{str(self.assembly.first_stabilizer).lower()}, upper {self.upper})",
            f"the stationary system is singular at Pi_c = {pi_c:.6g}: no prediction")

    def point_flags(self, pi: Any, pi_c: Any, tilt: Any, force_n: Any, phi: Any) -> tuple[Any, Any]:
        """(validity flags, whether a point-dependent reason applies); floats or arrays.

        The flags are the model's static ones plus :data:`POINT_CHECKS`' for this point.
        """
        flags: Any = int(self._static_flags)
        dynamic: Any = False
        for flag, _, test in POINT_CHECKS:
            hit = test(self, pi, pi_c, tilt, force_n, phi)
            flags = flags | hit * int(flag)
            dynamic = dynamic | hit
        return flags, dynamic

    def point_reasons(self, wob_n: float, pi: float, pi_c: float, tilt: float, force_n: float,
                      phi: float) -> list[str]:
        """The point-dependent reasons of one operating point (floats), from :data:`POINT_CHECKS`."""
        out: list[str] = []
        for _, text, test in POINT_CHECKS:
            if test(self, pi, pi_c, tilt, force_n, phi):
                out.extend(text(self, wob_n, pi, pi_c, tilt, force_n, phi))
        return out

    def predict(self, wob_n: float, force_n: float, inclination_rad: float,
                toolface_rad: float = math.nan) -> Prediction:
        """Predict the stationary curvature, tilt and overgauge at one operating point.

        Args:
            wob_n: Weight on bit W (N), >= 0. W <= G1 is flagged, and Pi_c is taken as 0.
            force_n: Actuator force F (N). Planar: signed, > 0 toward the low side (builds).
                With a toolface: the force along the toolface direction.
            inclination_rad: BHA chord inclination theta_m from vertical (rad), [0, pi].
            toolface_rad: Steering toolface tau (rad; 0 high side, pi/2 right). NaN (the
                default) is the planar model, bit-identical to it; a number splits the force
                into the build plane (F cos tau, with gravity) and the right plane (F sin tau,
                no gravity, Gamma0 = Gamma2 = 0) per docs/model.md §8.

        Raises:
            InvalidInputError: non-finite input, negative WOB, inclination out of [0, pi] or
                an infinite toolface.
        """
        self._validate_point(wob_n, force_n, inclination_rad, toolface_rad)
        planar = math.isnan(toolface_rad)
        phi = force_n / self.w_ell_n
        if planar:
            phi_b, phi_r = phi, 0.0
        else:
            phi_b, phi_r = phi * math.cos(toolface_rad), phi * math.sin(toolface_rad)
        sin_t = math.sin(inclination_rad)
        ups = self.upsilon
        # One factorisation of the 2x2 serves the solve, dK/dPhi, dK/dsin and dK/dPi_c.
        sol = self.solve_point(wob_n, phi_b, sin_t)
        pi, pi_c, kappa, beta = sol.pi, sol.pi_c, sol.kappa, sol.beta
        kappa_phi, beta_phi, kappa_sin = sol.kappa_phi, sol.beta_phi, sol.kappa_sin
        # d(kappa)/d(Pi_c) = M^-1 (eta beta, chi kappa): dM/dPi_c = -diag(eta, chi).
        dkappa_dpic, _ = solve_factored(sol.matrix, self.eta * beta, self.chi * kappa)
        ell = self.length_m
        k_per_m = sol.curvature_per_m
        rate30 = k_per_m * DEG_PER_RAD * DLS_COURSE_30M_M
        rate100 = k_per_m * DEG_PER_RAD * DLS_COURSE_100FT_M
        reasons = list(self._static_reasons)
        if planar:
            kappa_r = beta_r = kr_per_m = 0.0
            tilt = abs(beta)
            dls30, dls100 = abs(rate30), abs(rate100)
            turn30 = turn100 = 0.0
            label = PLANAR_LABEL
        else:
            kappa_r = kappa_phi * phi_r + 0.0  # + 0.0: no signed zeros
            beta_r = beta_phi * phi_r + 0.0
            kr_per_m = kappa_r / ell
            tilt = math.hypot(beta, beta_r)
            dls30 = math.hypot(k_per_m, kr_per_m) * DEG_PER_RAD * DLS_COURSE_30M_M
            dls100 = math.hypot(k_per_m, kr_per_m) * DEG_PER_RAD * DLS_COURSE_100FT_M
            if abs(sin_t) < NEAR_VERTICAL_SIN:
                turn30 = turn100 = math.nan
                reasons.append(f"inclination_rad={inclination_rad:.4g}: turn rate undefined near "
                               "vertical (azimuth undefined); see right_curvature_per_m")
            else:
                turn30 = kr_per_m / sin_t * DEG_PER_RAD * DLS_COURSE_30M_M
                turn100 = kr_per_m / sin_t * DEG_PER_RAD * DLS_COURSE_100FT_M
            label = TOOLFACE_SUPERPOSITION_LABEL
            if self.gamma0 != 0.0 or self.gamma2 != 0.0:
                reasons.append("bit offsets G0/G2 act in the build plane only: the toolface "
                               "superposition assumes Gamma0 = Gamma2 = 0")
        psi = pi_c / ups
        mask, dynamic = self.point_flags(pi, pi_c, tilt, force_n, phi)
        flags = ValidityFlag(mask)
        if dynamic:
            reasons.extend(self.point_reasons(wob_n, pi, pi_c, tilt, force_n, phi))
        return Prediction(
            curvature_per_m=k_per_m,
            build_rate_deg_per_30m=rate30,
            build_rate_deg_per_100ft=rate100,
            dls_deg_per_30m=dls30,
            dls_deg_per_100ft=dls100,
            tendency=tendency_of(rate30, self.hold_band_deg_per_30m),
            bit_tilt_rad=-beta,
            penetration_inclination_rad=beta,
            overgauge=self.bit.overgauge0 + (2.0 / math.pi) * self.nu * tilt,
            region=region_of(kappa_phi, kappa_sin),
            flags=flags,
            reasons=tuple(reasons),
            curvature_per_newton_force=sol.curvature_per_newton_force,
            curvature_per_newton_wob=0.0 if pi <= self.gamma1 else dkappa_dpic / (ell * self.w_ell_n),
            dimensionless=DimensionlessNumbers(
                upsilon=ups, pi=pi, gamma1=self.gamma1, pi_c=pi_c, psi=psi, phi=phi,
                eta=self.eta, chi=self.chi, gamma0=self.gamma0, gamma2=self.gamma2,
                kappa=kappa, beta=beta, phi_build=phi_b, phi_right=phi_r, kappa_right=kappa_r,
                beta_right=beta_r),
            formulation=self.formulation,
            upper=self.upper,
            steering_toolface_rad=toolface_rad,
            build_curvature_per_m=k_per_m,
            right_curvature_per_m=kr_per_m,
            turn_rate_deg_per_30m=turn30,
            turn_rate_deg_per_100ft=turn100,
            curvature_toolface_rad=math.atan2(kr_per_m, k_per_m),
            right_penetration_inclination_rad=beta_r,
            bit_tilt_magnitude_rad=tilt,
            model_label=label,
            inclination_rad=inclination_rad,
        )

    def curvature_terms(self, wob_n: Any, inclination_rad: Any) -> CurvatureTerms:
        """(K_w, K_Phi): the build curvature at zero force and dK/dF, vectorised.

        K_b = K_w + K_Phi F_b and K_r = K_Phi F_r (docs/model.md §8). Floats in, floats out;
        arrays (which broadcast) in, arrays out. The arithmetic is :meth:`predict`'s, so
        ``K_w + K_Phi F`` reproduces its curvature to round-off.

        Raises:
            InvalidInputError: a non-finite or negative WOB, or an inclination outside
                [0, pi], naming the first offending index.
        """
        w = np.asarray(wob_n, dtype=np.float64)
        inc = np.asarray(inclination_rad, dtype=np.float64)
        for name, x, bad, allowed in (
            ("wob_n", w, ~(w >= 0.0) | np.isinf(w), "a finite number >= 0 N"),
            ("inclination_rad", inc, ~((inc >= 0.0) & (inc <= math.pi)), "[0, pi] rad"),
        ):
            if np.any(bad):
                idx = np.unravel_index(int(np.argmax(bad)), bad.shape) if bad.ndim else ()
                where = f"at index {tuple(int(i) for i in idx)}" if bad.ndim else ""
                raise InvalidInputError(name, float(x[idx]), allowed, where)
        pi = w / self.w_ell_n
        pi_c = np.maximum(pi - self.gamma1, 0.0)
        sin_t = np.sin(inc)
        t = self.terms
        m = factorise(t, self.eta, self.chi, pi_c, self.upsilon)
        kappa_w, _ = solve_factored(m, self.gamma2 + t.fw * sin_t, self.gamma0 + t.mw * sin_t)
        kappa_phi, _ = solve_factored(m, t.fr, t.mr)
        ell = self.length_m
        k_w = kappa_w / ell
        k_f = kappa_phi / (ell * self.w_ell_n)
        regime = pi > self.gamma1
        if k_w.ndim == 0:
            return CurvatureTerms(float(k_w), float(k_f), bool(regime))
        return CurvatureTerms(k_w, np.broadcast_to(k_f, k_w.shape).copy(), regime)

    def steer(self, wob_n: float, inclination_rad: float, target_dls_deg_per_30m: float,
              target_turn_deg_per_30m: float = math.nan) -> SteeringAdvice:
        """The command that reaches a target build rate (and turn rate), clamped to F_max.

        kappa is affine in Phi (docs/model.md §3): Phi* = (kappa_target - kappa_w)/kappa_Phi.
        With a turn target (deg/30 m, > 0 right) the 3D inverse of docs/model.md §8 gives the
        force magnitude and the toolface; NaN (the default) keeps the planar inverse and its
        signed force, bit-identical to it. Pass 0.0 for "build only, as a toolface command".

        Raises:
            InvalidInputError: for a non-finite target, or as :meth:`predict`.
        """
        return self.steer_from(self.predict(wob_n, 0.0, inclination_rad), target_dls_deg_per_30m,
                               target_turn_deg_per_30m)

    def steer_from(self, p: Prediction, target_dls_deg_per_30m: float,
                   target_turn_deg_per_30m: float = math.nan) -> SteeringAdvice:
        """As :meth:`steer`, from a prediction at the same WOB and inclination (any force).

        The curvature without force is K(F) - (dK/dF) F, so no second solve is needed.

        Raises:
            InvalidInputError: for a non-finite target build rate, or an infinite turn target.
        """
        target = _finite("target_dls_deg_per_30m", target_dls_deg_per_30m)
        if math.isinf(target_turn_deg_per_30m):
            raise InvalidInputError("target_turn_deg_per_30m", target_turn_deg_per_30m,
                                    "a finite number or NaN (planar)")
        k_f = p.curvature_per_newton_force
        if math.isnan(p.steering_toolface_rad):
            k_w = p.curvature_per_m - k_f * p.dimensionless.phi * self.w_ell_n
        else:
            k_w = p.curvature_per_m - k_f * p.dimensionless.phi_build * self.w_ell_n
        fmax = self.force_max_n
        inv = planar_inverse(k_w, k_f, fmax, target)
        lo30, hi30 = inv.achievable_min_deg_per_30m, inv.achievable_max_deg_per_30m
        flags = p.flags & ~ValidityFlag.FORCE_BEYOND_LIMIT
        reasons = [r for r in p.reasons if not r.startswith("force_n=")]
        if not math.isnan(target_turn_deg_per_30m):
            return self._steer_3d(p, k_w, k_f, target, target_turn_deg_per_30m, lo30, hi30,
                                  flags, reasons)
        if inv.clamped:
            flags |= ValidityFlag.TARGET_UNREACHABLE
            reasons.append(clamp_reason(target, lo30, hi30, fmax))
        return SteeringAdvice(
            force_n=inv.force_n, unclamped_force_n=inv.unclamped_force_n, clamped=inv.clamped,
            target_dls_deg_per_30m=target, achieved_dls_deg_per_30m=inv.achieved_dls_deg_per_30m,
            achievable_min_deg_per_30m=lo30, achievable_max_deg_per_30m=hi30,
            flags=flags, reasons=tuple(reasons), build_force_n=inv.force_n,
        )

    def _steer_3d(self, p: Prediction, k_w: float, k_f: float, target: float, turn: float,
                  lo30: float, hi30: float, flags: ValidityFlag, reasons: list[str]) -> SteeringAdvice:
        """The 3D inverse of docs/model.md §8 for :meth:`steer_from`."""
        inc = p.inclination_rad
        sin_t = math.sin(inc)
        kb_target = dls_deg_per_30m_to_curvature(target)
        kr_target = float(turn_rate_target_curvature(turn, inc))
        if abs(sin_t) < NEAR_VERTICAL_SIN:
            reasons.append(f"target_turn_deg_per_30m={turn:.4g} at inclination_rad={inc:.4g}: "
                           "azimuth undefined near vertical, right curvature target taken as 0")
        sol = invert_toolface(kb_target, kr_target, k_w, k_f, self.force_max_n)
        to30 = DEG_PER_RAD * DLS_COURSE_30M_M
        kb = k_w + k_f * sol.build_n
        kr = k_f * sol.right_n
        achieved_turn = math.nan if abs(sin_t) < NEAR_VERTICAL_SIN else kr / sin_t * to30
        if sol.clamped:
            flags |= ValidityFlag.TARGET_UNREACHABLE
            reasons.append(
                f"target build {target:.4g} / turn {turn:.4g} deg/30 m needs "
                f"{sol.unclamped_force_n:.6g} N > {self.force_max_n:.6g} N: force clamped at "
                f"toolface {math.degrees(sol.toolface_rad):.1f} deg, closest achievable build "
                f"{kb * to30:.4g} / turn {achieved_turn:.4g} deg/30 m")
        return SteeringAdvice(
            force_n=sol.force_n, unclamped_force_n=sol.unclamped_force_n, clamped=sol.clamped,
            target_dls_deg_per_30m=target, achieved_dls_deg_per_30m=kb * to30,
            achievable_min_deg_per_30m=lo30, achievable_max_deg_per_30m=hi30,
            flags=flags, reasons=tuple(reasons), toolface_rad=sol.toolface_rad,
            build_force_n=sol.build_n, right_force_n=sol.right_n, target_turn_deg_per_30m=turn,
            achieved_turn_deg_per_30m=achieved_turn, model_label=TOOLFACE_SUPERPOSITION_LABEL,
        )


class PlanarInverse(NamedTuple):
    """The planar inverse at one or many points (floats or arrays): see :func:`planar_inverse`."""

    achievable_min_deg_per_30m: Any
    achievable_max_deg_per_30m: Any
    unclamped_force_n: Any
    force_n: Any
    clamped: Any
    achieved_dls_deg_per_30m: Any


def planar_inverse(k_w: Any, k_f: Any, force_max_n: float, target_deg_per_30m: float) -> PlanarInverse:
    """The force that reaches a target build rate, clamped to +/- ``force_max_n``; floats or arrays.

    K = K_w + K_Phi F is affine in the force (docs/model.md §3): F* = (K_target - K_w)/K_Phi.
    With K_Phi = 0 the unclamped force is 0 when K_w is the target, else infinite toward it.
    """
    to30 = DEG_PER_RAD * DLS_COURSE_30M_M
    end_a = (k_w - k_f * force_max_n) * to30
    end_b = (k_w + k_f * force_max_n) * to30
    swap = end_b < end_a
    k_target = dls_deg_per_30m_to_curvature(target_deg_per_30m)
    toward = k_target - k_w
    toward_inf: Any
    if ops.is_array(toward):
        toward_inf = np.where(toward == 0.0, 0.0, np.copysign(math.inf, toward))
    else:
        toward_inf = 0.0 if toward == 0.0 else math.copysign(math.inf, toward)
    raw = ops.divide(toward, k_f, toward_inf)
    force = ops.clip(raw, -force_max_n, force_max_n)
    return PlanarInverse(ops.where(swap, end_b, end_a), ops.where(swap, end_a, end_b), raw, force,
                         force != raw, (k_w + k_f * force) * to30)


def clamp_reason(target_deg_per_30m: float, low_deg_per_30m: float, high_deg_per_30m: float,
                 force_max_n: float) -> str:
    """Why the planar inverse clamped its force."""
    return (f"target_dls_deg_per_30m={target_deg_per_30m:.4g} outside achievable "
            f"[{low_deg_per_30m:.4g}, {high_deg_per_30m:.4g}] at +/-{force_max_n:.6g} N: force clamped")


def static_reasons(model: StationaryModel) -> tuple[str, ...]:
    """The reasons every prediction of ``model`` carries (geometry out of range, short k1)."""
    return model._static_reasons
