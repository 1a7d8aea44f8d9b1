"""LAS 2.0 (and 1.2) well logs, read with lasio.

The first curve is the index; its unit says whether the log is depth-indexed (a length)
or time-indexed (a time, counted from the map's ``start_utc``). The ``NULL`` value of the
well section is taken as missing (lasio's policy). Curve units are the file's own.
"""

from __future__ import annotations

import io
import logging

import lasio  # type: ignore[import-untyped]  # lasio ships no type information
import numpy as np

from bha_advisor.errors import InvalidInputError
from bha_advisor.io.importers.common import Column, RawTable
from bha_advisor.io.importers.units import LENGTH, TIME, UNITS, normalize_unit

LAS_VERSIONS = (1.2, 2.0)


def parse_las(text: str, source: str) -> RawTable:
    """The curves of a LAS 2.0 file as numeric columns with their declared units.

    Raises:
        InvalidInputError: lasio cannot read it, the version is not 1.2/2.0, a curve is not
            numeric, or there is no data row.
    """
    logging.getLogger("lasio").setLevel(logging.ERROR)  # header oddities are reported as errors here
    try:
        las = lasio.read(io.StringIO(text), ignore_header_errors=False)
    except Exception as exc:
        raise InvalidInputError(f"{source} LAS", f"{type(exc).__name__}: {str(exc)[:120]}",
                                "a readable LAS 2.0 file") from None
    try:
        version = float(las.version["VERS"].value)
    except (KeyError, TypeError, ValueError):
        raise InvalidInputError(f"{source} ~VERSION VERS", None, "2.0 (or 1.2)") from None
    if version not in LAS_VERSIONS:
        raise InvalidInputError(f"{source} ~VERSION VERS", version, "2.0 (or 1.2)")
    curves = list(las.curves)
    if not curves:
        raise InvalidInputError(f"{source} ~CURVE", 0, "at least one curve")
    columns: dict[str, Column] = {}
    rows = -1
    for c in curves:
        try:
            data = np.asarray(c.data, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidInputError(f"{source} curve '{c.mnemonic}'", "text values", "numbers") from None
        if data.ndim != 1:
            raise InvalidInputError(f"{source} curve '{c.mnemonic}'", f"{data.ndim}-D", "one value per row")
        rows = len(data) if rows < 0 else rows
        if len(data) != rows:
            raise InvalidInputError(f"{source} curve '{c.mnemonic}'", len(data), f"{rows} values")
        columns[c.mnemonic] = Column(c.mnemonic, c.unit or None, numbers=data)
    if rows <= 0:
        raise InvalidInputError(f"{source} ~ASCII rows", 0, "at least one data row")
    index = curves[0]
    unit = normalize_unit(index.unit or "")
    kind = "depth" if unit in UNITS[LENGTH] else "time" if unit in UNITS[TIME] else None
    return RawTable(source, columns, rows, (), {}, index.mnemonic, kind)
