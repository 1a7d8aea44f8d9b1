"""The ``bha_advisor_node``: live rig inputs in, advisories and diagnostics out.

Callbacks stay thin: convert the message, call the pure :class:`~bha_advisor.twin.advisor.Advisor`,
publish when the advisory changed (:class:`~bha_advisor.twin.publish.ChangeGate`, the rule the
replay uses too). Every parameter is declared with a description and a range from
:data:`bha_advisor.io.params.PARAMS`. A params file is read by the project's own strict reader
as well as by rcl: a name the table does not know, or a file with no section for this node, is
refused (rcl would ignore both silently). A runtime change is validated as a whole set by the
on-set-parameters callback, which only validates; the reconfiguration happens in the
post-set-parameters callback, once the values are set.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import rclpy
from bha_advisor_msgs.msg import Advisory as AdvisoryMsg
from bha_advisor_msgs.msg import CalibrationState as CalibrationStateMsg
from bha_advisor_msgs.msg import SteeringCommand, SurveyStation, WeightOnBit
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import ok, try_shutdown
from std_srvs.srv import Trigger

from bha_advisor.errors import BhaAdvisorError
from bha_advisor.io.calibration_state import CalibrationStateError, assembly_hash, load_state, write_state
from bha_advisor.io.messages import calibration_fields
from bha_advisor.io.params import (
    NODE_NAME,
    NODE_ONLY_PARAMS,
    PARAMS,
    SPECS,
    ParameterError,
    build_from_params,
    check_value,
    params_from_yaml,
)
from bha_advisor.io.safeyaml import read_yaml
from bha_advisor.ros.convert import (
    advisory_to_msg,
    diagnostics_msg,
    msg_from_fields,
    steering_from_msg,
    survey_from_msg,
    wob_from_msg,
)
from bha_advisor.ros.dds import use_loopback_by_default
from bha_advisor.ros.qos import DIAGNOSTICS_QOS, LATCHED_QOS, SURVEY_QOS, advisory_qos, input_qos
from bha_advisor.twin.advisor import Advisor, Advisory
from bha_advisor.twin.publish import ChangeGate

CALIBRATION_TOPIC = "calibration"  # bha_advisor_msgs/CalibrationState, reliable + transient local
RESET_SERVICE = "~/reset_calibration"  # std_srvs/Trigger: back to the prior
REFUSED_SUFFIX = ".refused"  # a refused state file is moved aside under this suffix
DIAGNOSTICS_TOPIC = "/diagnostics"
DIAGNOSTICS_PERIOD_S = 1.0  # s, the 1 Hz diagnostics heartbeat
WARN_THROTTLE_S = 5.0  # s between repeated warnings of one kind
EXECUTORS = ("events", "single")


class _Logger(Protocol):
    """The part of rclpy's (untyped) RcutilsLogger the node uses."""

    def info(self, message: str, **kwargs: Any) -> bool: ...

    def warn(self, message: str, **kwargs: Any) -> bool: ...

    def error(self, message: str, **kwargs: Any) -> bool: ...


def ros_parameter_arguments(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """The ``--params-file`` paths and the ``-p name:=value`` names among ROS arguments.

    Only tokens between ``--ros-args`` and ``--`` (or the end) count, as for rcl. A ``-p``
    name may carry a node prefix (``bha_advisor:xi:=1.0``); it is returned as written.
    """
    files: list[str] = []
    names: list[str] = []
    in_ros = False
    tokens = list(argv)
    for i, tok in enumerate(tokens):
        if tok == "--ros-args":
            in_ros = True
        elif tok == "--":
            in_ros = False
        elif in_ros and i + 1 < len(tokens):
            if tok == "--params-file":
                files.append(tokens[i + 1])
            elif tok in ("-p", "--param"):
                names.append(tokens[i + 1].split(":=", 1)[0])
    return files, names


def check_parameter_names(names: Sequence[str], source: str) -> None:
    """Refuse a parameter name the table does not know (rcl would ignore a typo silently)."""
    unknown = sorted(set(names) - set(SPECS) - NODE_ONLY_PARAMS)
    if unknown:
        raise ParameterError(unknown[0], source, "unknown parameter")


def _descriptor(name: str) -> ParameterDescriptor:
    spec = SPECS[name]
    d = ParameterDescriptor(name=name, description=f"{spec.description} [{spec.unit}]".replace(" []", ""),
                            read_only=spec.read_only)
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(spec.choices)
    if spec.low is not None and spec.high is not None:
        if isinstance(spec.default, int) and not isinstance(spec.default, bool):
            d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
        elif isinstance(spec.default, float):
            d.floating_point_range = [FloatingPointRange(from_value=spec.low, to_value=spec.high, step=0.0)]
    return d


class AdvisorNode(Node):
    """The advisor node. Raises ParameterError at construction for a bad parameter set."""

    def __init__(self, *, context: Context | None = None, cli_args: list[str] | None = None,
                 parameter_overrides: list[Parameter] | None = None,
                 argv: Sequence[str] | None = None) -> None:
        """``argv``: the process arguments rclpy was initialised with (default ``sys.argv``),
        searched with ``cli_args`` for params files and ``-p`` names to check."""
        super().__init__(NODE_NAME, context=context, cli_args=cli_args,
                         parameter_overrides=parameter_overrides)
        self._log: _Logger = self.get_logger()  # type: ignore[no-untyped-call]
        self._started = time.monotonic()
        for spec in PARAMS:
            self.declare_parameter(spec.name, spec.default, _descriptor(spec.name))
        self.declare_parameter("executor", "events", ParameterDescriptor(
            description="executor of bha_advisor_node: events (rclpy.experimental.EventsExecutor, "
                        "about 3x the throughput) or single (SingleThreadedExecutor)",
            additional_constraints="one of: events, single", read_only=True))
        self._check_given_parameters([*(cli_args or []), *(sys.argv if argv is None else argv)],
                                     parameter_overrides or [])
        if self.get_parameter("executor").value not in EXECUTORS:
            raise ParameterError("executor", self.get_parameter("executor").value, "must be events or single")
        model, settings = build_from_params(self._values())
        self._assembly = assembly_hash(self._values())
        self._state_path = str(self.get_parameter("calibration.state_path").value)
        self._load_error = ""
        start = None
        if self._state_path and Path(self._state_path).exists():
            try:
                start = load_state(self._state_path, self._assembly)
                self._log.info(f"calibration state loaded from {self._state_path}: "
                               f"{start.updates} updates")
            except CalibrationStateError as exc:  # refused, never used silently: start from the prior
                refused = Path(self._state_path + REFUSED_SUFFIX)
                Path(self._state_path).replace(refused)  # kept for a look, never overwritten by ours
                self._load_error = f"{exc} (the file was moved to {refused})"
                self._log.error(self._load_error)
        self.advisor = Advisor(model, settings, start)
        self.advisor.wall_clock_ns = time.time_ns  # live: stamps far ahead of the wall clock are refused
        self._cal_seen: tuple[object, ...] | None = None
        self._gate = ChangeGate()
        self._last_status_key: tuple[object, ...] | None = None
        self._last_input_wall: float | None = None
        self._published = 0

        def topic(name: str) -> str:
            return str(self.get_parameter(f"topics.{name}").value)

        depth = int(self.get_parameter("qos.input_depth").value)
        adv_depth = int(self.get_parameter("qos.advisory_depth").value)
        self._pub = self.create_publisher(AdvisoryMsg, topic("advisory"), advisory_qos(adv_depth))
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self._cal_pub = self.create_publisher(CalibrationStateMsg, CALIBRATION_TOPIC, LATCHED_QOS)
        self.create_service(Trigger, RESET_SERVICE, self._on_reset)
        self.create_subscription(WeightOnBit, topic("wob"), self._on_wob, input_qos(depth))
        self.create_subscription(SteeringCommand, topic("steering"), self._on_steering, input_qos(depth))
        self.create_subscription(SurveyStation, topic("survey"), self._on_survey, SURVEY_QOS)
        self._rerun: Any = None
        mode = str(self.get_parameter("rerun.mode").value)
        if mode != "off":
            from bha_advisor.view.rerun_sink import LiveRerun  # rerun-sdk is heavy: imported only when asked

            target = str(self.get_parameter("rerun.url" if mode == "connect" else "rerun.path").value)
            self._rerun = LiveRerun(model, mode, target, warn=self._log.warn)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self._emit(self.advisor.reconfigure(model, settings))
        self._calibration_changed(force=True, save=False)
        self._log.info(
            f"ready: {model.formulation} formulation, {model.upper} upper stabilizer, "
            f"inputs {topic('wob')}, {topic('steering')}, {topic('survey')} -> {topic('advisory')}")

    def _check_given_parameters(self, argv: Sequence[str], overrides: Sequence[Parameter]) -> None:
        """Every name given in a params file, a ``-p`` or an override must be one the node declares.

        Raises:
            ConfigError: a params file that cannot be read or has no section for this node.
            ParameterError: an unknown name.
        """
        files, names = ros_parameter_arguments(argv)
        fqn = self.get_fully_qualified_name()
        for path in files:
            check_parameter_names(list(params_from_yaml(path, fqn)), path)
        own = [n.split(":", 1)[1] if ":" in n and n.split(":", 1)[0] in (self.get_name(), fqn) else n
               for n in names if ":" not in n or n.split(":", 1)[0] in (self.get_name(), fqn)]
        check_parameter_names(own, "--ros-args -p")
        check_parameter_names([p.name for p in overrides], "parameter_overrides")

    def _values(self, changes: Sequence[Parameter] = ()) -> dict[str, Any]:
        values = {spec.name: self.get_parameter(spec.name).value for spec in PARAMS}
        values.update({p.name: p.value for p in changes})
        return values

    # -- callbacks: convert, call the pure layer, publish ---------------------------------------

    def _on_wob(self, msg: WeightOnBit) -> None:
        self._last_input_wall = time.monotonic()
        self._emit(self.advisor.on_wob(wob_from_msg(msg)))

    def _on_steering(self, msg: SteeringCommand) -> None:
        self._last_input_wall = time.monotonic()
        self._emit(self.advisor.on_steering(steering_from_msg(msg)))

    def _on_survey(self, msg: SurveyStation) -> None:
        self._last_input_wall = time.monotonic()
        self._emit(self.advisor.on_survey(survey_from_msg(msg)))
        self._calibration_changed()

    # -- calibration: the topic, the state file, the reset ---------------------------------------

    def _calibration_changed(self, force: bool = False, save: bool = True) -> None:
        """Publish the calibration state (latched) and save it, when it changed."""
        twin = self.advisor.twin
        st = twin.state
        rep = twin.last_report
        seen = (st.updates, st.outliers, st.skipped, st.md_m, rep)
        if seen == self._cal_seen and not force:
            return
        self._cal_seen = seen
        mode = "online" if twin.config.online else "off"
        fields = calibration_fields(st, mode, self._assembly, self._state_path, self._load_error,
                                    rep.status if rep else "", rep.reason if rep else "",
                                    self.advisor.last.stamp_ns if self.advisor.last else 0)
        if save:  # first the file, then the message: a listener may read the file on it
            self._save_state()
        self._cal_pub.publish(msg_from_fields(CalibrationStateMsg, fields))

    def _save_state(self) -> None:
        if not self._state_path:
            return
        try:
            write_state(self._state_path, self.advisor.twin.state, self._assembly)
        except OSError as exc:
            self._log.warn(f"calibration state not saved to {self._state_path}: {exc}",
                          throttle_duration_sec=WARN_THROTTLE_S)

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._emit(self.advisor.reset_calibration())
        self._calibration_changed(force=True)
        response.success = True
        response.message = "calibration reset to the prior (rows and stations kept)"
        self._log.info(response.message)
        return response

    def _emit(self, adv: Advisory) -> None:
        """Publish the advisory if it changed; diagnostics too if its status changed."""
        if not self._gate.changed(adv):
            return
        self._pub.publish(advisory_to_msg(adv))
        self._published += 1
        if self._rerun is not None:
            self._rerun.submit(adv)  # never blocks; drops (and counts) when the view lags
        status_key = (adv.status, adv.flags, adv.reasons)
        if status_key != self._last_status_key:
            self._last_status_key = status_key
            self._publish_diagnostics()
            if adv.reasons:
                self._log.warn("; ".join(adv.reasons), throttle_duration_sec=WARN_THROTTLE_S)

    def _publish_diagnostics(self) -> None:
        adv = self.advisor.last
        if adv is None:
            return
        idle = ("never" if self._last_input_wall is None
                else f"{time.monotonic() - self._last_input_wall:.1f}")
        extra = {"advisories_published": str(self._published), "wall_s_since_last_input": idle}
        for name, (count, note) in self.advisor.resyncs.items():  # stamp resynchronisations
            extra[f"{name}.resyncs"] = str(count)
            if note:
                extra[f"{name}.last_resync"] = note
        if self._rerun is not None:
            extra["rerun"] = self._rerun.status()  # "failed: why (N dropped)" once the viewer is gone
        self._diag_pub.publish(diagnostics_msg(adv, self.get_clock().now().to_msg(),
                                               self.advisor.counters, extra))

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """The on-set-parameters callback: validate the whole new set, change nothing."""
        try:
            for p in params:
                if p.name in SPECS:
                    check_value(SPECS[p.name], p.value)
            build_from_params(self._values(params))
        except BhaAdvisorError as exc:
            self._log.warn(f"rejected parameter change: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        """The post-set-parameters callback: the values are set; reconfigure and publish."""
        model, settings = build_from_params(self._values())  # validated by _validate_parameters
        if self._rerun is not None:
            self._rerun.submit(model)
        self._emit(self.advisor.reconfigure(model, settings))
        new_assembly = assembly_hash(self._values())
        if new_assembly != self._assembly:  # what was learnt belongs to the old assembly
            self._assembly = new_assembly
            self._emit(self.advisor.reset_calibration())
            self._calibration_changed(force=True)

    def destroy_node(self) -> None:
        """Save the calibration state, close the live Rerun sink, then destroy the node."""
        self._save_state()
        if self._rerun is not None:
            self._rerun.close()
        super().destroy_node()  # type: ignore[no-untyped-call]


SPIN_SLICE_S = 0.1  # s: the longest a stop request (SIGINT/SIGTERM) waits for the executor


def usage() -> str:
    """The node's --help text: what it does, its topics, every parameter, an example."""
    lines = [
        "usage: bha_advisor_node [-h] [--ros-args [--params-file FILE] [-p NAME:=VALUE] ...]",
        "",
        "The BHA steering advisor: live rig inputs in, advisories and diagnostics out.",
        "",
        "topics (names are parameters, relative to the node's namespace):",
        "  in   wob          bha_advisor_msgs/msg/WeightOnBit",
        "  in   rss_command  bha_advisor_msgs/msg/SteeringCommand",
        "  in   survey       bha_advisor_msgs/msg/SurveyStation (latched)",
        "  out  advisory     bha_advisor_msgs/msg/Advisory (latched)",
        f"  out  {DIAGNOSTICS_TOPIC}  diagnostic_msgs/msg/DiagnosticArray (1 Hz)",
        "",
        "parameters (name, default, unit, range, description):",
    ]
    for spec in PARAMS:
        rng = (f" [{spec.low:g}, {spec.high:g}]" if spec.low is not None and spec.high is not None
               else (" {" + ", ".join(spec.choices) + "}" if spec.choices else ""))
        unit = f" {spec.unit}" if spec.unit else ""
        ro = " (read-only)" if spec.read_only else ""
        lines.append(f"  {spec.name} = {spec.default!r}{unit}{rng}{ro}: {spec.description}")
    lines.append("  executor = 'events' {events, single} (read-only): the executor")
    lines += ["", "example:",
              "  bha_advisor_node --ros-args --params-file bha_advisor/config/advisor_params.yaml \\",
              "      -p advisor.target_build_rate_deg_per_30m:=2.0"]
    return "\n".join(lines)


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``bha_advisor_node`` console script.

    SIGINT and SIGTERM set a stop flag that the spin loop checks every SPIN_SLICE_S; rclpy's
    own handlers are not installed, so shutdown never races a callback in progress.
    """
    argv = list(sys.argv[1:] if args is None else args)
    user = argv[: argv.index("--ros-args")] if "--ros-args" in argv else argv
    if "-h" in user or "--help" in user:
        try:
            print(usage(), flush=True)
        except BrokenPipeError:  # `bha_advisor_node --help | head`
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    stop = threading.Event()
    use_loopback_by_default()  # before the first DDS participant: sockets on 127.0.0.1
    try:  # the project's strict reader first: rcl keeps duplicate keys and expands aliases
        for path in ros_parameter_arguments(sys.argv if args is None else args)[0]:
            read_yaml(path)
    except BhaAdvisorError as exc:
        print(f"bha_advisor_node: error: {exc}", file=sys.stderr)
        return 2
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl reports a malformed --params-file here
        print(f"bha_advisor_node: error: cannot parse the ROS arguments: {exc}", file=sys.stderr)
        return 2
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node: AdvisorNode | None = None
    executor: Any = None
    try:
        try:
            node = AdvisorNode(argv=sys.argv if args is None else args)
        except (BhaAdvisorError, ParameterException) as exc:
            print(f"bha_advisor_node: error: {exc}", file=sys.stderr)
            return 2
        if node.get_parameter("executor").value == "events":
            from rclpy.experimental.events_executor import EventsExecutor

            executor = EventsExecutor()
        else:
            executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and ok():
            executor.spin_once(timeout_sec=SPIN_SLICE_S)
        node._log.info("shutting down")
        return 0
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
