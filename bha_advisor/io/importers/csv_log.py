"""CSV drilling logs: a header row of column names, then one row per sample.

Units come from the header when the log map says how they are written (``header_units:
last_word`` for ``Weight on Bit kkgf``, ``brackets`` for ``WOB [kN]``), else from the map.
Short rows (a truncated last line) and rows with extra cells are skipped and counted.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Sequence

from bha_advisor.errors import InvalidInputError
from bha_advisor.io.importers.common import Column, RawTable

MAX_CSV_FIELD_CHARS = 4096  # a longer cell is not a number or a date: refuse it (bounded memory)


def parse_csv_log(text: str, source: str, delimiter: str = ",", null_values: tuple[str, ...] = (),
                  select: Callable[[Sequence[str]], set[str]] | None = None) -> RawTable:
    """Parse CSV text into named text columns.

    ``select`` picks, from the header, the columns whose cells are kept (the mapped ones);
    the others keep only their name, for error messages. Default: all.

    Raises:
        InvalidInputError: no header, repeated column names, an over-long cell, no data row.
    """
    reader = csv.reader(io.StringIO(text, newline=""), delimiter=delimiter)
    csv.field_size_limit(MAX_CSV_FIELD_CHARS)
    header: list[str] | None = None
    kept: list[tuple[int, list[str]]] = []  # (position, cells) of the kept columns
    rows = 0
    skipped: dict[str, int] = {}
    try:
        for line in reader:
            if not line or all(not c.strip() for c in line):
                continue
            if header is None:
                header = [c.strip() or f"<column {k + 1}>" for k, c in enumerate(line)]
                chosen = set(header) if select is None else select(header)
                kept = [(k, []) for k, h in enumerate(header) if h in chosen]
                continue
            if len(line) < len(header):
                skipped["short row (truncated?)"] = skipped.get("short row (truncated?)", 0) + 1
                continue
            if len(line) > len(header):
                skipped["row with extra cells"] = skipped.get("row with extra cells", 0) + 1
                continue
            for k, cells in kept:
                cells.append(line[k])
            rows += 1
    except csv.Error as exc:
        raise InvalidInputError(f"{source} line {reader.line_num}", str(exc), "well-formed CSV") from None
    if header is None:
        raise InvalidInputError(f"{source} header", None, "a header row of column names")
    seen: set[str] = set()
    for h in header:
        if h in seen:
            raise InvalidInputError(f"{source} header", h, "unique column names", "repeated column")
        seen.add(h)
    if not rows:
        raise InvalidInputError(f"{source} rows", 0, "at least one data row")
    cells_of = dict(kept)
    columns = {h: Column(h, None, tuple(cells_of[k]) if k in cells_of else None)
               for k, h in enumerate(header)}
    return RawTable(source, columns, rows, null_values, skipped)
