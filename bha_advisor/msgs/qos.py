"""The QoS table of the advisor's topics (no ROS needed), and its rosbag2 YAML form.

One table for every place that offers or records a topic: the node and the bridges build their
``rclpy`` profiles from it (:mod:`bha_advisor.ros.profiles`), ``play`` offers it, and every bag we
write carries it in each channel's ``offered_qos_profiles`` (the MCAP ``ros2`` profile) and in
``metadata.yaml``, so that ``ros2 bag play`` offers a latched topic as transient local.

A profile is written as rosbag2 (Jazzy, metadata version 9) writes one: the policies by their
rmw names (``keep_last``, ``reliable``, ``transient_local``, ``automatic``) and durations as
``{sec, nsec}``. The node leaves deadline, lifespan and liveliness at the rmw defaults, which the
ROS graph reports as an infinite duration (``RMW_DURATION_INFINITE``: 9223372036 s 854775807 ns)
and automatic liveliness; the table holds those reported values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from bha_advisor.errors import BhaAdvisorError
from bha_advisor.params.safeyaml import parse_yaml
from bha_advisor.units import NS_PER_S

INFINITE_NS = 2**63 - 1  # ns: RMW_DURATION_INFINITE, the duration the graph reports for "default"
HISTORY = ("system_default", "keep_last", "keep_all", "unknown")  # by rmw enum value
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
LIVELINESS = ("system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown", "best_available")
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
_KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
         "liveliness_lease_duration", "avoid_ros_namespace_conventions")
MAX_PROFILES = 1000  # profiles in one offered_qos_profiles text (a topic has one per publisher)

ADVISORY_DEPTH = 1  # messages: the newest advisory is latched for late joiners
INPUT_DEPTH = 100  # messages: the bounded queue of the WOB and steering topics
SURVEY_DEPTH = 10  # messages: surveys latched for late joiners
DIAGNOSTICS_DEPTH = 10  # messages


class QosError(BhaAdvisorError, ValueError):
    """An ``offered_qos_profiles`` text cannot be read: names the profile, the key and the value."""


@dataclass(frozen=True)
class QosSpec:
    """One offered QoS profile. Policies by their rmw names; durations in ns."""

    reliability: str
    durability: str
    history: str = "keep_last"
    depth: int = 0
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for key, names in (("history", HISTORY), ("reliability", RELIABILITY),
                           ("durability", DURABILITY), ("liveliness", LIVELINESS)):
            if getattr(self, key) not in names:
                raise QosError(f"QoS {key} {getattr(self, key)!r}: allowed {', '.join(names)}")
        for key in ("deadline_ns", "lifespan_ns", "liveliness_lease_duration_ns", "depth"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= INFINITE_NS:
                raise QosError(f"QoS {key} {value!r}: must be an integer in [0, {INFINITE_NS}]")

    def as_dict(self) -> dict[str, Any]:
        """The profile as rosbag2 writes it (keys in rosbag2's order)."""
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _duration(self.deadline_ns),
            "lifespan": _duration(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }


def _duration(ns: int) -> dict[str, int]:
    return {"sec": ns // NS_PER_S, "nsec": ns % NS_PER_S}


def advisory(depth: int = ADVISORY_DEPTH) -> QosSpec:
    """Advisories and the calibration state: reliable, transient local (latched)."""
    return QosSpec("reliable", "transient_local", depth=depth)


def sensor_input(depth: int = INPUT_DEPTH) -> QosSpec:
    """Sensor-like inputs (WOB, steering): reliable, volatile, a bounded queue."""
    return QosSpec("reliable", "volatile", depth=depth)


def live_input() -> QosSpec:
    """The WOB and steering link of a live rig (bridge to node): reliable, volatile, keep all.

    Nothing is dropped between the bridge and the node: a reader that falls behind stops
    acknowledging once its queue holds the DDS's resource limit (Fast DDS: 5,000 samples by
    default), the writer's queue fills to the same bound and the bridge's next publish waits
    (it stops reading the rig link, so TCP holds the rig back). Memory stays bounded on both ends.
    """
    return QosSpec("reliable", "volatile", history="keep_all", depth=0)


LATCHED = advisory(1)
SURVEY = QosSpec("reliable", "transient_local", depth=SURVEY_DEPTH)
SURVEY_IN = QosSpec("reliable", "transient_local", history="keep_all")  # the node keeps every station sent
DIAGNOSTICS = QosSpec("reliable", "volatile", depth=DIAGNOSTICS_DEPTH)

_BY_TYPE = {  # the QoS the advisor and its tools offer, by message type
    "bha_advisor_msgs/msg/SurveyStation": SURVEY,
    "bha_advisor_msgs/msg/ContinuousInclination": sensor_input(),  # dense, like WOB: not latched
    "bha_advisor_msgs/msg/Advisory": advisory(),
    "bha_advisor_msgs/msg/CalibrationState": LATCHED,
    "diagnostic_msgs/msg/DiagnosticArray": DIAGNOSTICS,
}


def offered_qos(type_name: str) -> QosSpec:
    """The profile the node (or the bridge, or ``play``) offers on a topic of this type.

    Surveys, advisories and the calibration state are latched; other types (WOB, steering,
    continuous inclination) are sensor-like inputs.
    """
    return _BY_TYPE.get(type_name, sensor_input())


def dump_profiles(profiles: Sequence[QosSpec]) -> str:
    """The ``offered_qos_profiles`` text of an MCAP channel: a YAML list, as rosbag2 writes it."""
    lines: list[str] = []
    for p in profiles:
        d = p.as_dict()
        for k, key in enumerate(_KEYS):
            lead = "- " if k == 0 else "  "
            value = d[key]
            if isinstance(value, dict):
                lines.append(f"{lead}{key}:")
                lines.append(f"    sec: {value['sec']}")
                lines.append(f"    nsec: {value['nsec']}")
            elif isinstance(value, bool):
                lines.append(f"{lead}{key}: {'true' if value else 'false'}")
            else:
                lines.append(f"{lead}{key}: {value}")
    return "\n".join(lines)


def _policy(where: str, item: dict[str, Any], key: str, names: tuple[str, ...]) -> str:
    value = item[key]
    if isinstance(value, bool):
        raise QosError(f"{where}: {key} {value!r} is not a policy")
    if isinstance(value, int):  # metadata versions before 9 wrote the rmw enum value
        if not 0 <= value < len(names):
            raise QosError(f"{where}: {key} {value} is not one of 0..{len(names) - 1}")
        return names[value]
    if not isinstance(value, str) or value.lower() not in names:
        raise QosError(f"{where}: {key} {str(value)[:40]!r}: allowed {', '.join(names)}")
    return value.lower()


def _nanoseconds(where: str, item: dict[str, Any], key: str) -> int:
    d = item[key]
    if not isinstance(d, dict) or set(d) != {"sec", "nsec"}:
        raise QosError(f"{where}: {key} must be a mapping of sec and nsec")
    sec, nsec = d["sec"], d["nsec"]
    for part, v in (("sec", sec), ("nsec", nsec)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise QosError(f"{where}: {key}.{part} {str(v)[:40]!r} must be an integer >= 0")
    return int(min(sec * NS_PER_S + nsec, INFINITE_NS))


def profiles_from_data(items: Any, source: str = "offered_qos_profiles") -> tuple[QosSpec, ...]:
    """Profiles from a parsed YAML list (of ``metadata.yaml``, or of a channel's text).

    Raises:
        QosError: not a list of profiles, a key missing, or a value out of its range.
    """
    if items is None or items == "":
        return ()
    if not isinstance(items, list):
        raise QosError(f"{source}: must be a list of QoS profiles, not {type(items).__name__}")
    if len(items) > MAX_PROFILES:
        raise QosError(f"{source}: {len(items)} profiles (at most {MAX_PROFILES})")
    out = []
    for n, item in enumerate(items):
        where = f"{source}[{n}]"
        if not isinstance(item, dict):
            raise QosError(f"{where}: must be a mapping")
        missing = [k for k in _KEYS if k not in item]
        if missing:
            raise QosError(f"{where}: missing {', '.join(missing)}")
        depth = item["depth"]
        if isinstance(depth, bool) or not isinstance(depth, int) or not 0 <= depth <= INFINITE_NS:
            raise QosError(f"{where}: depth {str(depth)[:40]!r} must be an integer >= 0")
        avoid = item["avoid_ros_namespace_conventions"]
        if not isinstance(avoid, bool):
            raise QosError(f"{where}: avoid_ros_namespace_conventions {str(avoid)[:40]!r} "
                           "must be true or false")
        out.append(QosSpec(
            reliability=_policy(where, item, "reliability", RELIABILITY),
            durability=_policy(where, item, "durability", DURABILITY),
            history=_policy(where, item, "history", HISTORY),
            depth=depth,
            deadline_ns=_nanoseconds(where, item, "deadline"),
            lifespan_ns=_nanoseconds(where, item, "lifespan"),
            liveliness=_policy(where, item, "liveliness", LIVELINESS),
            liveliness_lease_duration_ns=_nanoseconds(where, item, "liveliness_lease_duration"),
            avoid_ros_namespace_conventions=avoid,
        ))
    return tuple(out)


def parse_profiles(text: str, source: str = "offered_qos_profiles") -> tuple[QosSpec, ...]:
    """The profiles of an ``offered_qos_profiles`` text (the safe, bounded YAML reader).

    Raises:
        QosError: the text is not YAML, or not a list of profiles.
    """
    if not text.strip():
        return ()
    try:
        items = parse_yaml(text, source)
    except BhaAdvisorError as exc:
        raise QosError(str(exc)) from None
    return profiles_from_data(items, source)
