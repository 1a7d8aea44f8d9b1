"""Beam coefficients of the near-bit assembly (docs/model.md §2) and the solve's matrix terms (§3).

Every function here is pure arithmetic on its arguments: they accept Python floats or numpy
arrays (which broadcast) and trust them (validation happens once, in the public entry points).

Symbols follow docs/model.md: ``k1..k4`` are the dimensionless segment lengths varkappa_1..4 and
``lam`` is the dimensionless actuator position Lambda, measured from the upper stabilizer.
"""

from __future__ import annotations

from typing import Any, Literal, NamedTuple, get_args

import numpy as np

from ..errors import InvalidInputError

Num = Any  # a float or a numpy array; kept loose so both backends share one implementation

UpperCondition = Literal["blocked", "free"]  # upper-stabilizer rotation (docs/model.md §2)
Formulation = Literal["consistent", "thesis"]  # end-rotation formulation (docs/model.md §3)
UPPER_CONDITIONS: tuple[UpperCondition, ...] = get_args(UpperCondition)
FORMULATIONS: tuple[Formulation, ...] = get_args(Formulation)


def check_options(
    formulation: object, upper: object, first_stabilizer: object = True,
) -> tuple[Formulation, UpperCondition, bool]:
    """The one check of the model options; returns them typed.

    Raises:
        InvalidInputError: naming the option, the value and the allowed values.
    """
    if upper not in UPPER_CONDITIONS:
        raise InvalidInputError("upper", upper, " or ".join(UPPER_CONDITIONS))
    if formulation not in FORMULATIONS:
        raise InvalidInputError("formulation", formulation, " or ".join(FORMULATIONS))
    if not isinstance(first_stabilizer, (bool, np.bool_)):
        raise InvalidInputError("first_stabilizer", first_stabilizer, "True or False")
    return formulation, upper, bool(first_stabilizer)


class BeamCoefficients(NamedTuple):
    """The superposition coefficients of the bit loads (Table 1 or Table C.1).

    f2 = Fb*s1 + Fs*s0 + Fk*(Upsilon*theta_k) + Fw*sin(theta_m) + Fr*Phi, and likewise m with
    the M coefficients. Without a first stabilizer Fk = Mk = 0.
    """

    fb: Num
    fs: Num
    fk: Num
    fw: Num
    fr: Num
    mb: Num
    ms: Num
    mk: Num
    mw: Num
    mr: Num


def housing_product(k3: Num, k4: Num, lam: Num) -> Num:
    """P = (Lambda - k4)(Lambda - k3 - k4) of Table 1 (non-positive inside the housing)."""
    return (lam - k4) * (lam - k3 - k4)


def table1(k1: Num, k2: Num, k3: Num, k4: Num, lam: Num, upper: UpperCondition) -> BeamCoefficients:
    """Table 1 of the thesis (with first stabilizer), correct as printed (docs/model.md §2)."""
    p = housing_product(k3, k4, lam)
    if upper == "blocked":
        q = lam - k2 + k4
        return BeamCoefficients(
            fb=-3.0 * (k1 + 1.0) / k1**2,
            fs=3.0 / k1,
            fk=6.0 / k1,
            fw=(2.0 * k1**2 + 3.0 * k1 - 1.0) / (8.0 * k1),
            fr=-3.0 * p * q / (2.0 * (k1 - 1.0) * k1),
            mb=3.0 / k1 + 1.0,
            ms=-1.0,
            mk=-2.0,
            mw=(1.0 - 3.0 * k1) / 24.0,
            mr=p * q / (2.0 * (k1 - 1.0)),
        )
    q = lam + k3 + 2.0 * k4
    return BeamCoefficients(
        fb=6.0 * (k1 + 2.0) / ((k1 - 4.0) * k1**2),
        fs=0.0,
        fk=-18.0 / ((k1 - 4.0) * k1),
        fw=(k1**3 - k1**2 - 9.0 * k1 + 3.0) / (4.0 * (k1 - 4.0) * k1),
        fr=3.0 * p * q / (k1 * (k1**2 - 5.0 * k1 + 4.0)),
        mb=-12.0 / ((k1 - 4.0) * k1),
        ms=0.0,
        mk=6.0 / (k1 - 4.0),
        mw=(k1**2 - 3.0 * k1 + 1.0) / (16.0 - 4.0 * k1),
        mr=-p * q / (k1**2 - 5.0 * k1 + 4.0),
    )


def table_c1(k3: Num, k4: Num, lam: Num, upper: UpperCondition) -> BeamCoefficients:
    """Table C.1 (no first stabilizer: no kink, no support), correct as printed."""
    p = housing_product(k3, k4, lam)
    if upper == "blocked":
        return BeamCoefficients(
            fb=-6.0, fs=-6.0, fk=0.0, fw=0.5,
            fr=-p * (2.0 * lam + 2.0 * k3 + 4.0 * k4 - 3.0),
            mb=4.0, ms=2.0, mk=0.0, mw=-1.0 / 12.0,
            mr=p * (lam + k3 + 2.0 * k4 - 1.0),
        )
    q = lam + k3 + 2.0 * k4
    return BeamCoefficients(
        fb=-3.0, fs=0.0, fk=0.0, fw=5.0 / 8.0,
        fr=-p * q / 2.0,
        mb=3.0, ms=0.0, mk=0.0, mw=-1.0 / 8.0,
        mr=p * q / 2.0,
    )


class MatrixTerms(NamedTuple):
    """Per-unit terms of the 2x2 stationary system (docs/model.md §3).

    Mbb = Upsilon*fb - eta*Pi_c      Mbk = Upsilon*bk
    Mkb = Upsilon*mb                 Mkk = Upsilon*kk - chi*Pi_c
    Nb  = Gamma2 + fw*sin(theta_m) + fr*Phi
    Nk  = Gamma0 + mw*sin(theta_m) + mr*Phi

    ``bk`` and ``kk`` fold the end-rotation formulation into the table coefficients:
    thesis bk = (Fs - Fb - Fk)/2, consistent bk = ((1-k1)Fs - k1 Fb - Fk)/2, and the same
    for kk with the M's. They are written here in simplified closed form (fewer array
    operations); ``tests/test_coefficients.py`` checks them against the generic combination.
    """

    fb: Num
    bk: Num
    mb: Num
    kk: Num
    fw: Num
    fr: Num
    mw: Num
    mr: Num


def matrix_terms(
    k1: Num, k2: Num, k3: Num, k4: Num, lam: Num,
    upper: UpperCondition, first_stabilizer: bool, formulation: Formulation,
) -> MatrixTerms:
    """The per-unit matrix terms for one (upper, first stabilizer, formulation) case.

    Written with in-place updates of fresh temporaries (never of an argument), so that the
    same code runs on floats and, with fewer allocations, on numpy blocks.
    """
    if not first_stabilizer:
        c = table_c1(k3, k4, lam, upper)
        # Both formulations coincide: s1 = U(k/2 - b), s0 = -U k/2, no kink.
        blocked = upper == "blocked"
        return MatrixTerms(c.fb, 0.0 if blocked else 1.5, c.mb, -1.0 if blocked else -1.5,
                           c.fw, c.fr, c.mw, c.mr)
    r = 1.0 / k1
    q = lam - k4  # Lambda - k4
    p = q - k3
    p *= q  # P = (Lambda - k4)(Lambda - k3 - k4)
    if upper == "blocked":
        t = lam + k4
        t -= k2
        t *= p
        t /= k1 - 1.0  # t = P (Lambda - k2 + k4)/(k1 - 1)
        fb = k1 + 1.0
        fb *= -3.0
        fb *= r
        fb *= r  # -3(k1+1)/k1^2
        if formulation == "thesis":
            bk: Num = 1.5 * r
            bk *= r
            kk: Num = -1.5 * r
        else:
            bk, kk = 0.0, -1.0
        mb = 3.0 * r
        mb += 1.0
        fw = 2.0 * k1
        fw += 3.0
        fw -= r
        fw *= 0.125  # (2k1^2 + 3k1 - 1)/(8 k1)
        fr = -1.5 * t
        fr *= r
        mw = -0.125 * k1
        mw += 1.0 / 24.0  # (1 - 3k1)/24
        return MatrixTerms(fb=fb, bk=bk, mb=mb, kk=kk, fw=fw, fr=fr, mw=mw, mr=0.5 * t)
    d = r / (k1 - 4.0)  # 1/((k1-4) k1)
    t = 2.0 * k4
    t += k3
    t += lam
    t *= p
    t /= (k1 - 1.0) * (k1 - 4.0)  # P (Lambda + k3 + 2k4)/((k1-1)(k1-4))
    if formulation == "thesis":
        bk_free: Num = 6.0 * (k1 - 1.0)
        bk_free *= d
        bk_free *= r
        kk_free: Num = 3.0 * (2.0 - k1)
        kk_free *= d
    else:
        bk_free = 3.0 * (1.0 - k1)
        bk_free *= d
        kk_free = 3.0 / (k1 - 4.0)
    fb = 6.0 * (k1 + 2.0)
    fb *= d
    fb *= r
    fw = k1 - 1.0
    fw *= k1
    fw -= 9.0
    fw *= k1
    fw += 3.0
    fw *= 0.25 * d  # (k1^3 - k1^2 - 9k1 + 3)/(4 (k1-4) k1)
    fr = 3.0 * t
    fr *= r
    mw = k1 - 3.0
    mw *= k1
    mw += 1.0
    mw /= 16.0 - 4.0 * k1
    return MatrixTerms(fb=fb, bk=bk_free, mb=-12.0 * d, kk=kk_free, fw=fw, fr=fr, mw=mw, mr=-t)


def generic_matrix_terms(
    c: BeamCoefficients, k1: Num, formulation: Formulation, first_stabilizer: bool
) -> MatrixTerms:
    """The matrix terms built literally from docs/model.md §3 (reference for the simplified form)."""
    if not first_stabilizer or formulation == "thesis":
        bk = (c.fs - c.fb - c.fk) / 2.0
        kk = (c.ms - c.mb - c.mk) / 2.0
    else:
        bk = ((1.0 - k1) * c.fs - k1 * c.fb - c.fk) / 2.0
        kk = ((1.0 - k1) * c.ms - k1 * c.mb - c.mk) / 2.0
    return MatrixTerms(c.fb, bk, c.mb, kk, c.fw, c.fr, c.mw, c.mr)
