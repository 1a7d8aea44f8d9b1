"""WITS Level 0 codec: a bounded streaming parser and a serializer (pure Python, no ROS).

A WITS0 data frame is a line ``&&``, one line ``RRIIvalue`` per item (2-digit record, 2-digit
item, the value as ASCII with no separator) and a line ``!!``. Lines end CR LF; LF alone and
blank lines are accepted. ``-9999`` and ``-8888`` (with any decimals) mean "no value" and
become ``None``, never a number.

:class:`WitsParser` takes bytes as they arrive, in chunks cut anywhere, and keeps the
unfinished line in a carry-over buffer. It never raises on input: a frame that is garbled
(a ``&&`` before its ``!!``, a bad code, a non-numeric value, a line or frame over the size
limits) is reported as a :class:`Garbled` event and the parser resynchronizes on the next
``&&``. Codes outside ``known`` are skipped and counted. Memory is bounded by
``max_line_bytes`` (the carry-over) and ``max_frame_items`` (one frame), whatever the
stream: a stream with no newline, or with no ``!!``, does not grow it.

The frame time comes from the date and time items of the frame (``RR05`` as YYMMDD and
``RR06`` as HHMMSS, optionally with decimals of a second, read as UTC; record 01's are
``0105``/``0106``); without them, or when they do not form a valid time, it is the receive
time passed to :meth:`WitsParser.feed`.
"""

from __future__ import annotations

import calendar
import datetime
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from decimal import Decimal

from bha_advisor.io.numbers import PLAIN_DECIMAL
from bha_advisor.units import NS_PER_S

FRAME_START = b"&&"
FRAME_END = b"!!"
NULL_VALUES: frozenset[float] = frozenset({-9999.0, -8888.0})  # WITS "no value" markers
NULL_TEXT = "-9999"  # what the serializer writes for a missing value
DATE_ITEM = "05"  # item number of DATE (YYMMDD) in the spec's records
TIME_ITEM = "06"  # item number of TIME (HHMMSS) in the spec's records
MAX_LINE_BYTES = 256  # bytes: the longest line accepted (a WITS0 item line is ~20)
POSITIONAL_MAX_CHARS = 24  # longer positional values are written with an exponent
MAX_FRAME_ITEMS = 512  # items: the most in one frame (a record has at most ~100)
SECONDS_PER_DAY = 86_400
CENTURY_PIVOT_YY = 70  # two-digit years: 70-99 are 19xx, 00-69 are 20xx (POSIX strptime rule)
_DIGITS = frozenset(b"0123456789")


@dataclass(frozen=True, slots=True)
class WitsItem:
    """One item: the 4-digit code ``RRII`` and its value (``None`` when the rig sent a null)."""

    code: str
    value: float | None

    @property
    def record(self) -> int:
        return int(self.code[:2])


@dataclass(frozen=True, slots=True)
class WitsFrame:
    """One data frame: its items in order and its time.

    Attributes:
        items: The items in the order received (known codes only, when the parser had a
            ``known`` set).
        stamp_ns: UTC time (ns since the epoch): from the frame's DATE/TIME items if
            ``time_from_wits``, else the receive time.
        time_from_wits: Whether ``stamp_ns`` came from the frame itself.
    """

    items: tuple[WitsItem, ...]
    stamp_ns: int = 0
    time_from_wits: bool = False

    def get(self, code: str) -> float | None:
        """The value of the first item with this code (None if absent or null)."""
        for it in self.items:
            if it.code == code:
                return it.value
        return None

    def codes(self) -> set[str]:
        return {it.code for it in self.items}


@dataclass(frozen=True, slots=True)
class Garbled:
    """A frame or line that was dropped, with the reason (one line, naming the bad part)."""

    reason: str


@dataclass
class ParserStats:
    """Running counts of a :class:`WitsParser` (what ``/diagnostics`` reports)."""

    frames: int = 0
    items: int = 0
    garbled: int = 0
    unknown_items: int = 0
    null_items: int = 0
    stray_lines: int = 0  # non-empty lines outside any frame (vendor headers, noise)
    oversized_lines: int = 0
    bad_times: int = 0  # frames whose DATE/TIME did not form a valid time
    bytes: int = 0
    unknown_codes: set[str] = field(default_factory=set)

    UNKNOWN_CODES_KEPT = 64  # distinct unknown codes remembered (bounded)


def parse_value(text: str) -> float | None:
    """A WITS value as a float; None for a null.

    A value is a plain ASCII decimal: an optional sign, digits with at most one decimal point,
    and optionally an exponent (``E`` and digits, as :func:`format_value` writes the values
    positional notation cannot hold), with blanks (spaces, tabs) around it allowed. Python's
    other float syntax (``1_5``, ``inf``, ``nan``, ``0x10``, non-ASCII digits) is not a WITS
    number.

    Raises:
        ValueError: not a plain decimal, or a number beyond the floats (``1e999``).
    """
    text = text.strip(" \t")
    if PLAIN_DECIMAL.fullmatch(text) is None:
        raise ValueError(f"not a plain decimal number: {text!r}")
    v = float(text)
    if not math.isfinite(v):
        raise ValueError(f"not a finite number: {text!r}")
    if v in NULL_VALUES:
        return None
    return v


def format_value(value: float | None) -> str:
    """The ASCII text of a value that :func:`parse_value` reads back exactly.

    The shortest digits that round-trip, in positional notation (no exponent) when that takes
    at most ``POSITIONAL_MAX_CHARS`` characters, else as ``repr`` gives it (``8.4e-292``); integers
    without decimals; ``None`` as ``-9999``. At most 24 characters.

    Raises:
        ValueError: a non-finite value, or a value equal to a null marker.
    """
    if value is None:
        return NULL_TEXT
    if not math.isfinite(value):
        raise ValueError(f"WITS value must be finite, got {value!r}")
    if value in NULL_VALUES:
        raise ValueError(f"WITS value {value!r} is a null marker; pass None for 'no value'")
    if value == int(value) and abs(value) < 1e15:
        return str(int(value))
    text = repr(value)
    positional = format(Decimal(text), "f")
    return positional if len(positional) <= POSITIONAL_MAX_CHARS else text


def wits_time_ns(date_value: float | None, time_value: float | None) -> int | None:
    """UTC ns from a YYMMDD date and an HHMMSS[.fff] time; None if absent or not a valid time."""
    if date_value is None or time_value is None:
        return None
    if date_value < 0 or time_value < 0 or date_value != int(date_value) or date_value >= 1e6:
        return None
    d = int(date_value)
    yy, mm, dd = d // 10000, d // 100 % 100, d % 100
    whole = math.floor(time_value)
    frac = time_value - whole
    hh, mi, ss = whole // 10000, whole // 100 % 100, whole % 100
    if not (1 <= mm <= 12 and 1 <= dd <= 31 and hh < 24 and mi < 60 and ss < 60):
        return None
    year = (1900 if yy >= CENTURY_PIVOT_YY else 2000) + yy
    if dd > calendar.monthrange(year, mm)[1]:
        return None
    days = calendar.timegm((year, mm, dd, 0, 0, 0, 0, 0, 0)) // SECONDS_PER_DAY
    seconds = days * SECONDS_PER_DAY + int(hh) * 3600 + int(mi) * 60 + int(ss)
    return seconds * NS_PER_S + round(frac * NS_PER_S)


def time_values(stamp_ns: int) -> tuple[float, float]:
    """(YYMMDD, HHMMSS.ffffff) of a UTC stamp, to microseconds; the inverse of :func:`wits_time_ns`.

    Raises:
        ValueError: a stamp outside the years 1970-2069 that two-digit years can carry.
    """
    total_us = (int(stamp_ns) + 500) // 1000  # rounded to the microsecond
    sec, us = divmod(total_us, 1_000_000)
    days, sod = divmod(sec, SECONDS_PER_DAY)
    d = datetime.date(1970, 1, 1) + datetime.timedelta(days=days)
    if not 1970 <= d.year <= 2069:
        raise ValueError(f"stamp_ns = {stamp_ns}: year {d.year} is outside 1970-2069 (two-digit WITS years)")
    hh, rem = divmod(sod, 3600)
    mi, ss = divmod(rem, 60)
    date_v = float((d.year % 100) * 10000 + d.month * 100 + d.day)
    time_v = float(Decimal(hh * 10000 + mi * 100 + ss) + Decimal(us) / Decimal(1_000_000))
    return date_v, time_v


def serialize(frame: WitsFrame | Sequence[WitsItem], newline: bytes = b"\r\n") -> bytes:
    """The WITS0 bytes of one frame: ``&&``, one ``RRIIvalue`` line per item, ``!!``.

    Raises:
        ValueError: a code that is not 4 digits, or a value :func:`format_value` refuses.
    """
    items = frame.items if isinstance(frame, WitsFrame) else frame
    parts = [FRAME_START]
    for it in items:
        if len(it.code) != 4 or not it.code.isascii() or not it.code.isdigit():
            raise ValueError(f"WITS code must be 4 digits RRII, got {it.code!r}")
        line = (it.code + format_value(it.value)).encode("ascii")
        if len(line) > MAX_LINE_BYTES:
            raise ValueError(f"code {it.code}: value {it.value!r} needs {len(line)} bytes, over the "
                             f"{MAX_LINE_BYTES}-byte line limit")
        parts.append(line)
    parts.append(FRAME_END)
    return newline.join(parts) + newline


def frame_stamp(items: Iterable[WitsItem]) -> int | None:
    """The time of a frame from the DATE/TIME items of its first record that has both."""
    dates: dict[str, float | None] = {}
    times: dict[str, float | None] = {}
    for it in items:
        rec, num = it.code[:2], it.code[2:]
        if num == DATE_ITEM:
            dates.setdefault(rec, it.value)
        elif num == TIME_ITEM:
            times.setdefault(rec, it.value)
    for rec, d in dates.items():
        if rec in times:
            return wits_time_ns(d, times[rec])
    return None


def _has_time_items(items: Iterable[WitsItem]) -> bool:
    return any(it.code[2:] in (DATE_ITEM, TIME_ITEM) for it in items)


class WitsParser:
    """Streaming WITS0 parser with a bounded carry-over buffer. Never raises on input.

    Args:
        known: Codes to keep; other codes are skipped and counted (``None`` keeps all).
        max_line_bytes: Longest line accepted; longer ones are dropped (garbling a frame).
        max_frame_items: Most items in one frame; a longer frame is dropped as garbled.
    """

    def __init__(self, known: Iterable[str] | None = None, *, max_line_bytes: int = MAX_LINE_BYTES,
                 max_frame_items: int = MAX_FRAME_ITEMS) -> None:
        if max_line_bytes < 8 or max_frame_items < 1:
            raise ValueError(f"max_line_bytes = {max_line_bytes} (>= 8), max_frame_items = "
                             f"{max_frame_items} (>= 1)")
        self.known: frozenset[str] | None = None if known is None else frozenset(known)
        self.max_line_bytes = max_line_bytes
        self.max_frame_items = max_frame_items
        self.stats = ParserStats()
        self._carry = b""
        self._skip_line = False  # inside an oversized line: drop bytes up to the next newline
        self._items: list[WitsItem] | None = None  # None: outside a frame
        self._frame_bad: str | None = None  # reason the current frame is garbled (drop it at !!)

    @property
    def buffered_bytes(self) -> int:
        """Bytes held in the carry-over buffer (at most ``max_line_bytes``)."""
        return len(self._carry)

    @property
    def pending_items(self) -> int:
        """Items of the frame being read (at most ``max_frame_items``)."""
        return 0 if self._items is None else len(self._items)

    @property
    def in_frame(self) -> bool:
        return self._items is not None

    def reset(self) -> list[Garbled]:
        """Forget the partial line and frame (a new connection); reports an unfinished frame."""
        out: list[Garbled] = []
        if self._items is not None:
            out.append(self._garble("stream ended inside a frame (no '!!')"))
        self._carry = b""
        self._skip_line = False
        self._items = None
        self._frame_bad = None
        return out

    def feed(self, data: bytes, receive_ns: int = 0) -> list[WitsFrame | Garbled]:
        """Take the next bytes; return the frames completed and the garbled frames dropped.

        ``receive_ns`` is the stamp of frames that carry no valid DATE/TIME of their own.
        """
        self.stats.bytes += len(data)
        out: list[WitsFrame | Garbled] = []
        if not data:
            return out
        lines = data.split(b"\n")
        last = lines.pop()  # the unfinished tail (b"" if data ended with a newline)
        for n, line in enumerate(lines):
            if n == 0:
                if self._skip_line:
                    self._skip_line = False
                    continue
                if self._carry:
                    line = self._carry + line
                    self._carry = b""
            if len(line) > self.max_line_bytes:
                self._oversized(out)
                continue
            self._line(line, receive_ns, out)
        if lines:  # a newline was seen: the tail starts a new line
            self._carry = b""
            self._skip_line = False
        if self._skip_line:
            return out
        if len(self._carry) + len(last) > self.max_line_bytes:
            self._carry = b""
            self._skip_line = True
            self._oversized(out)
        else:
            self._carry += last
        return out

    # -- internals ----------------------------------------------------------------------------

    def _garble(self, reason: str) -> Garbled:
        self.stats.garbled += 1
        return Garbled(reason)

    def _oversized(self, out: list[WitsFrame | Garbled]) -> None:
        self.stats.oversized_lines += 1
        if self._items is not None and self._frame_bad is None:
            self._frame_bad = f"line longer than {self.max_line_bytes} bytes"
        elif self._items is None:
            out.append(self._garble(f"line longer than {self.max_line_bytes} bytes outside a frame"))

    def _line(self, raw: bytes, receive_ns: int, out: list[WitsFrame | Garbled]) -> None:
        line = raw.strip()
        if not line:
            return
        if line == FRAME_START:
            if self._items is not None:
                out.append(self._garble(self._frame_bad or "'&&' before the frame's '!!'"))
            self._items = []
            self._frame_bad = None
            return
        items = self._items
        if items is None:
            self.stats.stray_lines += 1
            return
        if line == FRAME_END:
            self._items = None
            if self._frame_bad is not None:
                out.append(self._garble(self._frame_bad))
                self._frame_bad = None
                return
            self._finish(items, receive_ns, out)
            return
        if self._frame_bad is not None:
            return
        if len(line) < 4 or not (line[0] in _DIGITS and line[1] in _DIGITS and line[2] in _DIGITS
                                 and line[3] in _DIGITS):
            self._frame_bad = f"bad item line {_show(line)}: not RRII followed by a value"
            return
        code = line[:4].decode("ascii")
        if self.known is not None and code not in self.known:
            self.stats.unknown_items += 1
            if len(self.stats.unknown_codes) < ParserStats.UNKNOWN_CODES_KEPT:
                self.stats.unknown_codes.add(code)
            return
        try:
            value = parse_value(line[4:].decode("ascii"))
        except (ValueError, UnicodeDecodeError):
            self._frame_bad = f"code {code}: value {_show(line[4:])} is not a finite number in plain decimal"
            return
        if len(items) >= self.max_frame_items:
            self._frame_bad = f"frame has more than {self.max_frame_items} items"
            return
        items.append(WitsItem(code, value))

    def _finish(self, items: list[WitsItem], receive_ns: int, out: list[WitsFrame | Garbled]) -> None:
        stamp = frame_stamp(items)
        if stamp is None and _has_time_items(items):
            self.stats.bad_times += 1
        self.stats.frames += 1
        self.stats.items += len(items)
        self.stats.null_items += sum(1 for it in items if it.value is None)
        if stamp is None:
            out.append(WitsFrame(tuple(items), receive_ns, False))
        else:
            out.append(WitsFrame(tuple(items), stamp, True))


def _show(b: bytes, limit: int = 24) -> str:
    """A short printable rendering of bad bytes for a one-line reason."""
    text = b[:limit].decode("ascii", "backslashreplace")
    return repr(text + ("..." if len(b) > limit else ""))


def parse_all(data: bytes, known: Iterable[str] | None = None, receive_ns: int = 0) -> list[WitsFrame]:
    """All complete frames of a byte string (garbled ones dropped), e.g. a recorded stream."""
    p = WitsParser(known)
    return [e for e in p.feed(data, receive_ns) + p.feed(b"\n", receive_ns) if isinstance(e, WitsFrame)]
