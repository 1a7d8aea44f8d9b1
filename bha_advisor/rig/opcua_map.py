"""The OPC UA mapping (field -> node id, unit, scale) and the value <-> sample conversion (pure).

A mapping file is YAML (read by :mod:`bha_advisor.params.safeyaml`)::

    nodes:
      wob: {node: "ns=2;s=Rig.SurfaceWOB", unit: KDN}
      steering_ratio: {node: "ns=2;s=Rig.RSS.SteeringRatio", unit: PCT, scale: 1.0}

Each of our fields (those of :data:`bha_advisor.rig.wits_map.FIELDS` but the WITS date and
time: an OPC UA value carries its own source timestamp) names one variable by its node id in
the OPC UA text form (``ns=<index>;`` or ``nsu=<namespace URI>;``, then ``i=<number>``,
``s=<string>``, ``g=<GUID>`` or ``b=<base64>``), its unit by name (the same units and factors
as the WITS mapping: any other unit is refused, naming the field and the unit) and an
optional scale. The SI value is ``raw * scale * unit factor``.

The rig writes each variable on its own; :class:`Assembler` makes the advisor's samples of
them. A sample is the main variable of a group (``wob``, ``steering_force`` or
``steering_ratio``, ``survey_md``) at a source timestamp, with its companions (``bit_depth``;
``toolface``; ``inclination`` and ``azimuth``) at the same timestamp. Values arrive in any
order across variables (a publish response lists them by monitored item), so a main value
waits until every companion has reported a value at or after its timestamp (or until it
has waited ``hold_s``); a missing companion is then its latest value before the timestamp
(bit depth and toolface: NaN if none; a survey without inclination or azimuth is dropped and
counted). A value with the stamp of one of its variable's latest values is a repeat (a
server sends the current value again to a new subscription) and is skipped. A value that is not a
finite real number (a string, a boolean, NaN) or whose status is not good is refused and
counted by field, never raised: the refused bit depth or toolface of a sample is NaN (a NaN
there is no refusal: it means "not given", as in the messages); a refused main value drops
its sample.
"""

from __future__ import annotations

import base64
import binascii
import math
import re
import uuid
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bha_advisor.errors import ConfigError
from bha_advisor.model.rss_command import full_command_force_n
from bha_advisor.rig.wits_map import FIELDS as WITS_FIELDS
from bha_advisor.rig.wits_map import MappedField, Sample, load_mapping, refuse_force_and_ratio, unit_and_scale
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample

PACKAGE_CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"
DEFAULT_MAP_FILE = PACKAGE_CONFIG_DIR / "opcua_map.yaml"
NS_PER_US = 1000  # ns / us: an OPC UA DateTime reaches a client as a datetime (us)
MAX_NAMESPACE_INDEX = 65535  # UInt16
MAX_NUMERIC_ID = 2**32 - 1  # UInt32
MAX_NODE_ID_CHARS = 4096
HISTORY_VALUES = 4096  # companion values kept per field, to fill a sample that waited
MAX_PENDING = 4096  # main values waiting for companions, per group; beyond it the oldest goes out

FIELDS: dict[str, tuple[dict[str, float], str]] = {
    k: v for k, v in WITS_FIELDS.items() if k not in ("date", "time")}
OPTIONAL_COMPANIONS = frozenset({"bit_depth", "toolface"})  # NaN when not given
GROUPS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # group -> (main fields (one of), companions)
    "wob": (("wob",), ("bit_depth",)),
    "steering": (("steering_force", "steering_ratio"), ("toolface",)),
    "survey": (("survey_md",), ("inclination", "azimuth")),
}
GROUP_OF = {f: g for g, (mains, comps) in GROUPS.items() for f in (*mains, *comps)}

_NS = re.compile(r"(?:ns=(?P<ns>[0-9]+)|nsu=(?P<nsu>[^;]+));")
_ID = re.compile(r"(?P<kind>[isgb])=(?P<ident>.+)", re.DOTALL)


@dataclass(frozen=True)
class NodeRef:
    """A node id in text form, validated: namespace by index or URI, identifier kind and text."""

    text: str
    namespace_index: int | None  # None when given by URI
    namespace_uri: str | None
    kind: str  # i, s, g or b
    identifier: str


def parse_node_id(text: object) -> NodeRef:
    """Validate an OPC UA node id in text form (``ns=2;s=Rig.SurfaceWOB``, ``i=2258``, ...).

    Raises:
        ValueError: naming what is wrong with it.
    """
    if not isinstance(text, str) or not text or len(text) > MAX_NODE_ID_CHARS:
        raise ValueError(f"must be a node id string of 1-{MAX_NODE_ID_CHARS} characters")
    rest, ns_uri = text, None
    ns_index: int | None = 0
    m = _NS.match(text)
    if m is not None:
        rest = text[m.end():]
        if m.group("nsu") is not None:
            ns_uri, ns_index = m.group("nsu"), None
        else:
            ns_index = int(m.group("ns"))
            if ns_index > MAX_NAMESPACE_INDEX:
                raise ValueError(f"namespace index {ns_index} is above {MAX_NAMESPACE_INDEX}")
    elif text.startswith(("ns=", "nsu=")):
        raise ValueError("namespace must be ns=<number>; or nsu=<URI>;")
    idm = _ID.fullmatch(rest)
    if idm is None:
        raise ValueError("identifier must be i=<number>, s=<string>, g=<GUID> or b=<base64>")
    kind, ident = idm.group("kind"), idm.group("ident")
    if kind == "i" and not (ident.isascii() and ident.isdigit() and int(ident) <= MAX_NUMERIC_ID):
        raise ValueError(f"numeric identifier {ident!r} must be an integer 0-{MAX_NUMERIC_ID}")
    if kind == "g":
        try:
            uuid.UUID(ident)
        except ValueError:
            raise ValueError(f"GUID identifier {ident!r} is not a GUID") from None
    if kind == "b":
        try:
            base64.b64decode(ident, validate=True)
        except (binascii.Error, ValueError):
            raise ValueError(f"opaque identifier {ident!r} is not base64") from None
    return NodeRef(text, ns_index, ns_uri, kind, ident)


@dataclass(frozen=True)
class Channel(MappedField):
    """One mapped field, by its OPC UA node."""

    node: NodeRef = field(kw_only=True)


@dataclass(frozen=True)
class OpcuaMap:
    """A validated mapping: field -> channel."""

    channels: Mapping[str, Channel]
    source: str = "<memory>"

    def main_of(self, group: str) -> str | None:
        """The mapped main field of a group, or None."""
        return next((f for f in GROUPS[group][0] if f in self.channels), None)


def parse_map(raw: Any, source: str = "<memory>") -> OpcuaMap:
    """Validate a parsed mapping document.

    Raises:
        ConfigError: naming the source, the key and the value.
    """
    if not isinstance(raw, dict) or set(raw) != {"nodes"} or not isinstance(raw["nodes"], dict):
        raise ConfigError(source, "<document>", type(raw).__name__ if not isinstance(raw, dict)
                          else sorted(map(str, raw)), "must be a mapping with one key 'nodes'")
    channels: dict[str, Channel] = {}
    seen: dict[str, str] = {}
    for name, spec in raw["nodes"].items():
        key = f"nodes.{name}"
        if not isinstance(name, str) or name not in FIELDS:
            raise ConfigError(source, key, name, "unknown field; expected one of " + ", ".join(FIELDS))
        if not isinstance(spec, dict) or set(spec) - {"node", "unit", "scale"} or "node" not in spec \
                or "unit" not in spec:
            raise ConfigError(source, key, spec,
                              "must be {node: ..., unit: ..., scale: ...} (scale optional)")
        try:
            node = parse_node_id(spec["node"])
        except ValueError as exc:
            raise ConfigError(source, f"{key}.node", spec["node"], str(exc)) from None
        if node.text in seen:
            raise ConfigError(source, f"{key}.node", node.text, f"already the node of {seen[node.text]}")
        seen[node.text] = name
        channels[name] = Channel(name, *unit_and_scale(source, key, name, spec), node=node)
    refuse_force_and_ratio(source, "nodes", channels)
    for group, (mains, comps) in GROUPS.items():
        if not any(m in channels for m in mains):
            orphans = [c for c in comps if c in channels]
            if orphans:
                raise ConfigError(source, f"nodes.{orphans[0]}", orphans[0],
                                  f"needs {' or '.join(mains)} mapped too ({group} samples)")
    if "survey_md" in channels and not {"inclination", "azimuth"} <= set(channels):
        raise ConfigError(source, "nodes.survey_md", "survey_md", "needs inclination and azimuth mapped too")
    if not any(channels.get(m) for mains, _ in GROUPS.values() for m in mains):
        raise ConfigError(source, "nodes", sorted(channels), "maps no wob, steering or survey_md node")
    return OpcuaMap(channels, source)


def load_map(path: str | Path = DEFAULT_MAP_FILE) -> OpcuaMap:
    """Read and validate an OPC UA mapping file (:func:`~bha_advisor.rig.wits_map.load_mapping`)."""
    return load_mapping(path, "OPC UA map", parse_map)


def wire_stamp_ns(stamp_ns: int) -> int:
    """A stamp as it reaches a client through OPC UA (whole microseconds, rounded down)."""
    return stamp_ns - stamp_ns % NS_PER_US


def check_value(raw: object) -> float | str:
    """A raw variable value as a float, or the reason it is refused (a bool, a string, NaN, ...)."""
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        return f"wrong type {type(raw).__name__} ({_short(raw)})"
    value = float(raw)
    if not math.isfinite(value):
        return f"not a finite number ({value})"
    return value


def _short(raw: object) -> str:
    text = repr(raw)
    return text if len(text) <= 40 else text[:40] + "..."


@dataclass
class AssemblerStats:
    """Counts of :class:`Assembler`: values taken and refused, samples made and dropped."""

    values: int = 0
    published: dict[str, int] = field(default_factory=lambda: {g: 0 for g in GROUPS})
    refused: dict[str, int] = field(default_factory=dict)  # field -> refused values
    last_refusal: str = ""  # "field: reason" of the latest
    incomplete_surveys: int = 0  # survey depths without inclination or azimuth
    survey_repeats: int = 0  # survey depths already published
    overflow: int = 0  # main values sent out early because too many waited
    repeats: int = 0  # values with a stamp their variable had already (re-sent)


class Assembler:
    """Variable values -> the advisor's samples, by a mapping (see the module docstring).

    Args:
        opcua_map: The mapping.
        force_max_n: ``actuator.force_max_n`` (N), the force of a 100 % steering ratio.
        hold_s: Longest wait (s of the caller's clock) of a main value for its companions.
    """

    def __init__(self, opcua_map: OpcuaMap, force_max_n: float, hold_s: float = 1.0) -> None:
        if not (math.isfinite(force_max_n) and force_max_n > 0.0):
            raise ConfigError(opcua_map.source, "actuator.force_max_n", force_max_n, "must be finite and > 0")
        if not (math.isfinite(hold_s) and hold_s >= 0.0):
            raise ConfigError(opcua_map.source, "hold_s", hold_s, "must be finite and >= 0")
        self.map = opcua_map
        self.force_max_n = force_max_n
        self.hold_s = hold_s
        self.stats = AssemblerStats()
        # companion field -> (stamp, SI value or NaN if refused), in arrival order
        self._history: dict[str, deque[tuple[int, float]]] = {
            f: deque(maxlen=HISTORY_VALUES) for f in opcua_map.channels if f not in _MAINS}
        # group -> stamp -> (SI main value, arrival time)
        self._pending: dict[str, dict[int, tuple[float, float]]] = {g: {} for g in GROUPS}
        self._latest: dict[str, int] = {}  # companion field -> latest stamp seen
        # field -> stamps of its latest values taken (insertion-ordered, bounded)
        self._seen: dict[str, dict[int, None]] = {f: {} for f in opcua_map.channels}
        self._absent: frozenset[str] = frozenset()
        self._last_survey_md: float | None = None

    def feed(self, name: str, raw: object, stamp_ns: int, now_s: float, good: bool = True,
             status: str = "") -> list[Sample]:
        """One value of the variable mapped to ``name``; returns the samples it completes.

        ``good`` is the value's OPC UA status (``status`` its name, for the refusal text).
        """
        ch = self.map.channels[name]
        self.stats.values += 1
        seen = self._seen[name]
        if stamp_ns in seen:  # a server re-sends the current value to a new subscription
            self.stats.repeats += 1
            return []
        seen[stamp_ns] = None
        if len(seen) > HISTORY_VALUES:
            del seen[next(iter(seen))]
        checked = check_value(raw) if good else f"status {status or 'not good'}"
        if name in OPTIONAL_COMPANIONS and isinstance(raw, float) and math.isnan(raw) and good:
            checked = math.nan  # NaN: not given (as in the message)
        if isinstance(checked, str):
            self.refuse(name, checked)
            si = math.nan
        else:
            si = ch.to_si(checked)
        group = GROUP_OF[name]
        if name in _MAINS:
            if not math.isnan(si):
                pending = self._pending[group]
                pending[stamp_ns] = (si, now_s)
                if len(pending) > MAX_PENDING:
                    self.stats.overflow += 1
                    return self._flush(group, now_s, force_oldest=True)
        else:
            self._history[name].append((stamp_ns, si))
            self._latest[name] = max(stamp_ns, self._latest.get(name, stamp_ns))
        return self._flush(group, now_s)

    def set_absent(self, names: frozenset[str]) -> None:
        """The mapped companions whose variables the server lacks: no sample waits for them."""
        self._absent = frozenset(names)

    def flush_due(self, now_s: float) -> list[Sample]:
        """The samples whose main values have waited ``hold_s`` or more (call it now and then)."""
        out: list[Sample] = []
        for group in GROUPS:
            out += self._flush(group, now_s)
        return out

    def refuse(self, name: str, reason: str) -> None:
        """Count a refused value of a field (``reason`` names what was wrong with it)."""
        self.stats.refused[name] = self.stats.refused.get(name, 0) + 1
        self.stats.last_refusal = f"{name}: {reason}"

    def _ready(self, group: str, stamp_ns: int) -> bool:
        """Every mapped companion has reported a value at or after the stamp."""
        for comp in GROUPS[group][1]:
            if comp in self._history and comp not in self._absent and self._latest.get(comp, -1) < stamp_ns:
                return False
        return True

    def _companion(self, name: str, stamp_ns: int) -> float | None:
        """The value of a companion at a stamp: exact, else the latest before; None if none.

        Searched from the newest back: the exact one is near the end."""
        hist = self._history.get(name)
        if hist is None:
            return None
        best: tuple[int, float] | None = None
        for t, v in reversed(hist):
            if t == stamp_ns:
                return v
            if t < stamp_ns and (best is None or t > best[0]):
                best = (t, v)
        return None if best is None else best[1]

    def _flush(self, group: str, now_s: float, force_oldest: bool = False) -> list[Sample]:
        pending = self._pending[group]
        out: list[Sample] = []
        for stamp in sorted(pending):
            main, arrived = pending[stamp]
            due = now_s - arrived >= self.hold_s or force_oldest
            if not (due or self._ready(group, stamp)):
                break  # later ones wait behind it: samples leave in stamp order
            del pending[stamp]
            force_oldest = False
            sample = self._sample(group, stamp, main)
            if sample is not None:
                out.append(sample)
        return out

    def _sample(self, group: str, stamp: int, main: float) -> Sample | None:
        if group == "wob":
            bit = self._companion("bit_depth", stamp)
            self.stats.published[group] += 1
            return WobSample(stamp, main, math.nan if bit is None else bit)
        if group == "steering":
            full = full_command_force_n(self.force_max_n)
            force = main if self.map.main_of("steering") == "steering_force" else main * full
            tf = self._companion("toolface", stamp)
            self.stats.published[group] += 1
            return SteeringSample(stamp, force, math.nan if tf is None else tf)
        inc, azi = self._companion("inclination", stamp), self._companion("azimuth", stamp)
        if inc is None or azi is None or math.isnan(inc) or math.isnan(azi):
            self.stats.incomplete_surveys += 1
            return None
        if main == self._last_survey_md:
            self.stats.survey_repeats += 1
            return None
        self._last_survey_md = main
        self.stats.published[group] += 1
        return SurveySample(stamp, main, inc, azi)


_MAINS = frozenset(m for mains, _ in GROUPS.values() for m in mains)


def sample_writes(s: Sample, opcua_map: OpcuaMap, force_max_n: float) -> list[tuple[str, float]]:
    """The (field, raw value) writes of one sample by a mapping, companions first (the rig
    simulator's side). Unmapped companions are left out; a NaN companion is written as NaN.

    Raises:
        ConfigError: the mapping has no node for the sample's main field.
    """
    def raw(name: str, si: float) -> float:
        return opcua_map.channels[name].from_si(si)

    if isinstance(s, WobSample):
        main, si, comps = "wob", s.wob_n, {"bit_depth": s.bit_depth_m}
    elif isinstance(s, SteeringSample):
        main = opcua_map.main_of("steering") or "steering_force"
        si = s.force_n if main == "steering_force" else s.force_n / full_command_force_n(force_max_n)
        comps = {"toolface": s.toolface_rad}
    else:
        main, si, comps = "survey_md", s.md_m, {"inclination": s.inclination_rad, "azimuth": s.azimuth_rad}
    if main not in opcua_map.channels:
        raise ConfigError(opcua_map.source, "nodes", main, f"the mapping has no node for {main}")
    out = [(c, raw(c, v)) for c, v in comps.items() if c in opcua_map.channels]
    return [*out, (main, raw(main, si))]


