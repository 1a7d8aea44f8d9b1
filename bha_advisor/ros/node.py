"""The ``bha_advisor_node``: live rig inputs in, advisories and diagnostics out.

Callbacks stay thin: convert the message, call the pure :class:`~bha_advisor.twin.advisor.Advisor`,
publish when the advisory changed (:class:`~bha_advisor.twin.publish.ChangeGate`, the rule the
replay uses too). Every parameter is declared with a description and a range from
:data:`bha_advisor.params.table.PARAMS`. A params file is read by the project's own strict reader
as well as by rcl: a name the table does not know, or a file with no section for this node, is
refused (rcl would ignore both silently). A runtime change is validated as a whole set by the
on-set-parameters callback, which only validates; the reconfiguration happens in the
post-set-parameters callback, once the values are set.

The advisor's logic lives in :class:`AdvisorCore`, which both the plain :class:`AdvisorNode`
and the managed node of :mod:`bha_advisor.ros.lifecycle` drive. The node's topics and services
are the table :data:`INTERFACE`, from which the node creates them and ``--help`` lists them.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

import rclpy
from bha_advisor_msgs.msg import Advisory as AdvisoryMsg
from bha_advisor_msgs.msg import CalibrationState as CalibrationStateMsg
from bha_advisor_msgs.msg import ContinuousInclination, SteeringCommand, SurveyStation, WeightOnBit
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.service import Service
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from rclpy.utilities import ok, try_shutdown
from std_srvs.srv import Trigger

from bha_advisor.errors import BhaAdvisorError
from bha_advisor.importers.plan import read_plan
from bha_advisor.io.atomic import OutputError
from bha_advisor.msgs.messages import calibration_fields, continuous_from_msg
from bha_advisor.params.calibration_state import (
    CalibrationStateError,
    assembly_hash,
    check_state_target,
    load_state,
    write_state,
)
from bha_advisor.params.config import CASE_STUDY_CONFIG
from bha_advisor.params.safeyaml import read_yaml
from bha_advisor.params.table import (
    NODE_NAME,
    NODE_ONLY_PARAMS,
    PARAMS,
    SPECS,
    ParameterError,
    ParamSpec,
    build_from_params,
    check_complete,
    check_value,
    default_warnings,
    params_from_yaml,
    refuse_empty_sections,
)
from bha_advisor.ros.convert import (
    advisory_to_msg,
    diagnostics_msg,
    msg_from_fields,
    steering_from_msg,
    survey_from_msg,
    wob_from_msg,
)
from bha_advisor.ros.dds import use_loopback_by_default
from bha_advisor.ros.profiles import (
    DIAGNOSTICS_QOS,
    LATCHED_QOS,
    LIVE_INPUT_QOS,
    SURVEY_IN_QOS,
    advisory_qos,
    input_qos,
)
from bha_advisor.twin.advisor import Advisor, Advisory
from bha_advisor.twin.publish import ChangeGate
from bha_advisor.well.plan import WellPlan

DIAGNOSTICS_PERIOD_S = 1.0  # s, the 1 Hz diagnostics heartbeat
WARN_THROTTLE_S = 5.0  # s between repeated warnings of one kind
EXECUTORS = ("events", "single")


# -- the node's interface: one table, read by the node, by --help and by the tests --------------

SUBSCRIBES, PUBLISHES, SERVICE = "subscribes", "publishes", "service"


@dataclass(frozen=True)
class Endpoint:
    """One topic or service of the node.

    ``name`` is the default name (relative to the node's namespace; ``~`` is the node's own
    name); a topic whose name is a parameter gives the parameter in ``param`` and takes its
    default from the table. ``type`` is the generated class, or the type's name for the
    interfaces rclpy creates itself.
    """

    role: str  # SUBSCRIBES, PUBLISHES or SERVICE
    type: Any
    note: str
    name: str = ""
    param: str = ""

    @property
    def default_name(self) -> str:
        """The name with every parameter at its default."""
        return str(SPECS[self.param].default) if self.param else self.name

    @property
    def type_name(self) -> str:
        """``pkg/msg/Name`` or ``pkg/srv/Name``, as the ROS graph spells it."""
        if isinstance(self.type, str):
            return self.type
        pkg, kind = str(self.type.__module__).split(".")[:2]
        return f"{pkg}/{kind}/{self.type.__name__}"


WOB_IN = Endpoint(SUBSCRIBES, WeightOnBit, "reliable, volatile, keep all", param="topics.wob")
STEERING_IN = Endpoint(SUBSCRIBES, SteeringCommand, "reliable, volatile, keep all",
                       param="topics.steering")
SURVEY_IN = Endpoint(SUBSCRIBES, SurveyStation, "reliable, transient local (latched), keep all",
                     param="topics.survey")
CONTINUOUS_IN = Endpoint(SUBSCRIBES, ContinuousInclination, "reliable, volatile, depth qos.input_depth",
                         param="topics.continuous_inclination")
ADVISORY_OUT = Endpoint(PUBLISHES, AdvisoryMsg, "reliable, transient local: the newest qos.advisory_depth "
                        "latched; on each change", param="topics.advisory")
CALIBRATION_OUT = Endpoint(PUBLISHES, CalibrationStateMsg, "reliable, transient local (latched); on each "
                           "change of the calibration", name="calibration")
DIAGNOSTICS_OUT = Endpoint(PUBLISHES, DiagnosticArray, "reliable, depth 10; 1 Hz and on each change of "
                           "status", name="/diagnostics")
RESET_CALIBRATION = Endpoint(SERVICE, Trigger, "the calibration back to the prior (rows and stations kept)",
                             name="~/reset_calibration")
INTERFACE: tuple[Endpoint, ...] = (WOB_IN, STEERING_IN, SURVEY_IN, CONTINUOUS_IN, ADVISORY_OUT,
                                   CALIBRATION_OUT, DIAGNOSTICS_OUT, RESET_CALIBRATION)
# What rclpy creates on every node (listed by --help; the tests compare with the live graph).
ROS_INTERFACE: tuple[Endpoint, ...] = (
    Endpoint(PUBLISHES, "rcl_interfaces/msg/Log", "rclpy: the node's log", name="/rosout"),
    Endpoint(PUBLISHES, "rcl_interfaces/msg/ParameterEvent", "rclpy: parameter changes",
             name="/parameter_events"),
    *(Endpoint(SERVICE, f"rcl_interfaces/srv/{t}", "rclpy: parameters", name=f"~/{n}") for n, t in (
        ("describe_parameters", "DescribeParameters"), ("get_parameter_types", "GetParameterTypes"),
        ("get_parameters", "GetParameters"), ("list_parameters", "ListParameters"),
        ("set_parameters", "SetParameters"), ("set_parameters_atomically", "SetParametersAtomically"))),
    Endpoint(SERVICE, "type_description_interfaces/srv/GetTypeDescription",
             "rclpy: the types of the node's topics (start_type_description_service)",
             name="~/get_type_description"),
)
# Process settings of the node, beside the advisor's table; and the parameters rclpy declares.
EXECUTOR_PARAM = ParamSpec("executor", "events", "", "executor: events (rclpy.experimental.EventsExecutor, "
                           "about 3x the throughput) or single (SingleThreadedExecutor)",
                           choices=EXECUTORS, read_only=True)
NODE_PARAMS: tuple[ParamSpec, ...] = (EXECUTOR_PARAM,)
ROS_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("use_sim_time", False, "bool", "rclpy: take the node's clock from /clock"),
    ParamSpec("start_type_description_service", True, "bool", "rclpy: serve ~/get_type_description",
              read_only=True),
)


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


def precheck_params_files(args: Sequence[str]) -> None:
    """The project's strict reader on every ``--params-file`` among ROS arguments, before rcl
    parses them: rcl keeps duplicate keys, expands aliases and reports an empty section only by
    its parser's line number (:func:`~bha_advisor.params.table.refuse_empty_sections`).

    Raises:
        ConfigError: naming the file and the key.
    """
    for path in ros_parameter_arguments(args)[0]:
        refuse_empty_sections(read_yaml(path), path)


def check_parameter_names(names: Sequence[str], source: str) -> None:
    """Refuse a parameter name the table does not know (rcl would ignore a typo silently)."""
    unknown = sorted(set(names) - set(SPECS) - NODE_ONLY_PARAMS)
    if unknown:
        raise ParameterError(unknown[0], source, "unknown parameter")


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    description = f"{spec.description} [{spec.unit}]".replace(" []", "")
    d = ParameterDescriptor(name=spec.name, description=description, read_only=spec.read_only)
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(spec.choices)
    if spec.low is not None and spec.high is not None:
        if isinstance(spec.default, int) and not isinstance(spec.default, bool):
            d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
        elif isinstance(spec.default, float):
            d.floating_point_range = [FloatingPointRange(from_value=spec.low, to_value=spec.high, step=0.0)]
    return d


def declare_parameters(node: Node, cli_args: Sequence[str] | None, overrides: Sequence[Parameter],
                       argv: Sequence[str] | None, destroy: Callable[[], object]) -> list[str]:
    """Declare the advisor's table and the node's own parameters, then check every name given.

    ``argv``: the process arguments rclpy was initialised with (default ``sys.argv``), searched
    with ``cli_args`` for params files and ``-p`` names.

    Params files give the assembly in full, as every command's reader requires
    (:func:`~bha_advisor.params.table.check_complete`): what the files, ``-p`` and the overrides
    give together must hold every parameter of ``ASSEMBLY_REQUIRED``. Without a params file the
    node runs the package's parameters (the thesis case study), and says so.

    A refused node is destroyed with ``destroy`` (its class's own ``destroy_node``, which needs
    nothing built after this) before the error goes up: nothing of it stays registered.

    Returns:
        The warnings, each also logged: the parameters whose default is intended that the files
        left out, with the value used, or that no params file was given.

    Raises:
        ConfigError: a params file that cannot be read, has no section for this node, or leaves
            out a parameter of the assembly (named, with the files).
        ParameterError: an unknown name, or an executor that is not one of :data:`EXECUTORS`.
    """
    try:
        warnings = _declare_and_check(node, cli_args, overrides, argv)
    except BaseException:
        destroy()
        raise
    for line in warnings:
        node.get_logger().warn(line)  # type: ignore[no-untyped-call]
    return warnings


def _declare_and_check(node: Node, cli_args: Sequence[str] | None, overrides: Sequence[Parameter],
                       argv: Sequence[str] | None) -> list[str]:
    for spec in (*PARAMS, *NODE_PARAMS):
        node.declare_parameter(spec.name, spec.default, _descriptor(spec))
    files, names = ros_parameter_arguments([*(cli_args or []), *(sys.argv if argv is None else argv)])
    fqn = node.get_fully_qualified_name()
    given: dict[str, Any] = {}
    for path in files:
        values = params_from_yaml(path, fqn)
        check_parameter_names(list(values), path)
        given.update(values)
    own = [n.split(":", 1)[1] if ":" in n and n.split(":", 1)[0] in (node.get_name(), fqn) else n
           for n in names if ":" not in n or n.split(":", 1)[0] in (node.get_name(), fqn)]
    check_parameter_names(own, "--ros-args -p")
    check_parameter_names([p.name for p in overrides], "parameter_overrides")
    executor = node.get_parameter(EXECUTOR_PARAM.name).value
    if executor not in EXECUTORS:
        raise ParameterError(EXECUTOR_PARAM.name, executor, "must be events or single")
    if files:
        for name in (*own, *(p.name for p in overrides)):
            if name in SPECS:
                given[name] = node.get_parameter(name).value
        source = ", ".join(files)
        warnings = default_warnings(source, check_complete(given, source))
    else:
        warnings = [f"no params file given: the assembly is the package's ({CASE_STUDY_CONFIG.name}, "
                    "the thesis case study) with any -p given; give the rig's with --params-file"]
    return warnings


def parameter_values(node: Node, changes: Sequence[Parameter] = ()) -> dict[str, Any]:
    """The advisor's parameters as the node holds them, with ``changes`` applied."""
    values = {spec.name: node.get_parameter(spec.name).value for spec in PARAMS}
    values.update({p.name: p.value for p in changes})
    return values


def validate_change(node: Node, params: Sequence[Parameter]) -> SetParametersResult:
    """The on-set-parameters rule: the whole new set must build; nothing is changed."""
    try:
        for p in params:
            if p.name in SPECS:
                check_value(SPECS[p.name], p.value)
        build_from_params(parameter_values(node, params))
    except BhaAdvisorError as exc:
        node.get_logger().warn(f"rejected parameter change: {exc}")  # type: ignore[no-untyped-call]
        return SetParametersResult(successful=False, reason=str(exc))
    return SetParametersResult(successful=True)


class AdvisorCore:
    """The advisor on a node, plain or managed: model, calibration state, callbacks, outputs.

    Built from the node's declared parameters. ``create_publisher`` makes the publishers (a
    managed node passes its ``create_lifecycle_publisher``). :meth:`open` creates the inputs
    (subscriptions, the reset service, the diagnostics timer) and publishes the current
    advisory and calibration; :meth:`close_inputs` destroys the inputs; :meth:`close` saves
    the calibration state, closes the live view and destroys the publishers. Nothing is
    published while the inputs are closed.

    Raises:
        ParameterError: the parameter set does not build a model (at construction).
    """

    def __init__(self, node: Node, create_publisher: Callable[..., Publisher]) -> None:
        self._node = node
        self._log: _Logger = node.get_logger()  # type: ignore[no-untyped-call]
        values = parameter_values(node)
        model, settings = build_from_params(values)
        self._plan = _read_plan_param(str(values["advisor.plan_file"]))  # read-only: read once
        settings = replace(settings, plan=self._plan)
        self._assembly = assembly_hash(values)
        self._state_path = str(values["calibration.state_path"])
        start = None
        if self._state_path:
            # Read and written only if it is a state file of this assembly (or absent, in a folder
            # that can be written); anything else (a bag, a folder, a FIFO, a corrupt state,
            # another assembly's, a missing folder) is an error at start-up, and nothing of the
            # user's is moved or overwritten.
            try:
                if os.path.lexists(self._state_path):
                    start = load_state(self._state_path, self._assembly)
                check_state_target(self._state_path, self._assembly)  # and written: not through a link
            except CalibrationStateError as exc:
                raise ParameterError("calibration.state_path", self._state_path,
                                     f"{exc.reason}: not read, not written, nothing moved") from None
            if start is not None:
                self._log.info(f"calibration state loaded from {self._state_path}: {start.updates} updates")
        self.advisor = Advisor(model, settings, start)
        self.advisor.wall_clock_ns = time.time_ns  # live: stamps far ahead of the wall clock are refused
        self.advisor.reconfigure(model, settings)  # the first advisory, published by open()
        self._cal_seen: tuple[object, ...] | None = None
        self._gate = ChangeGate()
        self._last_status_key: tuple[object, ...] | None = None
        self._last_input_wall: float | None = None
        self._published = 0
        self._open = False  # the inputs exist (and outputs are published) only while open
        self._subscriptions: list[Subscription] = []
        self._service: Service | None = None
        self._timer: Timer | None = None
        adv_depth = int(values["qos.advisory_depth"])
        self._pub = create_publisher(ADVISORY_OUT.type, self.name(ADVISORY_OUT), advisory_qos(adv_depth))
        self._diag_pub = create_publisher(DIAGNOSTICS_OUT.type, self.name(DIAGNOSTICS_OUT), DIAGNOSTICS_QOS)
        self._cal_pub = create_publisher(CALIBRATION_OUT.type, self.name(CALIBRATION_OUT), LATCHED_QOS)
        self._rerun: Any = None
        mode = str(values["rerun.mode"])
        if mode != "off":
            from bha_advisor.view.rerun_sink import LiveRerun, tie_in_of  # rerun-sdk is heavy: on request

            target = str(values["rerun.url" if mode == "connect" else "rerun.path"])
            self._rerun = LiveRerun(model, mode, target, warn=self._log.warn,
                                    tie_in=tie_in_of(self.advisor.twin.config))

    def name(self, endpoint: Endpoint) -> str:
        """The endpoint's name on this node (a topic parameter's value, else the table's name)."""
        return str(self._node.get_parameter(endpoint.param).value) if endpoint.param else endpoint.name

    # -- life: open the inputs, close them, close everything ---------------------------------

    def open(self) -> None:
        """Create the inputs; publish the current advisory and calibration (latched)."""
        node = self._node
        depth = int(node.get_parameter("qos.input_depth").value)
        self._subscriptions = [
            node.create_subscription(WOB_IN.type, self.name(WOB_IN), self._on_wob, LIVE_INPUT_QOS),
            node.create_subscription(STEERING_IN.type, self.name(STEERING_IN), self._on_steering,
                                     LIVE_INPUT_QOS),
            node.create_subscription(SURVEY_IN.type, self.name(SURVEY_IN), self._on_survey, SURVEY_IN_QOS),
            node.create_subscription(CONTINUOUS_IN.type, self.name(CONTINUOUS_IN), self._on_continuous,
                                     input_qos(depth)),
        ]
        self._service = node.create_service(RESET_CALIBRATION.type, RESET_CALIBRATION.name, self._on_reset)
        self._timer = node.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self._open = True
        self._gate = ChangeGate()  # whatever was published before, the current advisory goes out now
        self._last_status_key = None
        if self.advisor.last is not None:
            self._emit(self.advisor.last)
        self._calibration_changed(force=True, save=False)
        self._log.info(
            f"ready: {self.advisor.model.formulation} formulation, {self.advisor.model.upper} upper "
            f"stabilizer, inputs {self.name(WOB_IN)}, {self.name(STEERING_IN)}, {self.name(SURVEY_IN)} -> "
            f"{self.name(ADVISORY_OUT)}")

    def close_inputs(self) -> None:
        """Destroy the inputs: no callback runs and nothing is published until :meth:`open`."""
        self._open = False
        for sub in self._subscriptions:
            self._node.destroy_subscription(sub)
        self._subscriptions = []
        if self._service is not None:
            self._node.destroy_service(self._service)
            self._service = None
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None

    def close(self, destroy_publisher: Callable[[Any], Any] | None = None) -> None:
        """Close the inputs, save the calibration state, close the live view; then destroy the
        publishers with ``destroy_publisher`` if given (a managed node's cleanup)."""
        self.close_inputs()
        self._save_state()
        if self._rerun is not None:
            self._rerun.close()
            self._rerun = None
        if destroy_publisher is not None:
            for pub in (self._pub, self._diag_pub, self._cal_pub):
                destroy_publisher(pub)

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

    def _on_continuous(self, msg: ContinuousInclination) -> None:
        self._last_input_wall = time.monotonic()
        adv = self.advisor.on_continuous(continuous_from_msg(msg))
        if adv is not None:  # None: the reading changed nothing an advisory shows
            self._emit(adv)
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
        # load_error stays "": a state path that cannot be used stops the start instead.
        fields = calibration_fields(st, mode, self._assembly, self._state_path, "",
                                    rep.status if rep else "", rep.reason if rep else "",
                                    self.advisor.last.stamp_ns if self.advisor.last else 0)
        if save:  # first the file, then the message: a listener may read the file on it
            self._save_state()
        if self._open:
            self._cal_pub.publish(msg_from_fields(CalibrationStateMsg, fields))

    def _save_state(self) -> None:
        if not self._state_path:
            return
        try:  # only over nothing or this assembly's state: never another assembly's, never the user's
            write_state(self._state_path, self.advisor.twin.state, self._assembly, same_assembly=True)
        except (OSError, OutputError, CalibrationStateError) as exc:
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
        if not self._open or not self._gate.changed(adv):
            return
        msg = advisory_to_msg(adv)
        self._pub.publish(msg)
        self._published += 1
        self._log.info(f"advice: {msg.advice}", throttle_duration_sec=WARN_THROTTLE_S)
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
        if adv is None or not self._open:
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
        self._diag_pub.publish(diagnostics_msg(adv, self._node.get_clock().now().to_msg(),
                                               self.advisor.counters, extra))

    def apply_parameters(self) -> None:
        """After a validated change: reconfigure and publish; a new assembly resets the calibration."""
        values = parameter_values(self._node)
        model, settings = build_from_params(values)
        settings = replace(settings, plan=self._plan)
        if self._rerun is not None:
            self._rerun.submit(model)
        self._emit(self.advisor.reconfigure(model, settings))
        new_assembly = assembly_hash(values)
        if new_assembly != self._assembly:  # what was learnt belongs to the old assembly
            self._assembly = new_assembly
            self._emit(self.advisor.reset_calibration())
            self._calibration_changed(force=True)


def _read_plan_param(path: str) -> WellPlan | None:
    """The plan of ``advisor.plan_file`` ('' = none); a file that cannot be read refuses the parameters."""
    if not path:
        return None
    try:
        return read_plan(path)
    except BhaAdvisorError as exc:
        raise ParameterError("advisor.plan_file", path, str(exc)) from None


class AdvisorNode(Node):
    """The advisor node: advises from construction on. Raises ParameterError for a bad parameter set."""

    def __init__(self, *, context: Context | None = None, cli_args: list[str] | None = None,
                 parameter_overrides: list[Parameter] | None = None,
                 argv: Sequence[str] | None = None) -> None:
        """``argv``: the process arguments rclpy was initialised with (default ``sys.argv``),
        searched with ``cli_args`` for params files and ``-p`` names to check."""
        precheck_params_files(cli_args or [])
        super().__init__(NODE_NAME, context=context, cli_args=cli_args,
                         parameter_overrides=parameter_overrides)
        self.params_warnings = declare_parameters(self, cli_args, parameter_overrides or [], argv,
                                                  lambda: Node.destroy_node(self))  # type: ignore[no-untyped-call]
        self.core = AdvisorCore(self, self.create_publisher)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.core.open()

    @property
    def advisor(self) -> Advisor:
        """The pure advisor the node drives."""
        return self.core.advisor

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """The on-set-parameters callback: validate the whole new set, change nothing."""
        return validate_change(self, params)

    def _apply_parameters(self, _params: list[Parameter]) -> None:
        """The post-set-parameters callback: the values are set; reconfigure and publish."""
        self.core.apply_parameters()

    def destroy_node(self) -> None:
        """Save the calibration state, close the live Rerun sink, then destroy the node."""
        self.core.close()
        super().destroy_node()  # type: ignore[no-untyped-call]


SPIN_SLICE_S = 0.1  # s: the longest a stop request (SIGINT/SIGTERM) waits for the executor


def _endpoint_line(e: Endpoint) -> str:
    where = f" ({e.param})" if e.param else ""
    return f"  {e.role:<10}  {e.default_name:<26}  {e.type_name}{where}: {e.note}"


def _param_line(spec: ParamSpec) -> str:
    rng = (f" [{spec.low:g}, {spec.high:g}]" if spec.low is not None and spec.high is not None
           else (" {" + ", ".join(spec.choices) + "}" if spec.choices else ""))
    unit = f" {spec.unit}" if spec.unit else ""
    ro = " (read-only)" if spec.read_only else ""
    return f"  {spec.name} = {spec.default!r}{unit}{rng}{ro}: {spec.description}"


def usage(program: str = "bha_advisor_node", summary: str = "", extra: Sequence[Endpoint] = ()) -> str:
    """The --help text of a node program: what it does, every topic, service and parameter.

    Generated from :data:`INTERFACE`, :data:`ROS_INTERFACE` (with ``extra``, what a managed
    node adds), :data:`PARAMS`, :data:`NODE_PARAMS` and :data:`ROS_PARAMS`.
    """
    lines = [
        f"usage: {program} [-h] [--ros-args [--params-file FILE] [-p NAME:=VALUE] [-r FROM:=TO] ...]",
        "",
        summary or "The BHA steering advisor: live rig inputs in, advisories and diagnostics out.",
        "",
        f"topics and services of node '{NODE_NAME}' (names relative to its namespace; ~ is the node;",
        "a name in parentheses is the parameter that sets it; any name can be remapped with -r):",
        *(_endpoint_line(e) for e in INTERFACE),
        "",
        "the standard ROS 2 interfaces (created by rclpy, and rcl_lifecycle for a managed node):",
        *(_endpoint_line(e) for e in (*ROS_INTERFACE, *extra)),
        "",
        "parameters (name = default unit [range] (read-only): description):",
        *(_param_line(spec) for spec in (*PARAMS, *NODE_PARAMS, *ROS_PARAMS)),
        "",
        "example:",
        f"  {program} --ros-args --params-file bha_advisor/config/advisor_params.yaml \\",
        "      -p advisor.target_build_rate_deg_per_30m:=2.0",
    ]
    return "\n".join(lines)


def spin_until_stopped(node: Node, executor: Any, stop: threading.Event) -> None:
    """Spin ``node`` on ``executor`` until ``stop`` is set or the context shuts down; a stop
    request waits at most :data:`SPIN_SLICE_S`."""
    executor.add_node(node)
    while not stop.is_set() and ok():
        executor.spin_once(timeout_sec=SPIN_SLICE_S)
    node.get_logger().info("shutting down")  # type: ignore[no-untyped-call]


def run(program: str, make_node: Callable[[Sequence[str]], Node], help_text: Callable[[], str],
        args: list[str] | None = None) -> int:
    """The entry point of a node program: --help, the strict params check, spin until stopped.

    SIGINT and SIGTERM set a stop flag that the spin loop checks every SPIN_SLICE_S; rclpy's
    own handlers are not installed, so shutdown never races a callback in progress. Exit 2
    with one line on stderr for bad ROS arguments or parameters.
    """
    argv = list(sys.argv[1:] if args is None else args)
    user = argv[: argv.index("--ros-args")] if "--ros-args" in argv else argv
    if "-h" in user or "--help" in user:
        try:
            print(help_text(), flush=True)
        except BrokenPipeError:  # `bha_advisor_node --help | head`
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    stop = threading.Event()
    use_loopback_by_default()  # before the first DDS participant: sockets on 127.0.0.1
    process_args = sys.argv if args is None else args
    try:
        precheck_params_files(process_args)
    except BhaAdvisorError as exc:
        print(f"{program}: error: {exc}", file=sys.stderr)
        return 2
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl reports a malformed --params-file here
        print(f"{program}: error: cannot parse the ROS arguments: {exc}", file=sys.stderr)
        return 2
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node: Node | None = None
    executor: Any = None
    try:
        try:
            node = make_node(process_args)
        except (BhaAdvisorError, ParameterException) as exc:
            print(f"{program}: error: {exc}", file=sys.stderr)
            return 2
        if node.get_parameter(EXECUTOR_PARAM.name).value == "events":
            from rclpy.experimental.events_executor import EventsExecutor

            executor = EventsExecutor()
        else:
            executor = SingleThreadedExecutor()
        spin_until_stopped(node, executor, stop)
        return 0
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()  # type: ignore[no-untyped-call]
        try_shutdown()


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``bha_advisor_node`` console script."""
    return run("bha_advisor_node", lambda argv: AdvisorNode(argv=argv), usage, args)


if __name__ == "__main__":
    sys.exit(main())
