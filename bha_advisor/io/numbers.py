"""The syntax of a number read from a text file (WITS, CSV, WITSML): one home (pure).

Python's ``float()`` reads more than a rig's files hold: ``1_000`` (digit grouping),
``１０`` (full-width or other non-ASCII digits) and blanks inside. A log cell ``1_0`` read
as 10 kkgf is a value nobody wrote. A number here is a plain ASCII decimal: an optional
sign, digits with at most one decimal point, an optional exponent (:data:`PLAIN_DECIMAL`).
Where a file format writes missing or unbounded values as words (a CSV exported by pandas
writes ``NaN``), :func:`read_number` with ``words=True`` also takes ``nan``, ``inf`` and
``infinity`` (any case, with a sign), the words ``repr`` of a float writes.
"""

from __future__ import annotations

import re

PLAIN_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
NON_FINITE_WORD = re.compile(r"[+-]?(?:nan|inf|infinity)", re.ASCII | re.IGNORECASE)


def read_number(text: str, *, words: bool = False) -> float:
    """``text`` (blanks around it allowed) as a float, if it is a plain decimal (or, with
    ``words``, one of ``nan``/``inf``/``infinity``).

    Raises:
        ValueError: anything else, e.g. ``1_000``, non-ASCII digits, ``0x10``.
    """
    t = text.strip()
    if PLAIN_DECIMAL.fullmatch(t) is None and not (words and NON_FINITE_WORD.fullmatch(t) is not None):
        raise ValueError(f"not a plain decimal number: {text!r}")
    return float(t)
