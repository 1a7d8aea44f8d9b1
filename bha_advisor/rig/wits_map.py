"""The WITS0 mapping (code -> field, unit, scale) and the frame <-> sample conversion (pure).

A mapping file is YAML (read by :mod:`bha_advisor.params.safeyaml`: ``safe_load`` with duplicate keys,
aliases and oversized files refused)::

    codes:
      "0116": {field: wob, unit: KDN}          # weight on bit, surface average
      "8010": {field: steering_ratio, unit: PCT}  # custom: change to the rig's item

Every field has the units it accepts by name; any other unit is refused, naming the code,
the field and the unit. The SI value is ``raw * scale * unit factor``. A steering ratio is a
share of the actuator's limit: force = ratio x ``actuator.force_max_n``
(:func:`bha_advisor.model.rss_command.full_command_force_n`).

:class:`WitsDecoder` turns frames into the advisor's samples: a WOB sample per frame with a
WOB, a steering sample per frame with a steering force or ratio, and a survey only when a
new survey depth arrives (record 07 is event-driven). :func:`encode_sample` is the inverse,
used by the rig simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Container, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from bha_advisor.errors import ConfigError
from bha_advisor.io.files import InputFileError, check_regular
from bha_advisor.model.rss_command import full_command_force_n
from bha_advisor.params.safeyaml import read_yaml
from bha_advisor.rig.wits import DATE_ITEM, TIME_ITEM, WitsFrame, WitsItem, time_values
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.twin.limits import steering_problem, survey_problem, wob_problem
from bha_advisor.units import M_PER_FT, N_PER_KDN, N_PER_KLB, N_PER_KN, RAD_PER_DEG

PACKAGE_CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"
DEFAULT_MAP_FILE = PACKAGE_CONFIG_DIR / "wits_map.yaml"
PERCENT = 0.01  # fraction per %

Sample = WobSample | SteeringSample | SurveySample
MapT = TypeVar("MapT")

_LENGTH = {"M": 1.0, "F": M_PER_FT}
_FORCE = {"N": 1.0, "KN": N_PER_KN, "KDN": N_PER_KDN, "KLB": N_PER_KLB}
_ANGLE = {"DEG": RAD_PER_DEG, "RAD": 1.0}
_RATIO = {"PCT": PERCENT, "FRACTION": 1.0}
# field -> (accepted units -> factor to SI, what the SI value is)
FIELDS: dict[str, tuple[dict[str, float], str]] = {
    "date": ({"YYMMDD": 1.0}, "date of the frame (UTC)"),
    "time": ({"HHMMSS": 1.0}, "time of the frame (UTC), decimals of a second allowed"),
    "wob": (_FORCE, "weight on bit (N)"),
    "bit_depth": (_LENGTH, "bit depth, measured (m)"),
    "steering_force": (_FORCE, "signed RSS actuator force (N, > 0 builds)"),
    "steering_ratio": (_RATIO, "signed steering ratio (fraction of actuator.force_max_n)"),
    "toolface": (_ANGLE, "RSS toolface set-point (rad)"),
    "survey_md": (_LENGTH, "survey depth, measured (m)"),
    "inclination": (_ANGLE, "survey inclination (rad)"),
    "azimuth": (_ANGLE, "survey azimuth, corrected (rad)"),
}
_MULTI = {"date", "time"}  # fields that may have a code in several records


@dataclass(frozen=True)
class MappedField:
    """One mapped field of a rig mapping: the unit named in the file, its scale and the unit's
    factor to SI, ``SI = raw * scale * factor``. The WITS and OPC UA channels are it with their
    own address (a code, a node id)."""

    field: str
    unit: str
    scale: float = 1.0
    factor: float = 1.0

    def to_si(self, raw: float) -> float:
        return raw * self.scale * self.factor

    def from_si(self, si: float) -> float:
        return si / (self.scale * self.factor)


def unit_and_scale(source: str, key: str, name: str, spec: Mapping[str, Any]) -> tuple[str, float, float]:
    """The unit (as :data:`FIELDS` spells it), scale and SI factor of one mapped field's spec.

    Raises:
        ConfigError: a unit the field does not accept, or a scale that is not a finite non-zero
            number (naming ``<key>.unit`` or ``<key>.scale`` and the value).
    """
    units, _ = FIELDS[name]
    unit = spec["unit"]
    if not isinstance(unit, str) or unit.upper() not in units:
        raise ConfigError(source, f"{key}.unit", unit, f"unknown unit for {name}; expected one of "
                          + ", ".join(units))
    scale = spec.get("scale", 1.0)
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not math.isfinite(scale) \
            or scale == 0.0:
        raise ConfigError(source, f"{key}.scale", scale, "must be a finite non-zero number")
    return unit.upper(), float(scale), units[unit.upper()]


def refuse_force_and_ratio(source: str, key: str, mapped: Container[str]) -> None:
    """A steering command is a force or a ratio, not both.

    Raises:
        ConfigError: both are mapped.
    """
    if "steering_force" in mapped and "steering_ratio" in mapped:
        raise ConfigError(source, key, "steering_force and steering_ratio", "map one of them, not both")


def load_mapping(path: str | Path, what: str, parse: Callable[[Any, str], MapT]) -> MapT:
    """Read and validate a mapping file with the project's strict YAML reader (:mod:`safeyaml`).

    Raises:
        ConfigError: unreadable file or not a regular file (a FIFO, a folder), YAML error (a
            duplicate key included), or bad content.
    """
    try:  # a FIFO or a device is refused by name, never waited on
        check_regular(path, what)
    except InputFileError as exc:
        raise ConfigError(str(path), "<file>", str(path), f"cannot be read: {exc.reason}") from None
    return parse(read_yaml(path), str(path))


@dataclass(frozen=True)
class Channel(MappedField):
    """One mapped field, by its WITS code."""

    code: str = field(kw_only=True)


@dataclass(frozen=True)
class WitsMap:
    """A validated mapping: code -> channel, and each field's code(s)."""

    channels: Mapping[str, Channel]
    source: str = "<memory>"

    def codes_of(self, name: str) -> list[str]:
        return [c.code for c in self.channels.values() if c.field == name]

    def code_of(self, name: str) -> str | None:
        codes = self.codes_of(name)
        return codes[0] if codes else None

    @property
    def known(self) -> frozenset[str]:
        return frozenset(self.channels)


def parse_map(raw: Any, source: str = "<memory>") -> WitsMap:
    """Validate a parsed mapping document.

    Raises:
        ConfigError: naming the source, the key and the value.
    """
    if not isinstance(raw, dict) or set(raw) - {"codes"} or not isinstance(raw.get("codes"), dict):
        raise ConfigError(source, "<document>", type(raw).__name__ if not isinstance(raw, dict)
                          else sorted(map(str, raw)), "must be a mapping with one key 'codes'")
    channels: dict[str, Channel] = {}
    by_field: dict[str, str] = {}
    for code, spec in raw["codes"].items():
        key = f"codes.{code}"
        if not isinstance(code, str) or len(code) != 4 or not code.isascii() or not code.isdigit():
            hint = " (unquoted, YAML read it as a number)" if not isinstance(code, str) else ""
            raise ConfigError(source, key, code,
                              f"a code must be a quoted 4-digit string RRII, e.g. \"0116\"{hint}")
        if not isinstance(spec, dict) or set(spec) - {"field", "unit", "scale"} or "field" not in spec \
                or "unit" not in spec:
            raise ConfigError(source, key, spec, "must be {field: ..., unit: ..., scale: ...} (scale "
                              "optional)")
        name = spec["field"]
        if not isinstance(name, str) or name not in FIELDS:
            raise ConfigError(source, f"{key}.field", name, "unknown field; expected one of "
                              + ", ".join(FIELDS))
        unit, scale, factor = unit_and_scale(source, key, name, spec)
        item = DATE_ITEM if name == "date" else TIME_ITEM
        if name in _MULTI and (scale != 1.0 or code[2:] != item):
            raise ConfigError(source, key, spec, f"{name} must be item {item} of a record (RR05 date, "
                              "RR06 time), scale 1")
        if name not in _MULTI and code[2:] in (DATE_ITEM, TIME_ITEM):
            what = "date (YYMMDD)" if code[2:] == DATE_ITEM else "time (HHMMSS)"
            raise ConfigError(source, f"{key}.field", name, f"item {code[2:]} of every record is its {what}: "
                              f"the frame time is read from it, so it cannot carry {name}")
        if name not in _MULTI and name in by_field:
            raise ConfigError(source, f"{key}.field", name, f"already mapped from code {by_field[name]}")
        by_field[name] = code
        channels[code] = Channel(name, unit, scale, factor, code=code)
    refuse_force_and_ratio(source, "codes", by_field)
    return WitsMap(channels, source)


def load_map(path: str | Path = DEFAULT_MAP_FILE) -> WitsMap:
    """Read and validate a WITS mapping file (:func:`load_mapping`)."""
    return load_mapping(path, "WITS map", parse_map)



@dataclass
class DecoderStats:
    """Counts of :class:`WitsDecoder`: samples made, frames that gave none, values dropped."""

    wob: int = 0
    steering: int = 0
    survey: int = 0
    survey_repeats: int = 0  # record 07 frames with the survey depth already seen
    missing: dict[str, int] = field(default_factory=dict)  # field -> frames where it was null
    dropped: dict[str, int] = field(default_factory=dict)  # sample kind -> samples out of range
    last_dropped: str = ""  # the reason of the last sample dropped

    def miss(self, name: str) -> None:
        self.missing[name] = self.missing.get(name, 0) + 1


@dataclass(frozen=True, slots=True)
class Dropped:
    """A sample the decoder refused: its kind (wob, steering, survey) and the reason, naming the
    field, the SI value and the WITS code it came from."""

    kind: str
    reason: str


class WitsDecoder:
    """Frames -> samples, by a mapping. Stateful only for the survey depth last published.

    Every sample is checked against the advisor's input limits (:mod:`bha_advisor.twin.limits`)
    before it is returned: one out of range (a WOB of 1e308 KDN that is inf N, a negative bit
    depth, a survey at md 1e308 or at 200 deg inclination) is dropped by name and counted, so
    no published sample is one the advisor would reject on its values.

    Args:
        wits_map: The mapping.
        force_max_n: ``actuator.force_max_n`` (N), the force of a 100 % steering ratio.
    """

    def __init__(self, wits_map: WitsMap, force_max_n: float) -> None:
        if not (math.isfinite(force_max_n) and force_max_n > 0.0):
            raise ConfigError(wits_map.source, "actuator.force_max_n", force_max_n, "must be finite and > 0")
        self.map = wits_map
        self.force_max_n = force_max_n
        self.stats = DecoderStats()
        self._last_survey_md: float | None = None

    def _values(self, frame: WitsFrame) -> tuple[dict[str, float | None], dict[str, str]]:
        out: dict[str, float | None] = {}
        raw: dict[str, str] = {}  # field -> "code 0116 = 1e+308 KDN", for the reasons
        for it in frame.items:
            ch = self.map.channels.get(it.code)
            if ch is None or ch.field in _MULTI or ch.field in out:
                continue
            out[ch.field] = None if it.value is None else ch.to_si(it.value)
            raw[ch.field] = f"code {it.code} = {it.value!r} {ch.unit}"
        return out, raw

    def _drop(self, kind: str, problem: str, raw: dict[str, str], names: tuple[str, ...],
              drops: list[Dropped]) -> None:
        where = "; ".join(raw[n] for n in names if n in raw)
        reason = f"{kind} sample dropped: {problem} (from {where})"
        self.stats.dropped[kind] = self.stats.dropped.get(kind, 0) + 1
        self.stats.last_dropped = reason
        drops.append(Dropped(kind, reason))

    def decode(self, frame: WitsFrame) -> list[Sample]:
        """The samples of one frame, stamped with the frame's time (those out of range dropped)."""
        return self.decode_frame(frame)[0]

    def decode_frame(self, frame: WitsFrame) -> tuple[list[Sample], list[Dropped]]:
        """The samples of one frame and the samples dropped as out of range, with their reasons."""
        v, raw = self._values(frame)
        out: list[Sample] = []
        drops: list[Dropped] = []
        t = frame.stamp_ns
        if "wob" in v:
            wob = v["wob"]
            if wob is None:
                self.stats.miss("wob")
            else:
                b = v.get("bit_depth")
                bit = math.nan if b is None else b
                problem = wob_problem(wob, bit)
                if problem:
                    self._drop("wob", problem, raw, ("wob", "bit_depth"), drops)
                else:
                    out.append(WobSample(t, wob, bit))
                    self.stats.wob += 1
        force: float | None = None
        if "steering_force" in v:
            force = v["steering_force"]
        elif "steering_ratio" in v:
            ratio = v["steering_ratio"]
            force = None if ratio is None else ratio * full_command_force_n(self.force_max_n)
        if "steering_force" in v or "steering_ratio" in v:
            if force is None:
                self.stats.miss("steering")
            else:
                tf_v = v.get("toolface")
                tf = math.nan if tf_v is None else tf_v
                problem = steering_problem(force, tf)
                if problem:
                    self._drop("steering", problem, raw, ("steering_force", "steering_ratio", "toolface"),
                               drops)
                else:
                    out.append(SteeringSample(t, force, tf))
                    self.stats.steering += 1
        if "survey_md" in v:
            md, inc, azi = v["survey_md"], v.get("inclination"), v.get("azimuth")
            if md is None or inc is None or azi is None:
                self.stats.miss("survey")
            elif md == self._last_survey_md:
                self.stats.survey_repeats += 1
            elif problem := survey_problem(md, inc, azi):
                self._drop("survey", problem, raw, ("survey_md", "inclination", "azimuth"), drops)
            else:
                self._last_survey_md = md
                out.append(SurveySample(t, md, inc, azi))
                self.stats.survey += 1
        return out, drops


def _time_items(wits_map: WitsMap, record: str, stamp_ns: int) -> list[WitsItem]:
    date_code, time_code = record + DATE_ITEM, record + TIME_ITEM
    if date_code not in wits_map.channels or time_code not in wits_map.channels:
        return []
    d, t = time_values(stamp_ns)
    return [WitsItem(date_code, d), WitsItem(time_code, t)]


def _required(wits_map: WitsMap, name: str) -> Channel:
    code = wits_map.code_of(name)
    if code is None:
        raise ConfigError(wits_map.source, "codes", name, f"the mapping has no code for {name}")
    return wits_map.channels[code]


def _opt(wits_map: WitsMap, name: str, si: float) -> list[WitsItem]:
    code = wits_map.code_of(name)
    if code is None:
        return []
    ch = wits_map.channels[code]
    return [WitsItem(code, None if math.isnan(si) else ch.from_si(si))]


def encode_sample(s: Sample, wits_map: WitsMap, force_max_n: float) -> WitsFrame:
    """The WITS0 frame of one sample by a mapping (the rig simulator's side).

    The frame carries the date and time items of the main code's record when the mapping has
    them (else the receiver stamps it on arrival). Values are in the mapping's units.

    Raises:
        ConfigError: the mapping has no code for a field the sample needs.
    """
    if isinstance(s, WobSample):
        ch = _required(wits_map, "wob")
        main = [WitsItem(ch.code, ch.from_si(s.wob_n)), *_opt(wits_map, "bit_depth", s.bit_depth_m)]
    elif isinstance(s, SteeringSample):
        if wits_map.code_of("steering_force") is not None:
            ch = _required(wits_map, "steering_force")
            main = [WitsItem(ch.code, ch.from_si(s.force_n))]
        else:
            ch = _required(wits_map, "steering_ratio")
            main = [WitsItem(ch.code, ch.from_si(s.force_n / full_command_force_n(force_max_n)))]
        main += _opt(wits_map, "toolface", s.toolface_rad)
    else:
        ch = _required(wits_map, "survey_md")
        inc, azi = _required(wits_map, "inclination"), _required(wits_map, "azimuth")
        main = [WitsItem(ch.code, ch.from_si(s.md_m)), WitsItem(inc.code, inc.from_si(s.inclination_rad)),
                WitsItem(azi.code, azi.from_si(s.azimuth_rad))]
    return WitsFrame(tuple(_time_items(wits_map, ch.code[:2], s.stamp_ns) + main), s.stamp_ns, True)
