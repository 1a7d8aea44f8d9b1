"""What the rig bridges share: their parameters' form, the input publishers and ``main``.

The WITS bridge (:mod:`bha_advisor.ros.wits_bridge`) and the OPC UA bridge
(:mod:`bha_advisor.ros.opcua_bridge`) publish the same samples on the same topics with the
advisor's QoS; :class:`SamplePublishers` is that one publishing path, which counts (never
raises) a sample that cannot become a message (a stamp outside builtin_interfaces/Time), and
whose first sample of each topic waits until every subscriber acknowledged it
(:class:`bha_advisor.ros.matching.DeliveryGate`: nothing published after it is lost or
reordered at a subscriber matched before).
:func:`run_bridge` is their console-script loop: loopback DDS by default, exit 2 on bad
settings, SIGINT/SIGTERM stop it cleanly. :func:`check_param_names` refuses a misspelt
parameter of a bridge's own prefix, from the command line, overrides or a params file.
"""

from __future__ import annotations

import difflib
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from bha_advisor_msgs.msg import SteeringCommand, SurveyStation, WeightOnBit
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import ok, try_shutdown

from bha_advisor.errors import BhaAdvisorError
from bha_advisor.params.safeyaml import read_yaml
from bha_advisor.params.table import ParameterError
from bha_advisor.rig.wits_map import Sample
from bha_advisor.ros.convert import steering_to_msg, survey_to_msg, wob_to_msg
from bha_advisor.ros.dds import use_loopback_by_default
from bha_advisor.ros.matching import DeliveryGate, wait_for_subscribers
from bha_advisor.ros.node import ros_parameter_arguments
from bha_advisor.ros.profiles import DIAGNOSTICS_QOS, SURVEY_QOS, input_qos
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample

DIAGNOSTICS_TOPIC = "/diagnostics"
SPIN_SLICE_S = 0.1  # s
MATCH_WAIT_S = 10.0  # s the inputs get to find a subscriber, and a subscriber to acknowledge a first sample
OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
ROS_PARAMS_KEY = "ros__parameters"


@dataclass(frozen=True)
class BridgeParam:
    name: str
    default: float | int | str
    description: str
    low: float | None = None
    high: float | None = None


def descriptor(p: BridgeParam) -> ParameterDescriptor:
    """A read-only descriptor with the parameter's range (integer or floating point)."""
    d = ParameterDescriptor(name=p.name, description=p.description, read_only=True)
    if p.low is not None and p.high is not None:
        if isinstance(p.default, int):
            d.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high), step=1)]
        elif isinstance(p.default, float):
            d.floating_point_range = [FloatingPointRange(from_value=p.low, to_value=p.high, step=0.0)]
    return d


def _flat_names(prefix: str, tree: Any, out: list[str]) -> None:
    if isinstance(tree, dict):
        for key, sub in tree.items():
            _flat_names(f"{prefix}{key}.", sub, out)
    else:
        out.append(prefix[:-1])


def _params_file_names(path: str, node_names: Sequence[str]) -> list[str]:
    """The parameter names a ROS params file gives the bridge (its own and ``/**`` sections)."""
    doc = read_yaml(path)
    names: list[str] = []
    if not isinstance(doc, dict):
        return names
    wanted = {*node_names, *("/" + n.lstrip("/") for n in node_names), "/**"}
    for key, section in doc.items():
        if str(key) in wanted and isinstance(section, dict) and isinstance(section.get(ROS_PARAMS_KEY), dict):
            _flat_names("", section[ROS_PARAMS_KEY], names)
    return names


def check_param_names(argv: Sequence[str], override_names: Sequence[str], node_names: Sequence[str],
                      prefix: str, known: frozenset[str], node_label: str) -> None:
    """Refuse a ``<prefix>*`` parameter the bridge does not declare, from any source (rcl ignores
    an undeclared one without a word, so a typo such as ``wits.hots`` would leave the default).

    Other names are not the bridge's to judge: a params file shared with the advisor node holds
    the advisor's parameters too.

    Raises:
        ParameterError: naming the unknown parameter and the closest known one.
        ConfigError: a params file that cannot be read.
    """
    files, given = ros_parameter_arguments(argv)
    own = [n.split(":", 1)[1] if ":" in n else n for n in given
           if ":" not in n or n.split(":", 1)[0] in node_names]
    for source, names in (("--ros-args -p", own), ("parameter_overrides", list(override_names)),
                          *((path, _params_file_names(path, node_names)) for path in files)):
        unknown = sorted(n for n in names if n.startswith(prefix) and n not in known)
        if unknown:
            close = difflib.get_close_matches(unknown[0], sorted(known), n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise ParameterError(unknown[0], source, f"unknown parameter of {node_label}{hint}")


class SamplePublishers:
    """The ``wob``, steering and ``survey`` publishers of a bridge, and ``/diagnostics``."""

    def __init__(self, node: Node, wob_topic: str, steering_topic: str, survey_topic: str,
                 depth: int) -> None:
        self._wob = node.create_publisher(WeightOnBit, wob_topic, input_qos(depth))
        self._steer = node.create_publisher(SteeringCommand, steering_topic, input_qos(depth))
        self._survey = node.create_publisher(SurveyStation, survey_topic, SURVEY_QOS)
        self._diag = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self._node = node
        self._gate = DeliveryGate(MATCH_WAIT_S)
        self.errors = 0  # samples that could not be published

    def wait_for_subscribers(self, stop: threading.Event | None = None) -> list[str]:
        """Wait (up to MATCH_WAIT_S) until each input has a subscriber; the topics without one."""
        pubs = {p.topic_name: p for p in (self._wob, self._steer, self._survey)}
        return wait_for_subscribers(pubs, MATCH_WAIT_S, stop=stop)

    def subscriber_counts(self) -> dict[str, str]:
        """``subscribers<topic>``: each input's matched subscriptions, for the diagnostics."""
        return {f"subscribers{p.topic_name}": str(p.get_subscription_count())
                for p in (self._wob, self._steer, self._survey)}

    def publish(self, s: Sample) -> str:
        """Publish one sample; returns "" or why it could not be (counted in ``errors``), or
        that its topic's first sample was not acknowledged in time (published all the same)."""
        try:
            if isinstance(s, WobSample):
                pub, msg = self._wob, wob_to_msg(s)
            elif isinstance(s, SteeringSample):
                pub, msg = self._steer, steering_to_msg(s)
            elif isinstance(s, SurveySample):
                pub, msg = self._survey, survey_to_msg(s)
            else:
                return ""
            acknowledged = self._gate.publish(pub, msg)
        except Exception as exc:  # e.g. a stamp outside builtin_interfaces/Time's range
            self.errors += 1
            return f"cannot publish {type(s).__name__} stamped {s.stamp_ns} ns: {exc}"
        if not acknowledged:
            return (f"{pub.topic_name}: a subscriber did not acknowledge the first sample "
                    f"within {MATCH_WAIT_S:g} s")
        return ""

    def diagnostics(self, level: int, name: str, hardware_id: str, message: str,
                    values: dict[str, str]) -> None:
        """Publish one status on ``/diagnostics`` (nothing if the context is shutting down)."""
        st = DiagnosticStatus(level=bytes([level]), name=name, hardware_id=hardware_id, message=message,
                              values=[KeyValue(key=k, value=v) for k, v in values.items()])
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self._node.get_clock().now().to_msg()
        try:
            self._diag.publish(arr)
        except Exception:  # the context is shutting down
            pass


def run_bridge(make: Callable[[], Node], node_name: str, args: list[str] | None = None) -> int:
    """Run a bridge node until SIGINT/SIGTERM: exit 0, or 2 on bad settings (one line, no traceback)."""
    stop = threading.Event()
    use_loopback_by_default()  # before the first DDS participant: sockets on 127.0.0.1, as the node
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:
        print(f"{node_name}: error: cannot parse the ROS arguments: {exc}", file=sys.stderr)
        return 2
    handler: Callable[..., None] = lambda *_: stop.set()  # noqa: E731
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handler)
    node: Node | None = None
    executor: SingleThreadedExecutor | None = None
    try:
        try:
            node = make()
        except (BhaAdvisorError, rclpy.exceptions.ParameterException) as exc:
            print(f"{node_name}: error: {exc}", file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and ok():
            executor.spin_once(timeout_sec=SPIN_SLICE_S)
        node.get_logger().info("shutting down")  # type: ignore[no-untyped-call]
        return 0
    finally:
        if node is not None:
            node.destroy_node()  # type: ignore[no-untyped-call]
        if executor is not None:
            executor.shutdown()
        try_shutdown()
