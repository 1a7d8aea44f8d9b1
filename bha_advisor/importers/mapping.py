"""The log map: which column of a drilling log holds which input, in which unit (a YAML file).

A map names, for each field (``md``, ``wob``, ``rop``, ``time``, ``steer_force``,
``steer_ratio``, ``toolface``, ``continuous_inclination``, ``continuous_azimuth``), the column
or curve mnemonic that holds it, optionally a list
of candidates (the first present wins), and the unit when the file declares none. Units
the file declares (LAS curve units, WITSML ``unitList``/``logCurveInfo``, CSV headers with
``header_units``) are used and must agree with a unit the map also gives. The shipped
examples are ``bags/volve_usrop_map.yaml`` and ``bags/volve_f9a_rt_map.yaml`` (with the MWD
continuous inclination and azimuth, :mod:`.continuous`); :data:`DEFAULT_MAP` is used without one
(it takes a WITSML log's declared index curve as the md, or the time, before its candidates).

The map is read with :mod:`bha_advisor.params.safeyaml` (no aliases, no duplicate keys, bounded)
and unknown keys are refused.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from bha_advisor.errors import ConfigError, InvalidInputError
from bha_advisor.importers.common import Column, FloatArray, RawTable, check_stamps, parse_utc_ns
from bha_advisor.importers.unit_table import ANGLE, FORCE, LENGTH, RATIO, SPEED, TIME, factor_to_si
from bha_advisor.io.files import read_bounded
from bha_advisor.io.numbers import read_number
from bha_advisor.params.safeyaml import MAX_FILE_BYTES as MAX_YAML_BYTES
from bha_advisor.params.safeyaml import parse_yaml
from bha_advisor.units import NS_PER_S, RAD_PER_DEG

# field -> dimension; "time" is a date-time or an elapsed time
FIELDS: dict[str, str] = {"md": LENGTH, "wob": FORCE, "rop": SPEED, "time": TIME,
                          "steer_force": FORCE, "steer_ratio": RATIO, "toolface": ANGLE,
                          "continuous_inclination": ANGLE, "continuous_azimuth": ANGLE}
REQUIRED_FIELDS = ("md", "wob")
HEADER_UNITS = ("none", "last_word", "brackets")
INDEX_KINDS = ("auto", "depth", "time")
FORMATS = ("auto", "csv", "las", "witsml")
MAX_ELAPSED_S = 100 * 365.25 * 86400.0  # s: a time-indexed log longer than a century is not a log
MAX_LISTED_COLUMNS = 12  # columns named in a "missing column" error
M_PER_S_PER_M_PER_H = 1.0 / 3600.0  # (m/s) per (m/h)
DEFAULT_START_UTC = "2000-01-01T00:00:00Z"  # ROP-clock origin when the map gives none
DEFAULT_MIN_ROP_M_PER_H = 1.0  # m/h: floor of the ROP clock (a zero ROP must not stop time)
LOWEST_MIN_ROP_M_PER_H = 0.01  # m/h: a lower floor makes a metre at zero ROP last over 11 years
DEFAULT_SENSOR_TO_BIT_M = 15.0  # m: assumed MWD survey sensor to bit distance
DEFAULT_STEER_PERIOD_S = 5.0  # s between zero steering commands when the log has no steering
DEFAULT_CONTINUOUS_SPACING_M = 0.1  # m of sensor depth holding at most one continuous reading
DEFAULT_CONTINUOUS_SPIKE_DEG = 5.0  # deg from the neighbours' median: a continuous reading is a spike
MAX_CONTINUOUS_SPIKE_DEG = 180.0  # deg: a larger threshold would judge nothing
# deg/30 m: no hole curves faster between a survey and a continuous reading (about twice the
# 5-8 deg/100 ft a point-the-bit tool is rated for)
DEFAULT_CONTINUOUS_MAX_DLS_DEG_PER_30M = 10.0


@dataclass(frozen=True)
class FieldMap:
    """Where one field is: candidate column names (first present wins) and an optional unit."""

    columns: tuple[str, ...]
    unit: str | None = None


@dataclass(frozen=True)
class LogMap:
    """A parsed log map (see the module docstring)."""

    source: str
    fields: Mapping[str, FieldMap]
    format: str = "auto"
    delimiter: str = ","
    header_units: str = "none"
    null_values: tuple[str, ...] = ("", "nan", "NaN", "-999.25", "-9999", "-8888")
    index: str = "auto"
    time_assume_utc: bool = False
    start_ns: int = field(default_factory=lambda: parse_utc_ns(DEFAULT_START_UTC, "start_utc"))
    start_utc: str = DEFAULT_START_UTC  # as the map writes it, for messages
    min_rop_m_per_s: float = DEFAULT_MIN_ROP_M_PER_H * M_PER_S_PER_M_PER_H
    sensor_to_bit_m: float = DEFAULT_SENSOR_TO_BIT_M
    steer_period_s: float = DEFAULT_STEER_PERIOD_S
    sort_rows: bool = False  # depth-indexed: sort the rows by md first (concatenated logs)
    continuous_sensor_to_bit_m: float | None = None  # None: sensor_to_bit_m
    continuous_min_spacing_m: float = DEFAULT_CONTINUOUS_SPACING_M
    continuous_spike_rad: float = DEFAULT_CONTINUOUS_SPIKE_DEG * RAD_PER_DEG
    continuous_max_dls_deg_per_30m: float = DEFAULT_CONTINUOUS_MAX_DLS_DEG_PER_30M
    index_from_file: bool = False  # the file's declared index curve before the candidates (no map)

    @property
    def continuous_offset_m(self) -> float:
        """Distance (m) of the continuous inclination sensor behind the bit."""
        own = self.continuous_sensor_to_bit_m
        return self.sensor_to_bit_m if own is None else own


DEFAULT_FIELDS: dict[str, FieldMap] = {
    "md": FieldMap(("DEPT", "DEPTH", "MD", "BITDEP", "DMEA", "md", "Measured Depth", "Bit Depth")),
    "wob": FieldMap(("WOB", "SWOB", "WOBA", "wob", "Weight on Bit")),
    "rop": FieldMap(("ROP", "ROPA", "ROP5", "rop", "Rate of Penetration")),
    "time": FieldMap(("TIME", "DATETIME", "time", "Time")),
    "steer_force": FieldMap(("RSS_FORCE", "steer_force")),
    "steer_ratio": FieldMap(("RSS_RATIO", "steer_ratio")),
    "toolface": FieldMap(("RSS_TF", "TOOLFACE", "toolface")),
    "continuous_inclination": FieldMap(("INCL_CONT_RT", "INCL_CONT", "continuous_inclination")),
    "continuous_azimuth": FieldMap(("AZIM_CONT_RT", "AZIM_CONT", "continuous_azimuth")),
}
DEFAULT_MAP = LogMap("<default map>", DEFAULT_FIELDS, index_from_file=True)


def _field_map(source: str, name: str, raw: Any) -> FieldMap:
    if isinstance(raw, str):
        return FieldMap((raw,))
    if isinstance(raw, list) and raw and all(isinstance(c, str) for c in raw):
        return FieldMap(tuple(raw))
    if isinstance(raw, dict):
        unknown = set(raw) - {"column", "unit"}
        if unknown:
            raise ConfigError(source, f"fields.{name}", sorted(unknown), "allowed keys: column, unit")
        col = raw.get("column")
        unit = raw.get("unit")
        cols = [col] if isinstance(col, str) else col
        if not (isinstance(cols, list) and cols and all(isinstance(c, str) for c in cols)):
            raise ConfigError(source, f"fields.{name}.column", col, "a column name or a list of names")
        if unit is not None and not isinstance(unit, str):
            raise ConfigError(source, f"fields.{name}.unit", unit, "a unit name (string)")
        if unit is not None:
            factor_to_si(unit, FIELDS[name], f"{source} fields.{name}")  # refuse unknown units early
        return FieldMap(tuple(cols), unit)
    raise ConfigError(source, f"fields.{name}", raw, "a column name, a list of names, or {column, unit}")


def _positive(source: str, raw: dict[str, Any], key: str, default: float, zero_ok: bool = False,
              lowest: float = 0.0) -> float:
    v = raw.get(key, default)
    try:
        x = float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan
    except OverflowError:  # an integer of hundreds of digits
        x = math.inf
    if not math.isfinite(x) or x < 0 or (x == 0 and not zero_ok):
        raise ConfigError(source, key, v, "a finite number >= 0" if zero_ok else "a finite number > 0")
    if x < lowest:
        raise ConfigError(source, key, v, f"at least {lowest:g} (a lower value stretches the time base "
                          "past what a stamp can hold)")
    return x


def _choice(source: str, raw: dict[str, Any], key: str, choices: Sequence[str], default: str) -> str:
    v = raw.get(key, default)
    if v not in choices:
        raise ConfigError(source, key, v, f"one of {', '.join(choices)}")
    return str(v)


MAP_KEYS = {"format", "delimiter", "header_units", "null_values", "index", "time_assume_utc", "start_utc",
            "min_rop_m_per_h", "sensor_to_bit_m", "steer_period_s", "sort_rows", "fields", "description",
            "continuous_sensor_to_bit_m", "continuous_min_spacing_m", "continuous_spike_deg",
            "continuous_max_dls_deg_per_30m"}


def parse_log_map(raw: Any, source: str) -> LogMap:
    """Validate a loaded map document. Raises ConfigError naming the key and value."""
    if not isinstance(raw, dict):
        raise ConfigError(source, "<document>", type(raw).__name__, "a mapping of keys")
    unknown = set(raw) - MAP_KEYS
    if unknown:
        raise ConfigError(source, sorted(map(str, unknown))[0], None,
                          f"unknown key; allowed {sorted(MAP_KEYS)}")
    fields_raw = raw.get("fields")
    if not isinstance(fields_raw, dict) or not fields_raw:
        raise ConfigError(source, "fields", fields_raw, f"a mapping of fields ({', '.join(FIELDS)})")
    fields = {}
    for name, spec in fields_raw.items():
        if name not in FIELDS:
            raise ConfigError(source, f"fields.{name}", spec, f"unknown field; allowed {', '.join(FIELDS)}")
        fields[name] = _field_map(source, name, spec)
    for name in REQUIRED_FIELDS:
        if name not in fields:
            raise ConfigError(source, f"fields.{name}", None, "required")
    if "continuous_azimuth" in fields and "continuous_inclination" not in fields:
        raise ConfigError(source, "fields.continuous_azimuth", None,
                          "needs fields.continuous_inclination (a reading is an inclination, with or "
                          "without an azimuth)")
    if "steer_force" in fields and "steer_ratio" in fields:
        raise ConfigError(source, "fields.steer_ratio", None, "give steer_force or steer_ratio, not both")
    delimiter = raw.get("delimiter", ",")
    if not (isinstance(delimiter, str) and len(delimiter) == 1 and delimiter not in "\"\r\n"):
        raise ConfigError(source, "delimiter", delimiter, "one character (not a quote or newline)")
    nulls = raw.get("null_values", list(LogMap.null_values))
    if not (isinstance(nulls, list) and all(isinstance(n, str | int | float) for n in nulls)):
        raise ConfigError(source, "null_values", nulls, "a list of cell texts")
    assume_utc = raw.get("time_assume_utc", False)
    if not isinstance(assume_utc, bool):
        raise ConfigError(source, "time_assume_utc", assume_utc, "true or false")
    sort_rows = raw.get("sort_rows", False)
    if not isinstance(sort_rows, bool):
        raise ConfigError(source, "sort_rows", sort_rows, "true or false")
    start = raw.get("start_utc", DEFAULT_START_UTC)
    try:
        start_ns = parse_utc_ns(str(start), "start_utc")
    except InvalidInputError as exc:
        raise ConfigError(source, "start_utc", start, f"allowed {exc.allowed}") from None
    return LogMap(
        source=source, fields=fields,
        format=_choice(source, raw, "format", FORMATS, "auto"),
        delimiter=delimiter,
        header_units=_choice(source, raw, "header_units", HEADER_UNITS, "none"),
        null_values=tuple(str(n) for n in nulls),
        index=_choice(source, raw, "index", INDEX_KINDS, "auto"),
        time_assume_utc=assume_utc, start_ns=start_ns, start_utc=str(start),
        min_rop_m_per_s=_positive(source, raw, "min_rop_m_per_h", DEFAULT_MIN_ROP_M_PER_H,
                                  lowest=LOWEST_MIN_ROP_M_PER_H)
        * M_PER_S_PER_M_PER_H,
        sensor_to_bit_m=_positive(source, raw, "sensor_to_bit_m", DEFAULT_SENSOR_TO_BIT_M, zero_ok=True),
        steer_period_s=_positive(source, raw, "steer_period_s", DEFAULT_STEER_PERIOD_S),
        sort_rows=sort_rows,
        continuous_sensor_to_bit_m=(None if "continuous_sensor_to_bit_m" not in raw else
                                    _positive(source, raw, "continuous_sensor_to_bit_m", 0.0, zero_ok=True)),
        continuous_min_spacing_m=_positive(source, raw, "continuous_min_spacing_m",
                                           DEFAULT_CONTINUOUS_SPACING_M),
        continuous_spike_rad=_spike(source, raw) * RAD_PER_DEG,
        continuous_max_dls_deg_per_30m=_positive(source, raw, "continuous_max_dls_deg_per_30m",
                                                 DEFAULT_CONTINUOUS_MAX_DLS_DEG_PER_30M),
    )


def _spike(source: str, raw: dict[str, Any]) -> float:
    v = _positive(source, raw, "continuous_spike_deg", DEFAULT_CONTINUOUS_SPIKE_DEG)
    if v > MAX_CONTINUOUS_SPIKE_DEG:
        raise ConfigError(source, "continuous_spike_deg", raw.get("continuous_spike_deg"),
                          f"at most {MAX_CONTINUOUS_SPIKE_DEG:g} deg (a larger threshold judges nothing)")
    return v


def load_log_map(path: str | Path) -> LogMap:
    """Read and validate a log map file (a regular file of at most the YAML reader's limit).

    Raises:
        InputFileError: not a regular file (a FIFO, a folder), unreadable or too large.
        ConfigError: not UTF-8, not acceptable YAML, or a bad key or value.
    """
    data = read_bounded(path, "log map", MAX_YAML_BYTES)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(str(path), f"byte {exc.start}", data[exc.start:exc.start + 4],
                          "not UTF-8 text") from None
    return parse_log_map(parse_yaml(text, source=str(path)), str(path))


_BRACKETS = re.compile(r"^(.*?)\s*[\[(]([^\[\]()]*)[\])]\s*$")


def split_header_unit(header: str, style: str) -> tuple[str, str | None]:
    """(name, unit) of a CSV header: ``"Weight on Bit kkgf"`` (last_word) or ``"WOB [kN]"`` (brackets)."""
    h = header.strip()
    if style == "last_word":
        parts = h.rsplit(None, 1)
        return (parts[0], parts[1]) if len(parts) == 2 else (h, None)
    if style == "brackets":
        m = _BRACKETS.match(h)
        return (m.group(1), m.group(2)) if m else (h, None)
    return h, None


@dataclass(frozen=True)
class LogChannels:
    """The mapped inputs of a log, in SI, one value per row (NaN where missing)."""

    source: str
    index: str  # "depth" or "time"
    md_m: FloatArray
    wob_n: FloatArray
    time_ns: npt.NDArray[np.int64] | None = None
    rop_m_per_s: FloatArray | None = None
    steer_force_n: FloatArray | None = None
    steer_ratio: FloatArray | None = None
    toolface_rad: FloatArray | None = None
    continuous_inclination_rad: FloatArray | None = None
    continuous_azimuth_rad: FloatArray | None = None
    used: Mapping[str, str] = field(default_factory=dict)  # field -> "column [unit]"
    skipped: Mapping[str, int] = field(default_factory=dict)


def _find(table: RawTable, fm: FieldMap, header_units: str) -> Column | None:
    for cand in fm.columns:
        if cand in table.columns:
            return table.columns[cand]
    lower = {k.lower(): c for k, c in table.columns.items()}
    for cand in fm.columns:
        if cand.lower() in lower:
            return lower[cand.lower()]
    if header_units != "none":
        base = {split_header_unit(k, header_units)[0].lower(): c for k, c in table.columns.items()}
        for cand in fm.columns:
            if cand.lower() in base:
                return base[cand.lower()]
    return None


def wanted_columns(headers: Sequence[str], lmap: LogMap) -> set[str]:
    """The headers :func:`map_log` will use under this map (a parser keeps only their cells)."""
    stub = RawTable("", {h: Column(h, None) for h in headers}, 0)
    return {c.name for fm in lmap.fields.values() if (c := _find(stub, fm, lmap.header_units)) is not None}


def _unit_of(table: RawTable, col: Column, fm: FieldMap, name: str, lmap: LogMap) -> str:
    declared = col.unit
    if declared is None and lmap.header_units != "none":
        declared = split_header_unit(col.name, lmap.header_units)[1]
    where = f"{table.source} column '{col.name}' ({name})"
    dim = FIELDS[name]
    if declared is not None and declared.strip() != "":
        f_file = factor_to_si(declared, dim, where)
        if fm.unit is not None and factor_to_si(fm.unit, dim, where) != f_file:
            raise InvalidInputError(f"{where} unit", declared, f"the map's unit '{fm.unit}'",
                                    "the file and the map disagree")
        return declared
    if fm.unit is None:
        raise InvalidInputError(f"{where} unit", None, f"a {dim} unit",
                                "the file declares none; give 'unit:' for this field in the log map")
    return fm.unit


def _numbers(table: RawTable, col: Column, name: str, skipped: dict[str, int], factor: float = 1.0
             ) -> FloatArray:
    """The column's values times ``factor``; infinite ones (also after scaling) become NaN, counted."""
    if col.numbers is not None:
        v = np.array(col.numbers, dtype=np.float64)
    else:
        assert col.cells is not None
        nulls = set(table.null_values)
        v = np.empty(len(col.cells), dtype=np.float64)
        for k, cell in enumerate(col.cells):
            c = cell.strip()
            if c in nulls:
                v[k] = math.nan
                continue
            try:
                v[k] = read_number(c, words=True)
            except ValueError:
                raise InvalidInputError(f"{table.source} row {k + 1} column '{col.name}' ({name})", cell,
                                        "a number or a null value") from None
    with np.errstate(over="ignore"):
        v = v * factor
    bad = ~np.isfinite(v) & ~np.isnan(v)
    if bad.any():
        skipped[f"{name}: infinite value"] = int(bad.sum())
        v[bad] = math.nan
    return v


def _times(table: RawTable, col: Column, lmap: LogMap, skipped: dict[str, int]) -> npt.NDArray[np.int64]:
    where = f"{table.source} column '{col.name}' (time)"
    cells = col.cells
    first = next((c.strip() for c in cells if c.strip() not in table.null_values), None) if cells else None
    numeric = col.numbers is not None
    if not numeric and first is not None:
        try:
            float(first)
            numeric = True
        except ValueError:
            numeric = False
    out = np.full(table.rows, np.iinfo(np.int64).min, dtype=np.int64)  # min = missing
    if col.numbers is not None and np.isnan(col.numbers).all():
        return out
    if numeric:
        unit = _unit_of(table, col, lmap.fields["time"], "time", lmap)
        factor = factor_to_si(unit, TIME, where)
        v = _numbers(table, col, "time", skipped, factor)
        ok = np.isfinite(v)
        too_big = ok & (np.abs(v) > MAX_ELAPSED_S)
        if too_big.any():
            raise InvalidInputError(f"{where} elapsed_s", float(v[too_big][0]), f"|t| <= {MAX_ELAPSED_S:g} s")
        ns = v[ok] * NS_PER_S
        if len(ns):
            check_stamps(lmap.start_ns + float(ns.min()), lmap.start_ns + float(ns.max()), where,
                         f"elapsed time from start_utc {lmap.start_utc!r} of {lmap.source}")
        out[ok] = lmap.start_ns + np.round(ns).astype(np.int64)
        return out
    assert cells is not None
    nulls = set(table.null_values)
    for k, c in enumerate(cells):
        if c.strip() not in nulls:
            out[k] = parse_utc_ns(c, f"{table.source} row {k + 1} column '{col.name}' (time)",
                                  lmap.time_assume_utc)
    return out


MISSING_NS = int(np.iinfo(np.int64).min)  # a missing time in LogChannels.time_ns


def map_log(table: RawTable, lmap: LogMap) -> LogChannels:
    """Find the mapped columns, convert them to SI from their declared units.

    Raises:
        InvalidInputError: a required column missing (naming the candidates and what the file
            has), an unknown or contradictory unit, a non-numeric cell, a column without any
            value.
    """
    skipped = dict(table.skipped)
    found: dict[str, Column] = {}
    for name, fm in lmap.fields.items():
        col = _find(table, fm, lmap.header_units)
        if col is not None:
            found[name] = col
    index_field = {"depth": "md", "time": "time"}.get(table.index_kind or "")
    if index_field and table.index_name is not None and (index_field not in found or lmap.index_from_file):
        found[index_field] = table.columns[table.index_name]  # the file's own index curve
    for name in REQUIRED_FIELDS:
        if name not in found:
            have = list(table.columns)
            listed = ", ".join(repr(h) for h in have[:MAX_LISTED_COLUMNS])
            more = f" and {len(have) - MAX_LISTED_COLUMNS} more" if len(have) > MAX_LISTED_COLUMNS else ""
            named = " or ".join(repr(c) for c in lmap.fields[name].columns)
            raise InvalidInputError(f"{table.source} field '{name}'", None, f"a column named {named}",
                                    f"the file has {listed}{more}")
    index = lmap.index
    if index == "auto":
        index = table.index_kind or ("time" if "time" in found else "depth")
    if index == "time" and "time" not in found:
        raise InvalidInputError(f"{table.source} field 'time'", None,
                                f"a column named {' or '.join(map(repr, lmap.fields['time'].columns))}",
                                "the map says the log is time-indexed")
    values: dict[str, FloatArray] = {}
    used: dict[str, str] = {}
    for name, col in found.items():
        if name == "time":
            continue
        unit = _unit_of(table, col, lmap.fields[name], name, lmap)
        v = _numbers(table, col, name, skipped, factor_to_si(unit, FIELDS[name], table.source))
        if not np.isfinite(v).any():
            if name in REQUIRED_FIELDS or (name == "rop" and index == "depth"):
                raise InvalidInputError(f"{table.source} column '{col.name}' ({name})", "all missing",
                                        "at least one finite value",
                                        f"{table.rows} rows, every one empty or null")
            skipped[f"{name}: column '{col.name}' all missing, ignored"] = table.rows
            continue
        values[name] = v
        used[name] = f"{col.name} [{unit}]"
    time_ns = None
    if index == "time":
        time_ns = _times(table, found["time"], lmap, skipped)
        if not (time_ns != MISSING_NS).any():
            raise InvalidInputError(f"{table.source} column '{found['time'].name}' (time)", "all missing",
                                    "at least one time")
        used["time"] = found["time"].name
    elif "rop" not in values:
        raise InvalidInputError(f"{table.source} field 'rop'", None,
                                f"a column named {' or '.join(map(repr, lmap.fields['rop'].columns))}",
                                "a depth-indexed log needs the rate of penetration for its time base")
    return LogChannels(table.source, index, values["md"], values["wob"], time_ns, values.get("rop"),
                       values.get("steer_force"), values.get("steer_ratio"), values.get("toolface"),
                       values.get("continuous_inclination"), values.get("continuous_azimuth"), used, skipped)
