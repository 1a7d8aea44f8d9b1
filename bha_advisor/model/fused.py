"""The fused vectorised stationary solve: one compiled pass per block (optional numba).

:func:`bha_advisor.model.stationary.solve_dimensionless` spends most of its numpy time in ~50
array passes (temporaries written and re-read, one ufunc call each) and in the validation's
reductions. This module compiles the same per-point arithmetic into one loop with numba, so
each input is read once and each output written once, the validation is done in the same
pass, and only ``sin`` (the C library's, as ``np.sin`` and ``math.sin`` call) remains as a
cost of its own.

Exactness: the loop performs, point by point, the same IEEE-754 double operations in the
same order as :func:`~bha_advisor.model.coefficients.matrix_terms`,
:func:`~bha_advisor.model.stationary.factorise` and
:func:`~bha_advisor.model.stationary.solve_core` (numba compiles without ``fastmath``: no
reassociation, no fused multiply-add contraction, no reciprocal division), so its results
equal the numpy path's bit for bit (``tests/test_fused.py`` checks every case). The checks
are those of ``validate_dimensionless`` and ``validate_geometry``, written as the same
comparisons; a point that fails any of them sends the caller back to the numpy path, which
raises the error naming the field, the index and the value exactly as before.

numba is optional (the ``fast`` extra, also in ``test``): ``stationary`` imports this module
only when numba is installed and an array is large enough to pay for it; otherwise the numpy
path runs alone. The first call in a process compiles the kernel once for every case (6-10 s
on this 2-core machine), or loads it from numba's on-disk cache (``cache=True``, beside this
file) in well under a second.
"""

from __future__ import annotations

import math
from typing import Any

import numba  # optional (the fast extra): stationary imports this module only when installed
import numpy as np

KERNEL_BLOCK = 128  # points per block: the 16-row scratch block (16 KiB) stays in L1

# Cases of the matrix terms (docs/model.md §3), as the numpy path branches on them.
CASE_BLOCKED_CONSISTENT = 0  # first stabilizer, upper blocked, consistent formulation
CASE_BLOCKED_THESIS = 1
CASE_FREE_CONSISTENT = 2
CASE_FREE_THESIS = 3
CASE_NO_FIRST_BLOCKED = 4  # no first stabilizer (both formulations coincide)
CASE_NO_FIRST_FREE = 5


def case_of(upper: str, first_stabilizer: bool, formulation: str) -> int:
    """The kernel's case number for one (upper, first stabilizer, formulation)."""
    if not first_stabilizer:
        return CASE_NO_FIRST_BLOCKED if upper == "blocked" else CASE_NO_FIRST_FREE
    if upper == "blocked":
        return CASE_BLOCKED_THESIS if formulation == "thesis" else CASE_BLOCKED_CONSISTENT
    return CASE_FREE_THESIS if formulation == "thesis" else CASE_FREE_CONSISTENT


# Rows of the kernel's scratch block: the 13 inputs (copied, or a scalar filled once), then
# sin(theta_m), kappa and beta. Every inner loop addresses this one array at constant row
# offsets, which lets the compiler vectorise it (no aliasing to check between arguments).
_ROW_THETA, _ROW_SIN, _ROW_KAPPA, _ROW_BETA, _ROWS = 10, 13, 14, 15, 16


def _terms_first(case: int, k1: float, k2: float, k3: float, k4: float,
                 lam: float) -> tuple[float, float, float, float, float, float, float, float]:
    """matrix_terms with a first stabilizer, operation for operation (fb, bk, mb, kk, fw, fr, mw, mr)."""
    r = 1.0 / k1
    q = lam - k4
    p = q - k3
    p = p * q
    bk = 0.0
    if case == CASE_BLOCKED_CONSISTENT or case == CASE_BLOCKED_THESIS:
        t = lam + k4
        t = t - k2
        t = t * p
        t = t / (k1 - 1.0)
        fb = k1 + 1.0
        fb = fb * -3.0
        fb = fb * r
        fb = fb * r
        if case == CASE_BLOCKED_THESIS:
            bk = 1.5 * r
            bk = bk * r
            kk = -1.5 * r
        else:
            kk = -1.0
        mb = 3.0 * r
        mb = mb + 1.0
        fw = 2.0 * k1
        fw = fw + 3.0
        fw = fw - r
        fw = fw * 0.125
        fr = -1.5 * t
        fr = fr * r
        mw = -0.125 * k1
        mw = mw + 1.0 / 24.0
        return fb, bk, mb, kk, fw, fr, mw, 0.5 * t
    d = r / (k1 - 4.0)
    t = 2.0 * k4
    t = t + k3
    t = t + lam
    t = t * p
    t = t / ((k1 - 1.0) * (k1 - 4.0))
    if case == CASE_FREE_THESIS:
        bk = 6.0 * (k1 - 1.0)
        bk = bk * d
        bk = bk * r
        kk = 3.0 * (2.0 - k1)
        kk = kk * d
    else:
        bk = 3.0 * (1.0 - k1)
        bk = bk * d
        kk = 3.0 / (k1 - 4.0)
    fb = 6.0 * (k1 + 2.0)
    fb = fb * d
    fb = fb * r
    fw = k1 - 1.0
    fw = fw * k1
    fw = fw - 9.0
    fw = fw * k1
    fw = fw + 3.0
    fw = fw * (0.25 * d)
    fr = 3.0 * t
    fr = fr * r
    mw = k1 - 3.0
    mw = mw * k1
    mw = mw + 1.0
    mw = mw / (16.0 - 4.0 * k1)
    return fb, bk, -12.0 * d, kk, fw, fr, mw, -t


def _terms_no_first(case: int, k3: float, k4: float,
                    lam: float) -> tuple[float, float, float, float, float, float, float, float]:
    """matrix_terms without a first stabilizer (table_c1), operation for operation."""
    p = (lam - k4) * (lam - k3 - k4)  # housing_product
    if case == CASE_NO_FIRST_BLOCKED:
        fr = -p * (2.0 * lam + 2.0 * k3 + 4.0 * k4 - 3.0)
        mr = p * (lam + k3 + 2.0 * k4 - 1.0)
        return -6.0, 0.0, 4.0, -1.0, 0.5, fr, -1.0 / 12.0, mr
    q = lam + k3 + 2.0 * k4
    return -3.0, 1.5, 3.0, -1.5, 5.0 / 8.0, -p * q / 2.0, -1.0 / 8.0, p * q / 2.0


def _solve_point(fb: float, bk: float, mb: float, kk: float, fw: float, fr: float, mw: float,
                 mr: float, has_bk: bool, eta: float, chi: float, pi_c: float, ups: float,
                 phi: float, s: float, g0: float, g2: float, add_g0: bool,
                 add_g2: bool) -> tuple[float, float]:
    """factorise + solve_core + solve_factored at one point, operation for operation.

    ``has_bk`` is False where the numpy path's Mbk is the float 0.0 (not subtracted);
    ``add_g0``/``add_g2`` are False where its Gamma is the float 0.0 (not added).
    """
    mbb = ups * fb
    mbb = mbb - eta * pi_c
    mkb = ups * mb
    mkk = ups * kk
    mkk = mkk - chi * pi_c
    det = mbb * mkk
    mbk = ups * bk
    det = det - mbk * mkb if has_bk else det
    nb = fw * s
    nk = mw * s
    nb = nb + g2 if add_g2 else nb
    nk = nk + g0 if add_g0 else nk
    nb = nb + fr * phi
    nk = nk + mr * phi
    kappa = mbb * nk
    beta = mkk * nb
    kappa = kappa - mkb * nb
    kappa = kappa / det
    beta = beta - mbk * nk if has_bk else beta
    beta = beta / det
    return kappa, beta


def _bad_points(buf: Any, m: int, first_stabilizer: bool, given_sin: bool, sum_tol: float,
                pos_tol: float) -> int:
    """How many of the block's m points fail a rule of validate_dimensionless/validate_geometry.

    The same comparisons (NaN fails each); branch-free so that it vectorises.
    """
    lo_k1 = 1.0 if first_stabilizer else 0.0  # k1 > 0 vs k1 >= 0, as one test below
    sin_bound = 1.0 if given_sin else math.inf
    bad = 0
    for i in range(m):
        fin = 0.0
        for j in range(13):
            fin += buf[j, i] - buf[j, i]  # 0 for every finite input, NaN otherwise
        k1, k2, k3, k4, lam = buf[0, i], buf[1, i], buf[2, i], buf[3, i], buf[4, i]
        upper_bearing = k3 + k4
        total = k1 + k2
        total = total + upper_bearing
        ok = ((fin == 0.0) & (k1 >= 0.0) & ((k1 > 0.0) | (lo_k1 == 0.0)) & (k2 >= 0.0)
              & (k3 >= 0.0) & (k4 >= 0.0) & (buf[5, i] >= 0.0) & (buf[6, i] >= 0.0)
              & (buf[7, i] >= 0.0) & (buf[8, i] > 0.0) & (abs(buf[_ROW_SIN, i]) <= sin_bound)
              & (1.0 - sum_tol <= total) & (total <= 1.0 + sum_tol)
              & (lam - k4 >= -pos_tol) & (upper_bearing - lam >= -pos_tol))
        bad += 0 if ok else 1
    return bad


def _solve_rows(case: int, buf: Any, m: int, add_g0: bool, add_g2: bool) -> None:
    """kappa and beta rows of the block from its input rows, one vectorisable loop per case."""
    if case == CASE_NO_FIRST_BLOCKED or case == CASE_NO_FIRST_FREE:
        has_bk = case == CASE_NO_FIRST_FREE
        for i in range(m):
            fb, bk, mb, kk, fw, fr, mw, mr = _terms_no_first(case, buf[2, i], buf[3, i], buf[4, i])
            buf[_ROW_KAPPA, i], buf[_ROW_BETA, i] = _solve_point(
                fb, bk, mb, kk, fw, fr, mw, mr, has_bk, buf[5, i], buf[6, i], buf[7, i],
                buf[8, i], buf[9, i], buf[_ROW_SIN, i], buf[11, i], buf[12, i], add_g0, add_g2)
    elif case == CASE_BLOCKED_CONSISTENT:
        for i in range(m):
            fb, bk, mb, kk, fw, fr, mw, mr = _terms_first(
                CASE_BLOCKED_CONSISTENT, buf[0, i], buf[1, i], buf[2, i], buf[3, i], buf[4, i])
            buf[_ROW_KAPPA, i], buf[_ROW_BETA, i] = _solve_point(
                fb, bk, mb, kk, fw, fr, mw, mr, False, buf[5, i], buf[6, i], buf[7, i],
                buf[8, i], buf[9, i], buf[_ROW_SIN, i], buf[11, i], buf[12, i], add_g0, add_g2)
    elif case == CASE_BLOCKED_THESIS:
        for i in range(m):
            fb, bk, mb, kk, fw, fr, mw, mr = _terms_first(
                CASE_BLOCKED_THESIS, buf[0, i], buf[1, i], buf[2, i], buf[3, i], buf[4, i])
            buf[_ROW_KAPPA, i], buf[_ROW_BETA, i] = _solve_point(
                fb, bk, mb, kk, fw, fr, mw, mr, True, buf[5, i], buf[6, i], buf[7, i],
                buf[8, i], buf[9, i], buf[_ROW_SIN, i], buf[11, i], buf[12, i], add_g0, add_g2)
    elif case == CASE_FREE_CONSISTENT:
        for i in range(m):
            fb, bk, mb, kk, fw, fr, mw, mr = _terms_first(
                CASE_FREE_CONSISTENT, buf[0, i], buf[1, i], buf[2, i], buf[3, i], buf[4, i])
            buf[_ROW_KAPPA, i], buf[_ROW_BETA, i] = _solve_point(
                fb, bk, mb, kk, fw, fr, mw, mr, True, buf[5, i], buf[6, i], buf[7, i],
                buf[8, i], buf[9, i], buf[_ROW_SIN, i], buf[11, i], buf[12, i], add_g0, add_g2)
    else:
        for i in range(m):
            fb, bk, mb, kk, fw, fr, mw, mr = _terms_first(
                CASE_FREE_THESIS, buf[0, i], buf[1, i], buf[2, i], buf[3, i], buf[4, i])
            buf[_ROW_KAPPA, i], buf[_ROW_BETA, i] = _solve_point(
                fb, bk, mb, kk, fw, fr, mw, mr, True, buf[5, i], buf[6, i], buf[7, i],
                buf[8, i], buf[9, i], buf[_ROW_SIN, i], buf[11, i], buf[12, i], add_g0, add_g2)


def _solve_all(case: int, inputs: Any, add_g0: bool, add_g2: bool, first_stabilizer: bool,
               given_sin: bool, sum_tol: float, pos_tol: float, kappa: Any, beta: Any) -> bool:
    """Every block of the flat inputs (each of length n, or 1 for a scalar broadcast).

    False as soon as a block has a point that fails validation (the outputs are then partial).
    """
    n = kappa.shape[0]
    block = KERNEL_BLOCK
    buf = np.empty((_ROWS, block))
    for j in range(13):
        if inputs[j].shape[0] == 1:
            buf[j, :] = inputs[j][0]  # a scalar: filled once, never overwritten
    start = 0
    while start < n:
        stop = min(start + block, n)
        m = stop - start
        for j in range(13):
            x = inputs[j]
            if x.shape[0] != 1:
                for i in range(m):  # an explicit loop: vectorised (a slice copy is not)
                    buf[j, i] = x[start + i]
        if given_sin:
            for i in range(m):
                buf[_ROW_SIN, i] = buf[_ROW_THETA, i]
        else:
            for i in range(m):
                buf[_ROW_SIN, i] = math.sin(buf[_ROW_THETA, i])
        if _bad_points(buf, m, first_stabilizer, given_sin, sum_tol, pos_tol):
            return False  # the numpy path will name the first offending field and index
        _solve_rows(case, buf, m, add_g0, add_g2)
        for i in range(m):
            kappa[start + i] = buf[_ROW_KAPPA, i]
        for i in range(m):
            beta[start + i] = buf[_ROW_BETA, i]
        start = stop
    return True


# Compiled in place (the module globals rebound, so that the compiled _solve_all calls the
# compiled helpers). No fastmath: IEEE operations exactly as written. error_model="numpy":
# a division by zero gives inf/NaN as numpy does, never an exception.
_jit = numba.njit(cache=True, nogil=True, error_model="numpy")
_terms_first = _jit(_terms_first)
_terms_no_first = _jit(_terms_no_first)
_solve_point = _jit(_solve_point)
_bad_points = _jit(_bad_points)
_solve_rows = _jit(_solve_rows)
_solve_all = _jit(_solve_all)


def solve_flat(case: int, inputs: list[np.ndarray], add_g0: bool, add_g2: bool,
               first_stabilizer: bool, given_sin: bool, sum_tol: float, pos_tol: float,
               kappa: np.ndarray, beta: np.ndarray) -> bool:
    """Run the compiled kernel on 13 flat float64 inputs (length n or 1) into kappa, beta.

    Returns False when some point fails a validation rule (the outputs are then partial and
    the caller reruns the numpy path for the error).
    """
    return bool(_solve_all(case, tuple(inputs), add_g0, add_g2, first_stabilizer, given_sin,
                           sum_tol, pos_tol, kappa, beta))
