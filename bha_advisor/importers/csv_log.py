"""CSV drilling logs: a header row of column names, then one row per sample.

Units come from the header when the log map says how they are written (``header_units:
last_word`` for ``Weight on Bit kkgf``, ``brackets`` for ``WOB [kN]``), else from the map.
Short rows (a truncated last line) and rows with extra cells are skipped and counted.

The file is read row by row (the ``csv`` module over a text stream), and only the mapped
columns are kept, each in compact storage (:class:`CellStore`): 8 bytes per cell while every
cell is a number or a null value, else the cells' UTF-8 text and an offset (8 bytes). So the
memory is a small multiple of the kept columns' share of the file, never a Python object per
cell (docs/limits.md has the measured bound).
"""

from __future__ import annotations

import csv
import io
import math
from array import array
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import BinaryIO, overload

import numpy as np

from bha_advisor.errors import InvalidInputError
from bha_advisor.importers.common import Column, FloatArray, RawTable
from bha_advisor.io.numbers import read_number

MAX_CSV_FIELD_CHARS = 4096  # a longer cell is not a number or a date: refuse it (bounded memory)


class TextCells(Sequence[str]):
    """A column's cells as text, stored as one UTF-8 buffer and the end offset of each cell."""

    def __init__(self, data: bytes | bytearray, ends: array[int]) -> None:
        self._data = bytes(data)
        self._ends = ends

    def __len__(self) -> int:
        return len(self._ends)

    @overload
    def __getitem__(self, k: int) -> str: ...

    @overload
    def __getitem__(self, k: slice) -> Sequence[str]: ...

    def __getitem__(self, k: int | slice) -> str | Sequence[str]:
        if isinstance(k, slice):
            return [self[j] for j in range(*k.indices(len(self)))]
        if k < 0:
            k += len(self._ends)
        if not 0 <= k < len(self._ends):
            raise IndexError(k)
        start = self._ends[k - 1] if k else 0
        return self._data[start:self._ends[k]].decode("utf-8")

    def __iter__(self) -> Iterator[str]:
        start = 0
        for end in self._ends:
            yield self._data[start:end].decode("utf-8")
            start = end


class CellStore:
    """The cells of one kept column, appended row by row.

    Numbers while every cell so far is a number or one of ``null_values`` (a null is NaN);
    at the first other cell, the column turns to text (:class:`TextCells`), the earlier cells
    written back as text that parses to the same value (a null as the first null value).
    """

    def __init__(self, null_values: tuple[str, ...]) -> None:
        self._nulls = frozenset(null_values)
        self._null_text = null_values[0] if null_values else "nan"
        self._numbers: array[float] | None = array("d")
        self._text = bytearray()
        self._ends: array[int] = array("q")

    def append(self, cell: str) -> None:
        if self._numbers is not None:
            c = cell.strip()
            if c in self._nulls:
                self._numbers.append(math.nan)
                return
            try:
                self._numbers.append(read_number(c, words=True))
                return
            except ValueError:
                self._to_text()
        self._text += cell.encode("utf-8")
        self._ends.append(len(self._text))

    def _to_text(self) -> None:
        assert self._numbers is not None
        for v in self._numbers:
            self._text += (self._null_text if math.isnan(v) else repr(v)).encode("utf-8")
            self._ends.append(len(self._text))
        self._numbers = None

    def column(self, name: str) -> Column:
        if self._numbers is not None:
            nums: FloatArray = (np.frombuffer(self._numbers, dtype=np.float64) if self._numbers
                                else np.zeros(0))
            return Column(name, None, numbers=nums)
        return Column(name, None, TextCells(self._text, self._ends))


def _lines_without_nul(lines: Iterable[str], source: str) -> Iterator[str]:
    """The lines of the text; a NUL character (a binary file) is refused, naming the line."""
    for n, line in enumerate(lines, start=1):
        if "\x00" in line:
            raise InvalidInputError(f"{source} content", f"NUL byte on line {n}", "a text drilling log",
                                    "binary file")
        yield line


def parse_csv_log(text: str | Iterable[str], source: str, delimiter: str = ",",
                  null_values: tuple[str, ...] = (),
                  select: Callable[[Sequence[str]], set[str]] | None = None) -> RawTable:
    """Parse CSV text (a string, or an iterable of lines read with ``newline=""``) into named columns.

    ``select`` picks, from the header, the columns whose cells are kept (the mapped ones);
    the others keep only their name, for error messages. Default: all.

    Raises:
        InvalidInputError: no header, repeated column names, an over-long cell, a NUL byte, no
            data row.
    """
    lines = io.StringIO(text, newline="") if isinstance(text, str) else text
    reader = csv.reader(_lines_without_nul(lines, source), delimiter=delimiter)
    csv.field_size_limit(MAX_CSV_FIELD_CHARS)
    header: list[str] | None = None
    kept: list[tuple[int, CellStore]] = []  # (position, cells) of the kept columns
    rows = 0
    skipped: dict[str, int] = {}
    try:
        for line in reader:
            if not line or all(not c.strip() for c in line):
                continue
            if header is None:
                header = [c.strip() or f"<column {k + 1}>" for k, c in enumerate(line)]
                chosen = set(header) if select is None else select(header)
                kept = [(k, CellStore(null_values)) for k, h in enumerate(header) if h in chosen]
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
    columns = {h: cells_of[k].column(h) if k in cells_of else Column(h, None) for k, h in enumerate(header)}
    return RawTable(source, columns, rows, null_values, skipped)


def parse_csv_stream(fh: BinaryIO, source: str, delimiter: str = ",", null_values: tuple[str, ...] = (),
                     select: Callable[[Sequence[str]], set[str]] | None = None) -> RawTable:
    """Parse a CSV log from a seekable binary file, row by row (UTF-8, a BOM dropped; else Latin-1).

    A file that is not UTF-8 is read again from the start as Latin-1.

    Raises:
        InvalidInputError: as :func:`parse_csv_log`.
    """
    try:
        return _parse_encoded(fh, "utf-8-sig", source, delimiter, null_values, select)
    except UnicodeDecodeError:
        return _parse_encoded(fh, "latin-1", source, delimiter, null_values, select)


def _parse_encoded(fh: BinaryIO, encoding: str, source: str, delimiter: str, null_values: tuple[str, ...],
                   select: Callable[[Sequence[str]], set[str]] | None) -> RawTable:
    fh.seek(0)
    stream = io.TextIOWrapper(fh, encoding=encoding, newline="")
    try:
        return parse_csv_log(stream, source, delimiter, null_values, select)
    finally:
        stream.detach()  # the caller closes fh
