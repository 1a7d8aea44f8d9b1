"""The import pipeline: detect formats, parse, map, build the samples, write the bag atomically."""

from __future__ import annotations

import io
import math
import os
import re
from pathlib import Path
from typing import Any, cast

from bha_advisor.bag.bags import BagWriter
from bha_advisor.errors import InvalidInputError
from bha_advisor.importers.build import ImportReport, build_samples
from bha_advisor.importers.common import (
    MAX_CSV_LOG_BYTES,
    MAX_LAS_BYTES,
    MAX_SURVEY_BYTES,
    MAX_WITSML_BYTES,
    RawTable,
    SurveyList,
    decode_text,
    read_text,
)
from bha_advisor.importers.mapping import DEFAULT_MAP, LogMap, load_log_map, map_log, wanted_columns
from bha_advisor.importers.steering_table import SteeringTable
from bha_advisor.io.atomic import OutputError, same_file
from bha_advisor.io.files import InputFileError, open_regular
from bha_advisor.msgs.messages import INPUT_TOPICS, sample_to_dict

SURVEY_FORMATS = ("auto", "witsml", "csv")
LOG_FORMATS = ("auto", "csv", "las", "witsml")
_LAS_START = re.compile(r"\A(?:\s*#[^\n]*\n)*\s*~V", re.IGNORECASE)


def detect_surveys_format(text: str) -> str:
    """``witsml`` for XML (starts with ``<``), else ``csv``."""
    return "witsml" if text.lstrip().startswith("<") else "csv"


def detect_log_format(text: str) -> str:
    """``witsml`` for XML, ``las`` for a file whose first section is ``~V``, else ``csv``."""
    if text.lstrip().startswith("<"):
        return "witsml"
    if _LAS_START.match(text):
        return "las"
    return "csv"


def read_surveys(path: str | Path, fmt: str = "auto", what: str = "survey file") -> SurveyList:
    """Parse a survey file (WITSML trajectory or CSV) of at most MAX_SURVEY_BYTES; ``what``
    names it in the errors.

    Raises:
        InputFileError: not a regular file (a FIFO, a folder), unreadable or too large.
        InvalidInputError: anything wrong inside, naming the file and the field.
    """
    from bha_advisor.importers.surveys_csv import parse_surveys_csv
    from bha_advisor.importers.witsml import parse_trajectory

    p = Path(path)
    text = read_text(p, what, MAX_SURVEY_BYTES)
    fmt = detect_surveys_format(text) if fmt == "auto" else fmt
    if fmt == "witsml":
        return parse_trajectory(text, p.name)
    if fmt == "csv":
        return parse_surveys_csv(text, p.name)
    raise InvalidInputError("surveys format", fmt, ", ".join(SURVEY_FORMATS))


LOG_LIMITS = {"csv": MAX_CSV_LOG_BYTES, "las": MAX_LAS_BYTES, "witsml": MAX_WITSML_BYTES}
LOG_WHAT = {"csv": "CSV drilling log", "las": "LAS drilling log", "witsml": "WITSML drilling log"}
HEAD_BYTES = 64 * 1024  # read first to detect the format


def read_log(path: str | Path, fmt: str = "auto", lmap: LogMap = DEFAULT_MAP) -> RawTable:
    """Parse a drilling log (CSV, LAS or WITSML log) into a raw table.

    A CSV log is streamed row by row (:func:`.csv_log.parse_csv_stream`); LAS and WITSML are
    read whole, so each format has its own size limit (:data:`LOG_LIMITS`), checked before
    reading.

    Raises:
        InputFileError: not a regular file (a FIFO, a folder), unreadable, or over its format's limit.
        InvalidInputError: anything wrong inside, naming the file and the field.
    """
    from bha_advisor.importers.csv_log import parse_csv_stream
    from bha_advisor.importers.las import parse_las
    from bha_advisor.importers.witsml import parse_log

    p = Path(path)
    if fmt not in LOG_FORMATS:
        raise InvalidInputError("log format", fmt, ", ".join(LOG_FORMATS))
    with open_regular(p, "drilling log") as fh:
        try:
            size = os.fstat(fh.fileno()).st_size
            head = fh.read(HEAD_BYTES)
        except OSError as exc:
            raise InputFileError("drilling log", p, f"cannot be read: {exc.strerror or exc}") from None
        if fmt == "auto":
            fmt = lmap.format if lmap.format != "auto" else detect_log_format(
                decode_text(head, p.name, "drilling log"))
        limit = LOG_LIMITS[fmt]
        if size > limit:
            raise InputFileError(LOG_WHAT[fmt], p, f"is {size} bytes, more than the limit of {limit} bytes "
                                 "(docs/limits.md)")
        try:
            if fmt == "csv":
                bounded = io.BufferedReader(_Bounded(cast(io.BufferedIOBase, fh), limit, p))
                return parse_csv_stream(bounded, p.name, lmap.delimiter, lmap.null_values,
                                        select=lambda headers: wanted_columns(headers, lmap))
            data = head + fh.read(limit + 1 - len(head))
        except OSError as exc:
            raise InputFileError("drilling log", p, f"cannot be read: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise InputFileError(LOG_WHAT[fmt], p, f"grew past the limit of {limit} bytes while being read")
    text = decode_text(data, p.name, LOG_WHAT[fmt])
    del data  # the parsers hold the text: not the bytes as well
    if fmt == "las":
        return parse_las(text, p.name)
    return parse_log(text, p.name)


class _Bounded(io.RawIOBase):
    """A seekable reader of ``fh`` that refuses to go past ``limit`` bytes (a file growing meanwhile)."""

    def __init__(self, fh: io.BufferedIOBase, limit: int, path: Path) -> None:
        super().__init__()
        self._fh = fh
        self._limit = limit
        self._path = path

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def seek(self, offset: int, whence: int = io.SEEK_SET) -> int:
        return self._fh.seek(offset, whence)

    def tell(self) -> int:
        return self._fh.tell()

    def readinto(self, buf: Any) -> int:
        n = self._fh.readinto(buf)
        if n and self._fh.tell() > self._limit:
            raise InputFileError("CSV drilling log", self._path,
                                 f"grew past the limit of {self._limit} bytes while being read")
        return int(n or 0)


MAX_STEERING_TABLE_BYTES = 16 * 1024 * 1024  # a downlink log of a whole well is a few tens of kB


def read_steering(path: str | Path) -> SteeringTable:
    """Parse a steering-table CSV (:mod:`.steering_table`) of at most MAX_STEERING_TABLE_BYTES.

    Raises:
        InputFileError: not a regular file, unreadable or too large.
        InvalidInputError: anything wrong inside, naming the file, the line and the field.
    """
    from bha_advisor.importers.steering_table import parse_steering_table

    p = Path(path)
    return parse_steering_table(read_text(p, "steering table", MAX_STEERING_TABLE_BYTES), p.name)


def import_well(surveys: str | Path, log: str | Path, out: str | Path, *, log_map: str | Path | None = None,
                surveys_format: str = "auto", log_format: str = "auto", force_max_n: float | None = None,
                md_from_m: float = -math.inf, md_to_m: float = math.inf,
                steering: str | Path | None = None) -> ImportReport:
    """Build the bag ``out`` from a survey file, a drilling log and optionally a steering table
    (see :mod:`.build`).

    Raises:
        InvalidInputError: any bad input, naming the file and the field; ``out`` equal to an
            input (never overwritten).
        ConfigError: a malformed log map.
        OutputError: ``out`` cannot be written, or its folder does not exist.
    """
    out_p = Path(out)
    if not out_p.parent.is_dir():
        why = ("is not a folder" if out_p.parent.exists()
               else "does not exist (a missing folder is not created)")
        raise OutputError(f"--out {out}: cannot be written: {out_p.parent} {why}")
    for name, src in (("surveys", surveys), ("log", log), ("log map", log_map), ("steering table", steering)):
        if src is not None and same_file(Path(src), out_p):  # refused before any parsing
            raise InvalidInputError("--out", str(out), f"a file other than the {name} input",
                                    "an input is never overwritten")
    lmap = load_log_map(log_map) if log_map is not None else DEFAULT_MAP
    stations = read_surveys(surveys, surveys_format)
    table = read_steering(steering) if steering is not None else None
    channels = map_log(read_log(log, log_format, lmap), lmap)
    samples, report = build_samples(stations, channels, lmap, md_from_m=md_from_m, md_to_m=md_to_m,
                                    force_max_n=force_max_n, steering=table)
    # BagWriter is atomic: a temporary beside out_p, renamed onto it only once the bag is complete
    with BagWriter(out_p, inputs=tuple(p for p in (surveys, log, log_map, steering) if p is not None)) as w:
        for s in samples:
            type_name, d = sample_to_dict(s)
            w.write(INPUT_TOPICS[type_name], type_name, d, s.stamp_ns)
    return report
