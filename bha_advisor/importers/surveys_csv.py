"""Survey listings as CSV: columns md, inclination and azimuth, each with a named unit.

The columns are found by name (``md``/``measured depth``/``dept``, ``inc...``, ``az...``,
case-insensitive); the unit is read from the header (``md [m]``, ``inc (deg)``, ``md_m``,
``azi_true_deg``, ``MD ft``) or from a second row of units (``m,deg,deg``). A column
without a unit is an error: a survey in feet read as metres is a different well.
Comma, semicolon and tab delimiters are recognised from the header line.
"""

from __future__ import annotations

import csv
import io
import re

from bha_advisor.errors import InvalidInputError
from bha_advisor.importers.common import SurveyList, SurveyStation, check_station, finish_surveys
from bha_advisor.importers.unit_table import ANGLE, LENGTH, factor_to_si
from bha_advisor.io.numbers import read_number

DELIMITERS = ",;\t"
NULL_CELLS = ("", "nan", "NaN", "-999.25")
MAX_CSV_FIELD_CHARS = 4096
_BRACKETS = re.compile(r"^(.*?)\s*[\[(]([^\[\]()]*)[\])]\s*$")
_QUANTITY = {"md": ("md", "measured depth", "dept"), "inc": ("inc",), "azi": ("az",)}


def unit_from_header(header: str) -> str | None:
    h = header.strip()
    m = _BRACKETS.match(h)
    if m:
        return m.group(2)
    if "_" in h:
        return h.rsplit("_", 1)[1]
    parts = h.rsplit(None, 1)
    return parts[1] if len(parts) == 2 else None


def _is_number(cell: str) -> bool:
    try:
        read_number(cell, words=True)
    except ValueError:
        return False
    return True


def parse_surveys_csv(text: str, source: str) -> SurveyList:
    """Parse a survey CSV into stations in SI (sorted by md).

    Raises:
        InvalidInputError: a missing column, a missing or unknown unit, a non-numeric cell,
            an out-of-range station, or no complete station.
    """
    first = next((ln for ln in text.splitlines() if ln.strip()), "")
    delimiter = max(DELIMITERS, key=first.count)
    csv.field_size_limit(MAX_CSV_FIELD_CHARS)
    reader = csv.reader(io.StringIO(text, newline=""), delimiter=delimiter)
    try:
        lines = [ln for ln in reader if ln and any(c.strip() for c in ln)]
    except csv.Error as exc:
        raise InvalidInputError(f"{source} line {reader.line_num}", str(exc), "well-formed CSV") from None
    if not lines:
        raise InvalidInputError(f"{source} header", None, "a header row (md, inc, azi)")
    header = [h.strip() for h in lines[0]]
    cols: dict[str, int] = {}
    for q, prefixes in _QUANTITY.items():
        for k, h in enumerate(header):
            if h.lower().startswith(prefixes):
                cols[q] = k
                break
        else:
            raise InvalidInputError(f"{source} column '{q}'", None,
                                    f"a header starting with {' or '.join(prefixes)}",
                                    f"the header is {', '.join(header[:12])}")
    body = lines[1:]
    unit_row = body[0] if body and not all(_is_number(body[0][k]) for k in cols.values()
                                           if k < len(body[0]) and body[0][k].strip()) else None
    factors: dict[str, float] = {}
    for q, k in cols.items():
        in_row = unit_row is not None and k < len(unit_row)
        unit = unit_row[k].strip() if unit_row is not None and in_row else unit_from_header(header[k])
        if not unit:
            raise InvalidInputError(f"{source} column '{header[k]}' unit", None,
                                    "a named unit (md_m, md [ft], or a row of units under the header)")
        factors[q] = factor_to_si(unit, LENGTH if q == "md" else ANGLE, f"{source} column '{header[k]}'")
    if unit_row is not None:
        body = body[1:]
    stations: list[SurveyStation] = []
    skipped: dict[str, int] = {}
    start_line = 3 if unit_row is not None else 2
    for n, row in enumerate(body, start=start_line):
        if max(cols.values()) >= len(row):
            skipped["short row (truncated?)"] = skipped.get("short row (truncated?)", 0) + 1
            continue
        cells = {q: row[k].strip() for q, k in cols.items()}
        if any(c in NULL_CELLS for c in cells.values()):
            skipped["incomplete station"] = skipped.get("incomplete station", 0) + 1
            continue
        vals: dict[str, float] = {}
        for q, c in cells.items():
            try:
                vals[q] = read_number(c, words=True) * factors[q]
            except ValueError:
                raise InvalidInputError(f"{source} line {n} column '{header[cols[q]]}'", c,
                                        "a number") from None
        station = SurveyStation(vals["md"], vals["inc"], vals["azi"])
        stations.append(check_station(station, f"{source} line {n}"))
    return finish_surveys(source, stations, skipped)
