"""What every importer shares: bounded text reading, the parsed-table and survey types, time parsing.

A parser turns a file into a :class:`RawTable` (named columns of text cells or numbers,
with the unit each column declares) or a :class:`SurveyList`; ``mapping`` and ``build``
turn those into samples. All failures are :class:`~bha_advisor.errors.InvalidInputError`
naming the file and the field.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import numpy.typing as npt

from bha_advisor.errors import InvalidInputError
from bha_advisor.io.files import read_bounded
from bha_advisor.twin.limits import MAX_MD_M
from bha_advisor.units import NS_PER_S

# Size limits of the inputs, checked (fstat) before a byte is read; docs/limits.md has the
# memory each costs, as bench/memory_bounds.py measures it.
MAX_SURVEY_BYTES = 16 * 1024 * 1024  # a survey listing: thousands of stations are a few hundred kB
MAX_CSV_LOG_BYTES = 1024 * 1024 * 1024  # streamed row by row into float columns: ~3.5 bytes per byte
MAX_LAS_BYTES = 64 * 1024 * 1024  # lasio reads the whole file: ~30 bytes of memory per byte
MAX_WITSML_BYTES = 64 * 1024 * 1024  # the text whole, its rows streamed: ~6 bytes of memory per byte
MAX_AZIMUTH_RAD = 4.0 * math.pi  # rad: an azimuth beyond two turns either way is not a reading
NS_PER_US = 1000
EPOCH = datetime(1970, 1, 1, tzinfo=UTC)
MIN_YEAR, MAX_YEAR = 1900, 2200  # date-times outside are refused (and int64 ns cannot hold all years)

FloatArray = npt.NDArray[np.float64]
ROS_STAMP_MAX_NS = 2**31 * NS_PER_S - 1  # builtin_interfaces/Time.sec is int32: up to 2038-01-19T03:14:07Z
STAMP_RANGE = "1970-01-01T00:00:00Z to 2038-01-19T03:14:07Z (ROS Time.sec is int32)"


def _utc_text(stamp_ns: float) -> str:
    if math.isfinite(stamp_ns) and abs(stamp_ns) < 1e20:
        try:
            return (EPOCH + timedelta(microseconds=stamp_ns / NS_PER_US)).isoformat().replace("+00:00", "Z")
        except OverflowError:
            pass
    return f"{stamp_ns / NS_PER_S:.6g} s from 1970-01-01"


def check_stamps(first_ns: float, last_ns: float, where: str, origin: str) -> None:
    """Refuse stamps (ns since the epoch, as floats: may be inf) that a ROS Time cannot hold.

    Args:
        first_ns, last_ns: The earliest and latest stamp.
        where: The file and the field the stamps come from.
        origin: What the stamps are counted from (the map's ``start_utc`` and its file).

    Raises:
        InvalidInputError: naming ``where``, the stamp out of range and ``origin``.
    """
    for value in (first_ns, last_ns):
        if not (math.isfinite(value) and 0 <= value <= ROS_STAMP_MAX_NS):
            raise InvalidInputError(where, _utc_text(value), STAMP_RANGE, origin)


def read_text(path: str | Path, what: str, max_bytes: int) -> str:
    """The file as text (UTF-8, a BOM dropped; Latin-1 accepted), bounded and refused if binary.

    Only a regular file is read (:func:`bha_advisor.io.files.open_regular`): a FIFO, a
    directory or a device is refused by name before anything blocks.

    Raises:
        InputFileError: not a regular file, unreadable, or more than ``max_bytes`` bytes.
        InvalidInputError: binary (NUL bytes) or empty.
    """
    p = Path(path)
    return decode_text(read_bounded(p, what, max_bytes), p.name, what)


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
    cells: Sequence[str] | None = None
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
    if not (math.isfinite(st.md_m) and 0.0 <= st.md_m <= MAX_MD_M):
        raise InvalidInputError(f"{where} md_m", st.md_m, f"[0, {MAX_MD_M:g}] m",
                                "a station deeper than any well is not a survey")
    if not (math.isfinite(st.inclination_rad) and 0.0 <= st.inclination_rad <= math.pi):
        raise InvalidInputError(f"{where} inclination_rad", st.inclination_rad, "[0, pi] rad (0 to 180 deg)")
    if not math.isfinite(st.azimuth_rad) or abs(st.azimuth_rad) > MAX_AZIMUTH_RAD:
        raise InvalidInputError(f"{where} azimuth_rad", st.azimuth_rad,
                                "finite, |azimuth| <= 4 pi rad (720 deg)")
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
