"""What the rig bridges share: their parameters' form, the input publishers and ``main``.

The WITS bridge (:mod:`bha_advisor.ros.wits_bridge`) and the OPC UA bridge
(:mod:`bha_advisor.ros.opcua_bridge`) publish the same samples on the same topics with the
advisor's QoS; :class:`SamplePublishers` is that one publishing path, which counts (never
raises) a sample that cannot become a message (a stamp outside builtin_interfaces/Time), and
whose first sample of each topic waits until every subscriber acknowledged it
(:class:`bha_advisor.ros.matching.DeliveryGate`: nothing published after it is lost or
reordered at a subscriber matched before).
:class:`RigBridge` is the node both are: the parameters, the publishers, the link state,
the worker thread, the error log and the link-down status. :func:`run_bridge` is their
console-script loop: loopback DDS by default, exit 2 on bad
settings, SIGINT/SIGTERM stop it cleanly. :func:`check_param_names` refuses a misspelt
parameter of a bridge's own prefix, from the command line, overrides or a params file.
"""

from __future__ import annotations

import difflib
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from bha_advisor_msgs.msg import SteeringCommand, SurveyStation, WeightOnBit
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import try_shutdown

from bha_advisor.errors import BhaAdvisorError
from bha_advisor.params.safeyaml import read_yaml
from bha_advisor.params.table import SPECS, ParameterError
from bha_advisor.rig.wits_map import Sample
from bha_advisor.ros.convert import steering_to_msg, survey_to_msg, wob_to_msg
from bha_advisor.ros.dds import use_loopback_by_default
from bha_advisor.ros.matching import DeliveryGate, wait_for_subscribers
from bha_advisor.ros.node import ros_parameter_arguments, spin_until_stopped
from bha_advisor.ros.profiles import DIAGNOSTICS_QOS, LIVE_INPUT_QOS, SURVEY_QOS, input_qos
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample

DIAGNOSTICS_TOPIC = "/diagnostics"
MATCH_WAIT_S = 10.0  # s the inputs get to find a subscriber, and a subscriber to acknowledge a first sample
OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
DIAGNOSTICS_PERIOD_S = 1.0  # s
WARN_THROTTLE_S = 5.0  # s between repeated warnings of one kind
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
                 stop: threading.Event, *, lossless: bool, depth: int) -> None:
        """``lossless``: WOB and steering keep all (:data:`LIVE_INPUT_QOS`) and a publish waits
        while a subscriber's queue is full, else keep last ``depth``. ``stop``: set when the
        bridge stops; a waiting publish gives up then."""
        qos = LIVE_INPUT_QOS if lossless else input_qos(depth)
        self._wob = node.create_publisher(WeightOnBit, wob_topic, qos)
        self._steer = node.create_publisher(SteeringCommand, steering_topic, qos)
        self._lossless = lossless
        self._survey = node.create_publisher(SurveyStation, survey_topic, SURVEY_QOS)
        self._diag = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self._node = node
        self._stop = stop
        self._gate = DeliveryGate(MATCH_WAIT_S)
        self.errors = 0  # samples that could not be published
        self.waits = 0  # publishes that found the queue toward a subscriber full and waited
        self.wait_s = 0.0  # s those publishes waited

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
        except Exception as exc:  # e.g. a stamp outside builtin_interfaces/Time's range
            self.errors += 1
            return f"cannot publish {type(s).__name__} stamped {s.stamp_ns} ns: {exc}"
        try:
            acknowledged = self._publish_waiting(pub, msg)
        except Exception as exc:  # the bridge stops, or the context is shut down, while it waits
            self.errors += 1
            return f"cannot publish {type(s).__name__} stamped {s.stamp_ns} ns: {exc}"
        if not acknowledged:
            return (f"{pub.topic_name}: a subscriber did not acknowledge the first sample "
                    f"within {MATCH_WAIT_S:g} s")
        return ""

    def _publish_waiting(self, pub: Any, msg: Any) -> bool:
        """Publish, waiting while the keep-all queue toward a subscriber is full.

        A full queue makes the DDS write block for its reliability max_blocking_time and then
        fail; the write is tried again until it goes through, the bridge stops or the context
        shuts down (then the last error is raised). Every wait is counted for the diagnostics.
        """
        t0 = 0.0
        while True:
            try:
                acknowledged = self._gate.publish(pub, msg)
            except RuntimeError:  # rclpy's RCLError: the write timed out (or failed)
                if not self._lossless or self._stop.is_set() or not self._node.context.ok():
                    raise
                if not t0:
                    t0 = time.monotonic()
                    self.waits += 1
                    self._node.get_logger().warn(  # type: ignore[no-untyped-call]
                        f"{pub.topic_name}: a subscriber is not keeping up; publishing waits (the rig "
                        "link is read no further meanwhile)", throttle_duration_sec=WARN_THROTTLE_S)
                continue
            if t0:
                self.wait_s += time.monotonic() - t0
            return acknowledged

    def flow_values(self) -> dict[str, str]:
        """The diagnostics' publish-wait counters and each input's matched subscriptions."""
        return {"publish_waits": str(self.waits), "publish_wait_s": f"{self.wait_s:.1f}",
                **self.subscriber_counts()}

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


# The parameters of the samples a bridge publishes, the same on both bridges.
SAMPLE_PARAMS: tuple[BridgeParam, ...] = (
    BridgeParam("actuator.force_max_n", float(SPECS["actuator.force_max_n"].default),
                "force of a 100 % steering ratio [N]", 1.0, 1e6),
    BridgeParam("topics.wob", "wob", "WOB topic"),
    BridgeParam("topics.steering", "rss_command", "steering command topic"),
    BridgeParam("topics.survey", "survey", "survey topic"),
    BridgeParam("qos.input_depth", 100, "queue depth of the WOB and steering publishers (keep last; "
                "the WITS bridge keeps all)", 1, 100000),
)


class RigBridge(Node):
    """What the two bridges share: their declared parameters (a misspelt one of their prefix
    refused), the sample publishers, the link state, the worker thread and the diagnostics timer.

    A bridge gives its node name, its parameters (ending with :data:`SAMPLE_PARAMS`) and their
    prefix; it starts its worker with :meth:`start_worker` once it is configured.
    """

    def __init__(self, node_name: str, params: Sequence[BridgeParam], prefix: str, *,
                 context: Context | None, cli_args: list[str] | None,
                 parameter_overrides: list[Parameter] | None, argv: Sequence[str] | None,
                 lossless: bool) -> None:
        """``argv``: the process arguments rclpy was initialised with (default ``sys.argv``),
        searched with ``cli_args`` for params files and ``-p`` names to check. ``lossless``: see
        :class:`SamplePublishers` (a stream source that TCP can hold back)."""
        super().__init__(node_name, context=context, cli_args=cli_args,
                         parameter_overrides=parameter_overrides)
        self._stop = threading.Event()
        for p in params:
            self.declare_parameter(p.name, p.default, descriptor(p))
        check_param_names([*(cli_args or []), *(sys.argv if argv is None else argv)],
                          [p.name for p in parameter_overrides or []],
                          (self.get_name(), self.get_fully_qualified_name()), prefix,
                          frozenset(p.name for p in params), node_name)
        self._pubs = SamplePublishers(self, str(self.get_parameter("topics.wob").value),
                                      str(self.get_parameter("topics.steering").value),
                                      str(self.get_parameter("topics.survey").value), self._stop,
                                      lossless=lossless,
                                      depth=int(self.get_parameter("qos.input_depth").value))
        self._lock = threading.Lock()
        self.connected = False
        self.reconnects = 0
        self.last_error = ""
        self._down_since: float | None = time.monotonic()
        self._thread: threading.Thread | None = None
        self._stop_wait_s = 0.0

    def start_worker(self, target: Callable[[], None], name: str, stop_wait_s: float) -> None:
        """Start the diagnostics timer and the worker thread (joined for ``stop_wait_s`` at stop)."""
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics)
        self._stop_wait_s = stop_wait_s
        self._thread = threading.Thread(target=target, name=name, daemon=True)
        self._thread.start()

    def publish_diagnostics(self) -> None:
        """The bridge's status on ``/diagnostics`` (each bridge says its own)."""
        raise NotImplementedError

    def publish_samples(self, samples: Iterable[Sample]) -> None:
        """Publish each sample; one that cannot be is counted and logged, never raised."""
        for s in samples:
            error = self._pubs.publish(s)
            if error:
                self.note_error(error)

    def note_error(self, text: str) -> None:
        """Keep the error for the diagnostics and log it (throttled)."""
        self.last_error = text
        self.get_logger().warn(text, throttle_duration_sec=WARN_THROTTLE_S)  # type: ignore[no-untyped-call]

    def link_down_status(self, link: str, error_after_s: float) -> tuple[int, str]:
        """(level, message) of a link that is down: WARN, ERROR once down ``error_after_s``."""
        now = time.monotonic()
        down = now - (self._down_since or now)
        level = ERROR if down >= error_after_s else WARN
        why = f": {self.last_error}" if self.last_error else ""
        return level, f"{link} link down for {down:.1f} s{why}"

    def stop(self) -> None:
        """Ask the worker to stop and wait for it (bounded)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=self._stop_wait_s)

    def destroy_node(self) -> None:
        self.stop()
        super().destroy_node()  # type: ignore[no-untyped-call]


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
        spin_until_stopped(node, executor, stop)
        return 0
    finally:
        if node is not None:
            node.destroy_node()  # type: ignore[no-untyped-call]
        if executor is not None:
            executor.shutdown()
        try_shutdown()
