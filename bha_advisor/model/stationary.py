"""The dimensionless stationary solve (docs/model.md §3), vectorised over operating points.

``solve_dimensionless`` validates its inputs once, then evaluates the 2x2 system in
cache-sized blocks so that a million operating points stay close to numpy's memory roofline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ..errors import InvalidInputError
from .coefficients import Formulation, MatrixTerms, Num, UpperCondition, check_options, matrix_terms

GEOMETRY_SUM_TOLERANCE = 1e-9  # |k1+k2+k3+k4 - 1| allowed (dimensionless)
ACTUATOR_POSITION_TOLERANCE = 1e-12  # slack on k4 <= Lambda <= k4+k3 (dimensionless)
BLOCK_SIZE = 8192  # elements per block: ~64 KiB per float64 temporary, fits L2

_ARG_NAMES = (
    "k1", "k2", "k3", "k4", "lam", "eta", "chi", "pi_c", "upsilon", "phi", "theta_m",
    "gamma0", "gamma2",
)


@dataclass(frozen=True)
class StationarySolution:
    """Dimensionless stationary solution.

    Attributes:
        kappa: Dimensionless borehole curvature K*ell (> 0 builds).
        beta: Penetration inclination on the bit axis (rad).
    """

    kappa: Any
    beta: Any

    @property
    def psi(self) -> Any:
        """Bit tilt psi = -beta (rad)."""
        return -self.beta


class Factorisation(NamedTuple):
    """The 2x2 matrix of docs/model.md §3 at one (or each) operating point, and its determinant.

    One factorisation serves every right-hand side: the solution, and the per-unit responses
    to Phi, sin(theta_m) and Pi_c (Cramer's rule, :func:`solve_factored`).
    """

    mbb: Num  # Upsilon Fb - eta Pi_c
    mbk: Num  # Upsilon bk (0.0 exactly in the triangular cases)
    mkb: Num  # Upsilon Mb
    mkk: Num  # Upsilon kk - chi Pi_c
    det: Num  # Mbb Mkk - Mbk Mkb (> 0 for physical inputs)


def factorise(terms: MatrixTerms, eta: Num, chi: Num, pi_c: Num, upsilon: Num) -> Factorisation:
    """The matrix of the stationary system; inputs trusted, floats or arrays.

    In-place updates touch only fresh temporaries, never an argument or a term.
    """
    a = upsilon * terms.fb
    a -= eta * pi_c  # Mbb
    c = upsilon * terms.mb  # Mkb
    d = upsilon * terms.kk
    d -= chi * pi_c  # Mkk
    bk = terms.bk
    det = a * d
    if isinstance(bk, float) and bk == 0.0:
        # Mbk = 0 (consistent blocked, or no first stabilizer blocked): a*d - 0*c == a*d.
        return Factorisation(a, 0.0, c, d, det)
    b = upsilon * bk  # Mbk
    det -= b * c
    return Factorisation(a, b, c, d, det)


def solve_factored(m: Factorisation, nb: Num, nk: Num,
                   out: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[Num, Num]:
    """(kappa, beta) = M^-1 (nb, nk) by Cramer's rule; floats or arrays.

    The same arithmetic for floats and arrays, so that the vectorised solve equals the scalar
    prediction bit for bit. ``nb`` and ``nk`` are not modified. With ``out`` (two arrays of
    the broadcast shape) the results are written there.
    """
    if out is None:
        kappa = m.mbb * nk
        beta = m.mkk * nb
    else:
        kappa = np.multiply(m.mbb, nk, out=out[0])
        beta = np.multiply(m.mkk, nb, out=out[1])
    kappa -= m.mkb * nb
    kappa /= m.det
    b = m.mbk
    if not (isinstance(b, float) and b == 0.0):
        beta -= b * nk
    beta /= m.det
    return kappa, beta


def solve_core(
    terms: MatrixTerms, eta: Num, chi: Num, pi_c: Num, upsilon: Num, phi: Num, sin_theta: Num,
    gamma0: Num = 0.0, gamma2: Num = 0.0, out: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[Num, Num]:
    """Solve the 2x2 system for (kappa, beta); inputs trusted, floats or arrays.

    The arithmetic of :meth:`StationaryModel.predict` (one :func:`factorise`, then
    :func:`solve_factored`), so both give the same bits for the same inputs (up to the sign
    of an exact zero: Gamma terms equal to 0.0 are not added).
    """
    m = factorise(terms, eta, chi, pi_c, upsilon)
    nb = terms.fw * sin_theta
    nk = terms.mw * sin_theta
    if not (isinstance(gamma2, float) and gamma2 == 0.0):
        nb += gamma2
    if not (isinstance(gamma0, float) and gamma0 == 0.0):
        nk += gamma0
    nb += terms.fr * phi
    nk += terms.mr * phi
    return solve_factored(m, nb, nk, out)


def _first_bad(name: str, x: np.ndarray, bad: np.ndarray, allowed: str, detail: str = "",
               offset: int = 0) -> None:
    """Raise for the first element where ``bad`` holds (no-op if none)."""
    if np.any(bad):
        if bad.ndim:
            raw_idx = np.unravel_index(int(np.argmax(bad)), bad.shape)
            value = float(np.broadcast_to(x, bad.shape)[raw_idx])
            idx = tuple(int(i) for i in raw_idx)
            if offset:
                idx = (idx[0] + offset,)
            detail = f"{detail} at index {idx}".strip()
        else:
            value = float(x)
        raise InvalidInputError(name, value, allowed, detail)


def _is_finite_fast(x: np.ndarray) -> bool:
    """True when x has no NaN/inf: one single-threaded sum instead of an elementwise mask.

    The sum of x is finite iff every element is, except that a sum beyond ~1.8e308
    overflows; that rare case falls back to the exact elementwise test. (Not a BLAS dot
    product: faster on an idle machine, but its threads stall on a loaded one.)
    """
    flat = x.reshape(-1)
    with np.errstate(over="ignore", invalid="ignore"):
        if math.isfinite(float(np.add.reduce(flat))):
            return True
    return bool(np.isfinite(flat).all())


def validate_dimensionless(args: dict[str, np.ndarray], first_stabilizer: bool) -> None:
    """Elementwise rules that need no arithmetic between arguments (of those present).

    Every input finite; k_i >= 0; k1 > 0 with a first stabilizer; eta, chi, Pi_c >= 0;
    Upsilon > 0. The geometry identities are checked by :func:`validate_geometry`.

    Raises:
        InvalidInputError: naming the first offending field, value and index.
    """
    for name, x in args.items():
        if not _is_finite_fast(x):
            _first_bad(name, x, ~np.isfinite(x), "a finite number")
    for name in ("k1", "k2", "k3", "k4", "eta", "chi", "pi_c"):
        y = args.get(name)
        if y is not None and float(np.min(y)) < 0.0:
            _first_bad(name, y, y < 0.0, ">= 0", "negative length" if name[0] == "k" else "")
    k1 = args.get("k1")
    if k1 is not None and first_stabilizer and float(np.min(k1)) <= 0.0:
        _first_bad("k1", k1, k1 <= 0.0, "> 0 with a first stabilizer", "first_stabilizer=True")
    ups = args.get("upsilon")
    if ups is not None and float(np.min(ups)) <= 0.0:
        _first_bad("upsilon", ups, ups <= 0.0, "> 0 (stiffness EI/(w ell^3))")


def validate_geometry(k1: Num, k2: Num, k3: Num, k4: Num, lam: Num, offset: int = 0) -> None:
    """k1+k2+k3+k4 = 1 (to GEOMETRY_SUM_TOLERANCE) and k4 <= Lambda <= k4+k3.

    Takes floats or equally shaped flat blocks (``offset`` = index of the block's first
    element, for the message).

    Raises:
        InvalidInputError: naming the identity, the value and the index.
    """
    upper_bearing = k3 + k4
    total = k1 + k2
    total += upper_bearing
    if not (1.0 - GEOMETRY_SUM_TOLERANCE <= float(np.min(total))
            and float(np.max(total)) <= 1.0 + GEOMETRY_SUM_TOLERANCE):
        total = np.asarray(total)
        _first_bad("k1+k2+k3+k4", total, np.abs(total - 1.0) > GEOMETRY_SUM_TOLERANCE, "1 (to 1e-9)",
                   offset=offset)
    lo = lam - k4
    if float(np.min(lo)) < -ACTUATOR_POSITION_TOLERANCE:
        _first_bad("lam", np.asarray(lam), np.asarray(lo) < -ACTUATOR_POSITION_TOLERANCE,
                   "[k4, k4+k3]", "actuator above the upper housing bearing", offset)
    upper_bearing -= lam
    if float(np.min(upper_bearing)) < -ACTUATOR_POSITION_TOLERANCE:
        _first_bad("lam", np.asarray(lam), np.asarray(upper_bearing) < -ACTUATOR_POSITION_TOLERANCE,
                   "[k4, k4+k3]", "actuator below the lower housing bearing", offset)


def solve_dimensionless(
    k1: Any, k2: Any, k3: Any, k4: Any, lam: Any, eta: Any, chi: Any, pi_c: Any,
    upsilon: Any, phi: Any, theta_m: Any, *, gamma0: Any = 0.0, gamma2: Any = 0.0,
    upper: str = "blocked", first_stabilizer: bool = True, formulation: str = "consistent",
    sin_theta_m: Any = None, out: tuple[np.ndarray, np.ndarray] | None = None,
) -> StationarySolution:
    """Stationary borehole curvature and penetration inclination (docs/model.md §3).

    Every numeric argument broadcasts as a numpy array. Scalars in give floats out.

    Args:
        k1, k2, k3, k4: Dimensionless segment lengths lambda_i/ell (sum 1).
        lam: Dimensionless actuator position Lambda in [k4, k4+k3].
        eta, chi: Lateral and angular steering resistances (>= 0).
        pi_c: Pi_c = Pi - Gamma1, WOB taken by cutting (>= 0).
        upsilon: Dimensionless stiffness EI/(w ell^3) (> 0).
        phi: Dimensionless actuator force F/(w ell), > 0 toward the low side.
        theta_m: BHA chord inclination from vertical (rad); None when ``sin_theta_m`` is given.
        gamma0, gamma2: Bit-rock offsets Gamma0, Gamma2 (0 in the thesis).
        upper: "blocked" or "free" upper-stabilizer rotation.
        first_stabilizer: Whether the first (near-bit) stabilizer exists.
        formulation: "consistent" (default) or "thesis" (printed closed forms).
        sin_theta_m: sin(theta_m) in [-1, 1], when the caller has it (saves the sine, about
            a third of the time); give it or ``theta_m``, not both.
        out: Two float64 arrays of the broadcast shape, C-contiguous, to receive kappa and
            beta (a batch caller reuses them: no fresh memory to fault in). Array inputs only.

    Returns:
        A StationarySolution with ``kappa``, ``beta`` and ``psi``.

    Exactness: the scalar solve (floats in) and the array path run the same IEEE operations
    in the same order, so their results are bit-identical (signs of zero included).

    Raises:
        InvalidInputError: naming the field, the value and the allowed range, for a
            non-finite input, invalid geometry or a negative resistance/stiffness/WOB.
            The same error (field, index, value) for floats and arrays.
    """
    form, up, first = check_options(formulation, upper, first_stabilizer)
    if (theta_m is None) == (sin_theta_m is None):
        raise InvalidInputError("theta_m", theta_m, "a number or None, with sin_theta_m the other",
                                "give exactly one of theta_m and sin_theta_m")
    given_sin = sin_theta_m is not None
    names = _ARG_NAMES if not given_sin else (*_ARG_NAMES[:10], "sin_theta_m", *_ARG_NAMES[11:])
    raw = (k1, k2, k3, k4, lam, eta, chi, pi_c, upsilon, phi,
           sin_theta_m if given_sin else theta_m, gamma0, gamma2)
    arrays = {n: np.asarray(v, dtype=np.float64) for n, v in zip(names, raw, strict=True)}
    shape = np.broadcast_shapes(*(a.shape for a in arrays.values()))
    if shape == ():
        if out is not None:
            raise InvalidInputError("out", "given", "None for scalar inputs (floats are returned)")
        validate_dimensionless(arrays, first)
        v = [float(a) for a in arrays.values()]
        validate_geometry(v[0], v[1], v[2], v[3], v[4])
        terms = matrix_terms(v[0], v[1], v[2], v[3], v[4], up, first, form)
        kappa, beta = solve_core(terms, v[5], v[6], v[7], v[8], v[9],
                                 v[10] if given_sin else math.sin(v[10]), v[11], v[12])
        return StationarySolution(kappa=float(kappa), beta=float(beta))
    return _solve_blocked(arrays, shape, up, first, form, given_sin, out)


# Inputs with a lower bound, checked by one min reduction each: (index, bound, strict).
_LOWER_BOUNDS = ((0, 0.0, False), (1, 0.0, False), (2, 0.0, False), (3, 0.0, False),
                 (5, 0.0, False), (6, 0.0, False), (7, 0.0, False), (8, 0.0, True))


def _signs_ok(b: list[Any], first_stabilizer: bool, given_sin: bool) -> bool:
    """The sign rules, one reduction per array input (NaN fails, -inf fails).

    False sends the caller to the exact, message-naming validation; +inf is caught by the
    finiteness of the outputs (a non-finite input always gives a non-finite kappa or beta).
    """
    for i, bound, strict in _LOWER_BOUNDS:
        x = b[i]
        if isinstance(x, np.ndarray):
            lo = float(x.min())
            if not (lo > bound if strict or (i == 0 and first_stabilizer) else lo >= bound):
                return False
    s = b[10]
    if given_sin and isinstance(s, np.ndarray):
        return bool(s.min() >= -1.0) and bool(s.max() <= 1.0)
    return True


Geometry = tuple[float, float, float, float, float]  # k1, k2, k3, k4, Lambda


MIN_RUN = 1024  # points: a shorter leading run of one assembly is solved as varying geometry


def _geometry_run(g: list[Any], length: int) -> tuple[Geometry | None, int]:
    """The assembly of the block's leading run and the run's length (<= length).

    (None, 0) when the geometry varies from point to point (or the run is shorter than
    MIN_RUN). Exact: every element of the run equals the first, for each of k1..k4, Lambda.
    """
    out = []
    run = length
    for x in g:
        if isinstance(x, np.ndarray):
            first = float(x[0])
            if x[-1] != first or not (x.min() == first == x.max()):  # x[-1]: a cheap first test
                if length < 2 or x[1] != first:
                    return None, 0
                run = min(run, int(np.argmax(x != first)))  # the first point of another value
                if run < MIN_RUN:
                    return None, 0
            out.append(first)
        else:
            out.append(x)
    return (out[0], out[1], out[2], out[3], out[4]), run


def _flat_outputs(arrays: dict[str, np.ndarray], shape: tuple[int, ...],
                  out: tuple[np.ndarray, np.ndarray] | None) -> tuple[np.ndarray, np.ndarray]:
    """Flat (kappa, beta) to write: fresh arrays, or views of the checked ``out`` arrays."""
    if out is None:
        size = math.prod(shape)
        return np.empty(size), np.empty(size)
    for name, o in zip(("out[0]", "out[1]"), out, strict=True):
        if not (isinstance(o, np.ndarray) and o.shape == shape and o.dtype == np.float64
                and o.flags.c_contiguous and o.flags.writeable):
            raise InvalidInputError(name, getattr(o, "shape", o), f"a writeable C-contiguous "
                                    f"float64 array of shape {shape}")
    if np.may_share_memory(out[0], out[1]) or any(np.may_share_memory(o, a) for o in out
                                                   for a in arrays.values()):
        raise InvalidInputError("out", "overlapping arrays", "two arrays sharing no memory "
                                "with each other or with an input")
    return out[0].reshape(-1), out[1].reshape(-1)


def _solve_blocked(
    arrays: dict[str, np.ndarray], shape: tuple[int, ...], upper: UpperCondition,
    first_stabilizer: bool, formulation: Formulation, given_sin: bool,
    out: tuple[np.ndarray, np.ndarray] | None = None,
) -> StationarySolution:
    """The vectorised solve in cache-sized blocks, with a validation that reads each input once.

    Each block is checked while in cache: one reduction per input (signs), the geometry
    identities; then the outputs for finiteness (a non-finite input always gives a non-finite
    kappa or beta). Only a failure runs the exact validation of every input, which names the
    first offending field and index. A block whose geometry is one assembly (each
    of k1..k4, Lambda constant) reuses that assembly's terms; a block is cut where a run of
    one assembly ends, so runs of any length keep that saving.
    """
    size = math.prod(shape)
    scalars = {n: a for n, a in arrays.items() if a.ndim == 0}
    validate_dimensionless(scalars, first_stabilizer)
    if given_sin and "sin_theta_m" in scalars and not abs(float(scalars["sin_theta_m"])) <= 1.0:
        raise InvalidInputError("sin_theta_m", float(scalars["sin_theta_m"]), "[-1, 1]")
    flat: list[Any] = []
    for a in arrays.values():
        if a.ndim == 0:
            flat.append(float(a))  # scalars stay scalars: no broadcast copy, cheaper ops
        elif a.shape == shape:
            flat.append(a.reshape(-1))
        else:
            flat.append(np.broadcast_to(a, shape).reshape(-1))
    kappa, beta = _flat_outputs(arrays, shape, out)
    cached_key: Geometry | None = None
    cached_terms: MatrixTerms | None = None
    validated = False  # the exact validation of everything ran (and passed)

    def validate_all() -> None:
        nonlocal validated
        if not validated:
            validate_dimensionless(arrays, first_stabilizer)
            if given_sin:
                s = arrays["sin_theta_m"]
                _first_bad("sin_theta_m", s, ~(np.abs(s) <= 1.0), "[-1, 1]")
            validated = True

    # A bad input is refused when its block is checked; until then a NaN/inf flows through
    # the arithmetic without floating-point warnings.
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        start = 0
        while start < size:
            stop = min(start + BLOCK_SIZE, size)
            key, run = _geometry_run([v[start:stop] if isinstance(v, np.ndarray) else v
                                      for v in flat[:5]], stop - start)
            if key is not None:
                stop = start + run  # one assembly up to here: the next block starts the next
            b = [v[start:stop] if isinstance(v, np.ndarray) else v for v in flat]
            if not _signs_ok(b, first_stabilizer, given_sin):
                validate_all()
            if key is not None:
                if key != cached_key or cached_terms is None:
                    try:
                        validate_geometry(*key)
                    except InvalidInputError:
                        validate_all()  # a non-finite input is named first, as the exact validation does
                        # then the first offending index, as for varying geometry
                        validate_geometry(b[0], b[1], b[2], b[3], b[4], offset=start)
                        raise
                    cached_terms = matrix_terms(key[0], key[1], key[2], key[3], key[4], upper,
                                                first_stabilizer, formulation)
                    cached_key = key
                terms = cached_terms
            else:
                try:
                    validate_geometry(b[0], b[1], b[2], b[3], b[4], offset=start)
                except InvalidInputError:
                    validate_all()
                    raise
                terms = matrix_terms(b[0], b[1], b[2], b[3], b[4], upper, first_stabilizer, formulation)
            s = b[10] if given_sin else (np.sin(b[10]) if isinstance(b[10], np.ndarray) else math.sin(b[10]))
            solve_core(terms, b[5], b[6], b[7], b[8], b[9], s, b[11], b[12],
                       out=(kappa[start:stop], beta[start:stop]))
            start = stop
    if not (_is_finite_fast(kappa) and _is_finite_fast(beta)):
        validate_all()  # names a non-finite input; finite inputs (det = 0) keep the result
    if out is not None:
        return StationarySolution(kappa=out[0], beta=out[1])
    return StationarySolution(kappa=kappa.reshape(shape), beta=beta.reshape(shape))


# -- operators that take floats or arrays -------------------------------------------------------
# One evaluation serves a single operating point (floats: the node, where a one-element array
# costs several times the scalar path) and a column of them (numpy arrays: a replay). The
# arithmetic operators already work on both; these cover the functions that do not.

def is_array(x: Any) -> bool:
    """Whether ``x`` is a numpy array (else a float)."""
    return isinstance(x, _ARRAY)


# Each helper tests ``isinstance(x, _ARRAY)`` itself rather than calling is_array: the float
# path runs once per operation of every advisory the node makes, where a Python call costs
# as much as the operation.
_ARRAY = np.ndarray


def sin(x: Num) -> Num:
    return np.sin(x) if isinstance(x, _ARRAY) else math.sin(x)


def cos(x: Num) -> Num:
    return np.cos(x) if isinstance(x, _ARRAY) else math.cos(x)


def sqrt(x: Num) -> Num:
    return np.sqrt(x) if isinstance(x, _ARRAY) else math.sqrt(x)


def hypot(a: Num, b: Num) -> Num:
    return np.hypot(a, b) if isinstance(a, _ARRAY) or isinstance(b, _ARRAY) else math.hypot(a, b)


def atan2(a: Num, b: Num) -> Num:
    return np.arctan2(a, b) if isinstance(a, _ARRAY) or isinstance(b, _ARRAY) else math.atan2(a, b)


def absolute(x: Num) -> Num:
    return np.abs(x) if isinstance(x, _ARRAY) else abs(x)


def isnan(x: Num) -> Num:
    return np.isnan(x) if isinstance(x, _ARRAY) else math.isnan(x)


def isfinite(x: Num) -> Num:
    return np.isfinite(x) if isinstance(x, _ARRAY) else math.isfinite(x)


def where(cond: Any, a: Any, b: Any) -> Any:
    """``a`` where ``cond`` holds, else ``b`` (a bool: one of them, unevaluated beyond that)."""
    if isinstance(cond, _ARRAY):
        return np.where(cond, a, b)
    return a if cond else b


def clip(x: Num, low: float, high: float) -> Num:
    """``min(max(x, low), high)``; NaN stays NaN."""
    if isinstance(x, _ARRAY):
        return np.minimum(np.maximum(x, low), high)
    return min(max(x, low), high)


def maximum(x: Num, low: Num) -> Num:
    """``max(x, low)`` elementwise."""
    if isinstance(x, _ARRAY) or isinstance(low, _ARRAY):
        return np.maximum(x, low)
    return max(x, low)


def outside(x: Num, low: float, high: float) -> Num:
    """Whether ``x`` is outside [low, high] (NaN is outside)."""
    if isinstance(x, _ARRAY):
        return ~((low <= x) & (x <= high))
    return not low <= x <= high


def divide(a: Num, b: Num, when_zero: Num) -> Num:
    """``a / b``, or ``when_zero`` where ``b`` is 0 (a float division by 0 raises)."""
    if isinstance(a, _ARRAY) or isinstance(b, _ARRAY):
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(b == 0.0, when_zero, a / np.where(b == 0.0, 1.0, b))
    return when_zero if b == 0.0 else a / b


def logical_not(x: Any) -> Any:
    return ~x if isinstance(x, _ARRAY) else not x
