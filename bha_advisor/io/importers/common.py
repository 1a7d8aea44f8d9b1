"""What every importer shares: bounded text reading, the parsed-table and survey types, time parsing.

A parser turns a file into a :class:`RawTable` (named columns of text cells or numbers,
with the unit each column declares) or a :class:`SurveyList`; ``mapping`` and ``build``
turn those into samples. All failures are :class:`~bha_advisor.errors.InvalidInputError`
naming the file and the field.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import numpy.typing as npt

from bha_advisor.errors import InvalidInputError

MAX_FILE_BYTES = 256 * 1024 * 1024  # refuse larger inputs (memory: about 4x the file for the mapped columns)
NS_PER_US = 1000
EPOCH = datetime(1970, 1, 1, tzinfo=UTC)
MIN_YEAR, MAX_YEAR = 1900, 2200  # date-times outside are refused (and int64 ns cannot hold all years)

FloatArray = npt.NDArray[np.float64]


def read_text(path: str | Path, what: str) -> str:
    """The file as text (UTF-8, a BOM dropped; Latin-1 accepted), bounded and refused if binary.

    Raises:
        InvalidInputError: unreadable, too large, binary (NUL bytes) or empty.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise InvalidInputError(f"{p.name} size", size, f"at most {MAX_FILE_BYTES} bytes for a {what}")
        data = p.read_bytes()
    except OSError as exc:
        raise InvalidInputError(what, str(p), "a readable file", exc.strerror or str(exc)) from None
    return decode_text(data, p.name, what)


def decode_text(data: bytes, name: str, what: str) -> str:
    """Bytes of a text file to str; binary content (NUL bytes) and emptiness refused."""
    nul = data.find(b"\x00")
    if nul >= 0:
        raise InvalidInputError(f"{name} content", f"NUL byte at offset {nul}", f"a text {what}",
                                "binary file")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")  # older LAS and CSV exports; every byte maps to a character
    if not text.strip():
        raise InvalidInputError(f"{name} content", "empty", f"a {what}")
    return text


@dataclass(frozen=True)
class Column:
    """One column of a parsed table: its name, declared unit (None: the file declares none)
    and cells (text; numbers when the parser already converted them)."""

    name: str
    unit: str | None
    cells: tuple[str, ...] | None = None
    numbers: FloatArray | None = None

    def __len__(self) -> int:
        return len(self.cells) if self.cells is not None else len(self.numbers if self.numbers is not None
                                                                   else ())


@dataclass(frozen=True)
class RawTable:
    """A parsed log: named columns of equal length, in file order."""

    source: str
    columns: Mapping[str, Column]
    rows: int
    null_values: tuple[str, ...] = ()
    skipped: Mapping[str, int] = field(default_factory=dict)
    index_name: str | None = None  # the file's declared index column, if any
    index_kind: str | None = None  # "depth" or "time" when the file says which


@dataclass(frozen=True)
class SurveyStation:
    """A survey station in SI: md (m), inclination and azimuth (rad)."""

    md_m: float
    inclination_rad: float
    azimuth_rad: float


@dataclass(frozen=True)
class SurveyList:
    """The stations of one survey file, sorted by md, and what was skipped (counted)."""

    source: str
    stations: tuple[SurveyStation, ...]
    skipped: Mapping[str, int] = field(default_factory=dict)
    azimuth_reference: str = "unknown"


def check_station(st: SurveyStation, where: str) -> SurveyStation:
    """Range-check one station; the azimuth is wrapped into [0, 2 pi)."""
    if not (math.isfinite(st.md_m) and st.md_m >= 0.0):
        raise InvalidInputError(f"{where} md_m", st.md_m, "finite, >= 0")
    if not (math.isfinite(st.inclination_rad) and 0.0 <= st.inclination_rad <= math.pi):
        raise InvalidInputError(f"{where} inclination_rad", st.inclination_rad, "[0, pi]")
    if not math.isfinite(st.azimuth_rad) or abs(st.azimuth_rad) > 4.0 * math.pi:
        raise InvalidInputError(f"{where} azimuth_rad", st.azimuth_rad, "finite, |azi| <= 4 pi")
    azi = st.azimuth_rad % (2.0 * math.pi)
    return st if azi == st.azimuth_rad else SurveyStation(st.md_m, st.inclination_rad, azi)


def finish_surveys(source: str, stations: list[SurveyStation], skipped: dict[str, int],
                   azimuth_reference: str = "unknown") -> SurveyList:
    """Sort by md, drop repeated depths (counted), refuse an empty list."""
    stations.sort(key=lambda s: s.md_m)
    out: list[SurveyStation] = []
    for st in stations:
        if out and st.md_m == out[-1].md_m:
            skipped["repeated station depth"] = skipped.get("repeated station depth", 0) + 1
            continue
        out.append(st)
    if not out:
        raise InvalidInputError(f"{source} stations", 0, "at least one complete survey station")
    return SurveyList(source, tuple(out), dict(skipped), azimuth_reference)


def parse_utc_ns(text: str, where: str, assume_utc: bool = False) -> int:
    """An ISO 8601 date-time (``2016-09-29T00:03:50.000Z``) as integer ns since the epoch.

    Raises:
        InvalidInputError: not ISO 8601, or without a UTC offset (unless ``assume_utc``).
    """
    try:
        dt = datetime.fromisoformat(text.strip())
    except ValueError:
        raise InvalidInputError(where, text, "an ISO 8601 date-time (2016-09-29T00:03:50Z)") from None
    if dt.tzinfo is None:
        if not assume_utc:
            raise InvalidInputError(where, text, "a date-time with a UTC offset (Z or +hh:mm)",
                                    "or set time_assume_utc: true in the log map")
        dt = dt.replace(tzinfo=UTC)
    if not MIN_YEAR <= dt.astimezone(UTC).year <= MAX_YEAR:
        raise InvalidInputError(where, text, f"a date-time in the years {MIN_YEAR}-{MAX_YEAR}")
    return ((dt - EPOCH) // timedelta(microseconds=1)) * NS_PER_US
