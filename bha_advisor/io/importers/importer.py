"""The import pipeline: detect formats, parse, map, build the samples, write the bag atomically."""

from __future__ import annotations

import math
import re
from pathlib import Path

from bha_advisor.errors import InvalidInputError
from bha_advisor.io.atomic import same_file
from bha_advisor.io.bags import BagWriter
from bha_advisor.io.importers.build import ImportReport, build_samples
from bha_advisor.io.importers.common import RawTable, SurveyList, read_text
from bha_advisor.io.importers.mapping import DEFAULT_MAP, LogMap, load_log_map, map_log, wanted_columns
from bha_advisor.io.messages import INPUT_TOPICS, sample_to_dict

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


def read_surveys(path: str | Path, fmt: str = "auto") -> SurveyList:
    """Parse a survey file (WITSML trajectory or CSV). Raises InvalidInputError."""
    from bha_advisor.io.importers.surveys_csv import parse_surveys_csv
    from bha_advisor.io.importers.witsml import parse_trajectory

    p = Path(path)
    text = read_text(p, "survey file")
    fmt = detect_surveys_format(text) if fmt == "auto" else fmt
    if fmt == "witsml":
        return parse_trajectory(text, p.name)
    if fmt == "csv":
        return parse_surveys_csv(text, p.name)
    raise InvalidInputError("surveys format", fmt, ", ".join(SURVEY_FORMATS))


def read_log(path: str | Path, fmt: str = "auto", lmap: LogMap = DEFAULT_MAP) -> RawTable:
    """Parse a drilling log (CSV, LAS or WITSML log) into a raw table. Raises InvalidInputError."""
    from bha_advisor.io.importers.csv_log import parse_csv_log
    from bha_advisor.io.importers.las import parse_las
    from bha_advisor.io.importers.witsml import parse_log

    p = Path(path)
    text = read_text(p, "drilling log")
    if fmt == "auto":
        fmt = lmap.format if lmap.format != "auto" else detect_log_format(text)
    if fmt == "csv":
        return parse_csv_log(text, p.name, lmap.delimiter, lmap.null_values,
                             select=lambda headers: wanted_columns(headers, lmap))
    if fmt == "las":
        return parse_las(text, p.name)
    if fmt == "witsml":
        return parse_log(text, p.name)
    raise InvalidInputError("log format", fmt, ", ".join(LOG_FORMATS))


def import_well(surveys: str | Path, log: str | Path, out: str | Path, *, log_map: str | Path | None = None,
                surveys_format: str = "auto", log_format: str = "auto", force_max_n: float | None = None,
                md_from_m: float = -math.inf, md_to_m: float = math.inf) -> ImportReport:
    """Build the bag ``out`` from a survey file and a drilling log (see :mod:`.build`).

    Raises:
        InvalidInputError: any bad input, naming the file and the field; ``out`` equal to an
            input (never overwritten).
        ConfigError: a malformed log map.
        OutputError: ``out`` cannot be written.
    """
    out_p = Path(out)
    for name, src in (("surveys", surveys), ("log", log), ("log map", log_map)):
        if src is not None and same_file(Path(src), out_p):  # refused before any parsing
            raise InvalidInputError("--out", str(out), f"a file other than the {name} input",
                                    "an input is never overwritten")
    lmap = load_log_map(log_map) if log_map is not None else DEFAULT_MAP
    stations = read_surveys(surveys, surveys_format)
    channels = map_log(read_log(log, log_format, lmap), lmap)
    samples, report = build_samples(stations, channels, lmap, md_from_m=md_from_m, md_to_m=md_to_m,
                                    force_max_n=force_max_n)
    # BagWriter is atomic: a temporary beside out_p, renamed onto it only once the bag is complete
    with BagWriter(out_p, inputs=tuple(p for p in (surveys, log, log_map) if p is not None)) as w:
        for s in samples:
            type_name, d = sample_to_dict(s)
            w.write(INPUT_TOPICS[type_name], type_name, d, s.stamp_ns)
    return report
