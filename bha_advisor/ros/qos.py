"""The named QoS profiles of the advisor's topics, shared by the node and play/record."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def advisory_qos(depth: int = 1) -> QoSProfile:
    """Advisories: reliable and transient-local; depth 1 latches the newest for late joiners."""
    return QoSProfile(  # type: ignore[no-untyped-call]  # rclpy: QoSProfile(**kwargs) is untyped
        history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL)


LATCHED_QOS = advisory_qos(1)
SURVEY_QOS = QoSProfile(  # type: ignore[no-untyped-call]
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS_QOS = QoSProfile(  # type: ignore[no-untyped-call]
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)


def input_qos(depth: int) -> QoSProfile:
    """Sensor-like inputs (WOB, steering): reliable, volatile, a bounded queue."""
    return QoSProfile(  # type: ignore[no-untyped-call]
        history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE)
