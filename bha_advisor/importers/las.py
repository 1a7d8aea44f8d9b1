"""LAS 2.0 (and 1.2) well logs, read with lasio.

The first curve is the index; its unit says whether the log is depth-indexed (a length)
or time-indexed (a time, counted from the map's ``start_utc``). The ``NULL`` value of the
well section is taken as missing (lasio's policy). Curve units are the file's own.

The rows of the ``~ASCII`` section are checked before lasio reads them (lasio reads the
values as one stream and cuts it into rows, so a short row would shift every later value
into the wrong curve): without wrapping (``WRAP. NO``) every data line holds one value per
curve; wrapped (``WRAP. YES``, a depth step over several lines) each step that starts with
the index alone on its line holds one value per curve over its lines. A ragged row is
refused, naming its line, as is a value that is not a plain decimal (bha_advisor/io/numbers.py).
"""

from __future__ import annotations

import io
import logging

import lasio  # type: ignore[import-untyped]  # lasio ships no type information
import numpy as np

from bha_advisor.errors import InvalidInputError
from bha_advisor.importers.common import Column, RawTable
from bha_advisor.importers.unit_table import LENGTH, TIME, UNITS, normalize_unit
from bha_advisor.io.numbers import read_number

LAS_VERSIONS = (1.2, 2.0)
DELIMITERS = {"SPACE": None, "COMMA": ",", "TAB": "\t"}  # ~V DLM: LAS 2.0 data delimiters (None: blanks)


def _values(line: str, delimiter: str | None) -> list[str]:
    """The values on a data line."""
    if delimiter is None:
        return line.split()
    return [c.strip() for c in line.split(delimiter) if c.strip()]


def _check_numbers(cells: list[str], line: int, source: str) -> None:
    """Refuse a value that is not a plain decimal (``1_00``, non-ASCII digits): lasio's
    ``float`` would read it as a number nobody wrote."""
    for c in cells:
        try:
            read_number(c, words=True)
        except ValueError:
            raise InvalidInputError(f"{source} line {line}", c, "a number (a plain decimal)") from None


def _sections(text: str) -> dict[str, list[str]]:
    """The header lines of each ``~X`` section (blank and comment lines left out; not ~A)."""
    out: dict[str, list[str]] = {}
    current: list[str] | None = None
    for raw in io.StringIO(text, newline=None):  # line by line: no list of the whole file
        ln = raw.strip()
        if ln.startswith("~"):
            key = ln[1:2].upper()
            if key == "A":
                break
            current = out.setdefault(key, [])
        elif ln and not ln.startswith("#") and current is not None:
            current.append(ln)
    return out


def _item(line: str) -> tuple[str, str]:
    """(mnemonic, value) of a header line ``MNEM.UNIT  VALUE : DESCRIPTION`` (~V: no unit)."""
    mnem, dot, rest = line.partition(".")
    if not dot:
        return "", ""
    value = rest.split(":", 1)[0]
    return mnem.strip().upper(), value.strip()


def unwrap(text: str, n_curves: int, delimiter: str | None, source: str) -> str:
    """The wrapped LAS ``text`` rewritten with one line per depth step and ``WRAP. NO``.

    lasio splits a wrapped section into rows by its line lengths, which misreads a file with
    one value a line; the values of a wrapped section are one stream, ``n_curves`` per step.

    Raises:
        InvalidInputError: the number of values is not a whole number of depth steps.
    """
    lines = text.splitlines()
    start = next(k for k, ln in enumerate(lines) if ln.lstrip()[:2].upper() == "~A")
    head = [" WRAP. NO : one line per depth step (unwrapped on reading)"
            if ln.strip().upper().startswith("WRAP") and ln.strip()[4:].lstrip().startswith(".") else ln
            for ln in lines[:start + 1]]
    values: list[str] = []
    for ln in lines[start + 1:]:
        ln = ln.strip()
        if ln and not ln.startswith("#"):
            values += ln.split() if delimiter is None else [c.strip() for c in ln.split(delimiter)
                                                            if c.strip()]
    if len(values) % n_curves:
        raise InvalidInputError(f"{source} ~ASCII values", len(values),
                                f"a multiple of the {n_curves} curves (whole wrapped depth steps)",
                                "a ragged or truncated wrapped section")
    sep = " " if delimiter is None else delimiter
    rows = [sep.join(values[k:k + n_curves]) for k in range(0, len(values), n_curves)]
    return "\n".join(head + rows) + "\n"


def check_rows(text: str, n_curves: int, wrapped: bool, delimiter: str | None, source: str) -> None:
    """Refuse a ragged ``~ASCII`` section (see the module docstring), naming the line.

    Raises:
        InvalidInputError: a line (or a wrapped depth step) with more or fewer values than curves.
    """
    step_line, step_values = 0, 0
    in_data = False
    for k, raw in enumerate(io.StringIO(text, newline=None)):  # line by line: no list of the whole file
        ln = raw.strip()
        if not in_data:
            in_data = ln[:2].upper() == "~A"
            continue
        if not ln or ln.startswith("#"):
            continue
        if ln.startswith("~"):
            break
        cells = _values(ln, delimiter)
        _check_numbers(cells, k + 1, source)
        n = len(cells)
        if not wrapped:
            if n != n_curves:
                raise InvalidInputError(f"{source} line {k + 1}", n, f"{n_curves} values, one per curve of "
                                        "the ~Curve section", "a ragged row: its values would land in the "
                                        "wrong curves")
            continue
        if n == 1 and step_values in (0, n_curves):  # the index alone: a new depth step
            step_line, step_values = k + 1, 1
            continue
        if step_line:
            step_values += n
            if step_values > n_curves:
                raise InvalidInputError(f"{source} line {step_line}", step_values,
                                        f"{n_curves} values in the wrapped depth step, one per curve",
                                        "a ragged depth step")
    if wrapped and step_line and step_values != n_curves:
        raise InvalidInputError(f"{source} line {step_line}", step_values,
                                f"{n_curves} values in the wrapped depth step, one per curve",
                                "a ragged (truncated?) last depth step")


def parse_las(text: str, source: str) -> RawTable:
    """The curves of a LAS 2.0 file as numeric columns with their declared units.

    Raises:
        InvalidInputError: lasio cannot read it, the version is not 1.2/2.0, a curve is not
            numeric, or there is no data row.
    """
    logging.getLogger("lasio").setLevel(logging.ERROR)  # header oddities are reported as errors here
    sections = _sections(text)
    header = {k: v for k, v in (_item(ln) for ln in sections.get("V", [])) if k}
    wrap = header.get("WRAP", "NO").upper()
    if wrap not in ("YES", "NO"):
        raise InvalidInputError(f"{source} ~VERSION WRAP", wrap, "YES or NO")
    dlm = header.get("DLM", "SPACE").upper() or "SPACE"
    if dlm not in DELIMITERS:
        raise InvalidInputError(f"{source} ~VERSION DLM", dlm, ", ".join(DELIMITERS))
    n_curves = len(sections.get("C", []))
    if n_curves:
        check_rows(text, n_curves, wrap == "YES", DELIMITERS[dlm], source)
        if wrap == "YES":
            text = unwrap(text, n_curves, DELIMITERS[dlm], source)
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
