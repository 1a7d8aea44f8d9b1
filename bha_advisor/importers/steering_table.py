"""Steering tables: the RSS settings a rig downlinked, as a CSV of md, steering ratio and toolface.

Rigs keep their downlink logs as such tables. The columns are found by name,
case-insensitive: ``md...``/``measured depth`` (length), a column whose name holds
``ratio`` (``%``, ``percent``, ``pct`` or ``fraction``) and ``toolface...``/``tf...``
(angle); each unit is read from the header as the survey CSVs write it (``md_m``,
``steering_ratio_pct``, ``toolface [deg]``) or from a row of units under the header. A
column without a unit is an error. Other columns (a ``source`` note) are kept as text.

Each row is a setting that holds from its md until the next row's. A row whose ratio and
toolface cells are both empty says the setting is **not recorded** from that md (the
report says the tool was downlinked, not to what). Any other bad row refuses the table,
naming the line, the column and the value: a ratio outside 0-100 % (250 %), a toolface
beyond one turn (1e9 deg), NaN or inf, half a setting (a ratio without a toolface), an md
outside the range of a well or not increasing from the row before. A steering table is
short and written by hand; a wrong row is a wrong command, so nothing is guessed.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass

from bha_advisor.errors import InvalidInputError
from bha_advisor.importers.surveys_csv import unit_from_header
from bha_advisor.importers.unit_table import ANGLE, LENGTH, RATIO, factor_to_si
from bha_advisor.io.numbers import read_number
from bha_advisor.model.rss_command import RssCommand, check_command
from bha_advisor.twin.limits import MAX_MD_M

DELIMITERS = ",;\t"
MAX_FIELD_CHARS = 4096  # a longer cell is no setting and no short note: refused (bounded memory)
MAX_ROWS = 100_000  # a downlink log of a whole well is hundreds of rows
NOT_RECORDED = "not recorded"


@dataclass(frozen=True)
class SteeringRow:
    """One row: from ``md_m`` on, ``command`` holds (None: the setting is not recorded)."""

    md_m: float
    command: RssCommand | None
    note: str  # the row's other cells (the source it cites), joined by " | "
    line: int  # the line of the file


@dataclass(frozen=True)
class SteeringTable:
    """The rows of one steering table, md strictly increasing."""

    source: str
    rows: tuple[SteeringRow, ...]
    used: dict[str, str]  # quantity -> the header it was read from

    def at(self, md_m: float) -> SteeringRow | None:
        """The row in effect at ``md_m`` (the last one at or above it); None above the first row."""
        found = None
        for row in self.rows:
            if row.md_m > md_m:
                break
            found = row
        return found


def _find(header: Sequence[str], source: str) -> dict[str, int]:
    cols: dict[str, int] = {}
    def matches(q: str, h: str) -> bool:
        if q == "ratio":
            return "ratio" in h
        prefixes = ("md", "measured depth", "dept") if q == "md" else ("toolface", "tool face", "tf")
        return h.startswith(prefixes)

    for q in ("md", "ratio", "toolface"):
        hits = [k for k, h in enumerate(header) if matches(q, h.lower())]
        if not hits:
            raise InvalidInputError(f"{source} column '{q}'", None,
                                    "a header for md, steering ratio and toolface",
                                    f"the header is {', '.join(header[:12])}")
        if len(hits) > 1:
            raise InvalidInputError(f"{source} column '{q}'", ", ".join(header[k] for k in hits),
                                    "one column for each quantity")
        cols[q] = hits[0]
    return cols


def _is_number(cell: str) -> bool:
    try:
        read_number(cell, words=True)
    except ValueError:
        return False
    return True


def _value(cell: str, factor: float, where: str) -> float:
    try:
        v = read_number(cell, words=True)
    except ValueError:
        raise InvalidInputError(where, cell, "a number") from None
    if not math.isfinite(v):
        raise InvalidInputError(where, cell, "a finite number")
    return v * factor


def parse_steering_table(text: str, source: str) -> SteeringTable:
    """Parse a steering-table CSV (see the module docstring) into rows in SI.

    Raises:
        InvalidInputError: a missing column or unit, a bad row (naming its line, column and
            value), md not increasing, no row.
    """
    first = next((ln for ln in text.splitlines() if ln.strip()), "")
    delimiter = max(DELIMITERS, key=first.count)
    csv.field_size_limit(MAX_FIELD_CHARS)
    reader = csv.reader(io.StringIO(text, newline=""), delimiter=delimiter)
    lines: list[tuple[int, list[str]]] = []
    try:
        for row in reader:
            if row and any(c.strip() for c in row):
                lines.append((reader.line_num, row))
                if len(lines) > MAX_ROWS + 2:
                    raise InvalidInputError(f"{source} rows", f"more than {MAX_ROWS}", f"at most {MAX_ROWS}")
    except csv.Error as exc:
        raise InvalidInputError(f"{source} line {reader.line_num}", str(exc), "well-formed CSV") from None
    if not lines:
        raise InvalidInputError(f"{source} header", None, "a header row (md, steering ratio, toolface)")
    header = [h.strip() for h in lines[0][1]]
    cols = _find(header, source)
    body = lines[1:]
    unit_row = None
    if body:
        cells = body[0][1]
        if all(k < len(cells) and cells[k].strip() and not _is_number(cells[k]) for k in cols.values()):
            unit_row = cells
            body = body[1:]
    dims = {"md": LENGTH, "ratio": RATIO, "toolface": ANGLE}
    factors: dict[str, float] = {}
    for q, k in cols.items():
        unit = (unit_row[k].strip() if unit_row is not None and k < len(unit_row)
                else unit_from_header(header[k]))
        if not unit:
            raise InvalidInputError(f"{source} column '{header[k]}' unit", None,
                                    "a named unit (md_m, steering_ratio_pct, toolface_deg, or a row of "
                                    "units)")
        factors[q] = factor_to_si(unit, dims[q], f"{source} column '{header[k]}'")
    notes = [k for k in range(len(header)) if k not in cols.values()]
    rows: list[SteeringRow] = []
    for n, cells in body:
        where = f"{source} line {n}"
        if len(cells) < len(header):
            raise InvalidInputError(where, f"{len(cells)} cells", f"{len(header)} cells (truncated row?)")
        md = _value(cells[cols["md"]].strip(), factors["md"], f"{where} column '{header[cols['md']]}'")
        if not 0.0 <= md <= MAX_MD_M:
            raise InvalidInputError(f"{where} md_m", md, f"[0, {MAX_MD_M:g}] m")
        if rows and md <= rows[-1].md_m:
            raise InvalidInputError(f"{where} md_m", md, f"more than the row before ({rows[-1].md_m:g} m, "
                                    f"line {rows[-1].line})", "md must increase down the table")
        r_cell, t_cell = cells[cols["ratio"]].strip(), cells[cols["toolface"]].strip()
        command = None
        if r_cell or t_cell:
            if not (r_cell and t_cell):
                empty = header[cols["ratio"]] if not r_cell else header[cols["toolface"]]
                raise InvalidInputError(f"{where} column '{empty}'", "", "a value (or both ratio and "
                                        "toolface empty: setting not recorded)")
            ratio = _value(r_cell, factors["ratio"], f"{where} column '{header[cols['ratio']]}'")
            toolface = _value(t_cell, factors["toolface"], f"{where} column '{header[cols['toolface']]}'")
            command = check_command(ratio, toolface, where)
        note = " | ".join(cells[k].strip() for k in notes if k < len(cells) and cells[k].strip())
        rows.append(SteeringRow(md, command, note, n))
    if not rows:
        raise InvalidInputError(f"{source} rows", 0, "at least one setting")
    used = {q: header[k] for q, k in cols.items()}
    return SteeringTable(source, tuple(rows), used)
