"""The rclpy QoS profiles of the advisor's topics, built from the one table of :mod:`bha_advisor.msgs.qos`.

History, depth, reliability and durability come from the table; deadline, lifespan and liveliness
stay at the rmw defaults (the graph reports them as the table's infinite durations and automatic
liveliness).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from bha_advisor.msgs import qos as table


def profile(spec: table.QosSpec) -> QoSProfile:
    """The rclpy profile of a table entry."""
    return QoSProfile(  # type: ignore[no-untyped-call]  # rclpy: QoSProfile(**kwargs) is untyped
        history=HistoryPolicy[spec.history.upper()], depth=spec.depth,
        reliability=ReliabilityPolicy[spec.reliability.upper()],
        durability=DurabilityPolicy[spec.durability.upper()])


def spec_of(qos: QoSProfile) -> table.QosSpec:
    """The table form of an rclpy profile (as the graph reports a publisher's offer)."""
    return table.QosSpec(
        reliability=qos.reliability.name.lower(), durability=qos.durability.name.lower(),
        history=qos.history.name.lower(), depth=int(qos.depth),
        deadline_ns=_ns(qos.deadline.nanoseconds), lifespan_ns=_ns(qos.lifespan.nanoseconds),
        liveliness=qos.liveliness.name.lower(),
        liveliness_lease_duration_ns=_ns(qos.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions))


def _ns(value: int) -> int:
    return min(max(int(value), 0), table.INFINITE_NS)


def advisory_qos(depth: int = table.ADVISORY_DEPTH) -> QoSProfile:
    """Advisories: reliable and transient-local; depth 1 latches the newest for late joiners."""
    return profile(table.advisory(depth))


def input_qos(depth: int) -> QoSProfile:
    """Sensor-like inputs (WOB, steering): reliable, volatile, a bounded queue."""
    return profile(table.sensor_input(depth))


LIVE_INPUT_QOS = profile(table.live_input())
"""WOB and steering from a rig bridge to the node: lossless, the publisher waits (bounded queues)."""
SURVEY_IN_QOS = profile(table.SURVEY_IN)
"""The node's survey subscription: keeps every station it is sent (a few per hour), latched ones too."""
LATCHED_QOS = profile(table.LATCHED)
SURVEY_QOS = profile(table.SURVEY)
DIAGNOSTICS_QOS = profile(table.DIAGNOSTICS)
