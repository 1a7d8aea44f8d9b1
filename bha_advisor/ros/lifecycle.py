"""The ``bha_advisor_lifecycle_node``: the advisor as a managed (lifecycle) node.

The same advisor as ``bha_advisor_node`` (:class:`~bha_advisor.ros.node.AdvisorCore`, the same
parameters, topics and services), driven by the ROS 2 node lifecycle through the standard
``~/change_state`` and ``~/get_state`` services (``ros2 lifecycle set /bha_advisor configure``):

- unconfigured: the parameters are declared (and a params file checked) at start-up; no
  model, no topics;
- ``configure``: read the parameters, build the model and the advisor, load the calibration
  state, create the (lifecycle) publishers; a parameter set that does not build a model
  fails the transition with the reason in the log, and the node stays unconfigured;
- ``activate``: activate the publishers, create the subscriptions, the reset service and the
  diagnostics timer, publish the current advisory: the node advises only while active;
- ``deactivate``: destroy the inputs and deactivate the publishers (the advisor keeps its
  inputs and its calibration);
- ``cleanup``: save the calibration state, destroy the publishers, drop the advisor;
- ``shutdown``: as cleanup, from any state.

Parameters are validated by the same rule as the plain node's in every state, and applied
when the node is configured.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rcl_interfaces.msg import SetParametersResult
from rclpy.context import Context
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter

from bha_advisor.errors import BhaAdvisorError
from bha_advisor.params.table import NODE_NAME
from bha_advisor.ros.node import (
    PUBLISHES,
    SERVICE,
    AdvisorCore,
    Endpoint,
    declare_parameters,
    precheck_params_files,
    run,
    usage,
    validate_change,
)
from bha_advisor.twin.advisor import Advisor

PROGRAM = "bha_advisor_lifecycle_node"
# What the lifecycle state machine (rcl_lifecycle) adds to the node's graph.
LIFECYCLE_INTERFACE: tuple[Endpoint, ...] = (
    Endpoint(PUBLISHES, "lifecycle_msgs/msg/TransitionEvent", "rcl_lifecycle: each state transition",
             name="~/transition_event"),
    *(Endpoint(SERVICE, f"lifecycle_msgs/srv/{t}", "rcl_lifecycle: the node's state machine", name=f"~/{n}")
      for n, t in (("change_state", "ChangeState"), ("get_state", "GetState"),
                   ("get_available_states", "GetAvailableStates"),
                   ("get_available_transitions", "GetAvailableTransitions"),
                   ("get_transition_graph", "GetAvailableTransitions"))),
)
SUMMARY = ("The BHA steering advisor as a managed (lifecycle) node: it starts unconfigured and advises\n"
           "only while active. Transitions through ~/change_state: configure (parameters, model,\n"
           "calibration state), activate (inputs, the current advisory), deactivate, cleanup, shutdown;\n"
           "with a ROS 2 installation: ros2 lifecycle set /bha_advisor configure, then activate.")


class LifecycleAdvisorNode(LifecycleNode):
    """The advisor as a managed node. Raises ParameterError at construction for an unknown name."""

    def __init__(self, *, context: Context | None = None, cli_args: list[str] | None = None,
                 parameter_overrides: list[Parameter] | None = None,
                 argv: Sequence[str] | None = None) -> None:
        """``argv``: the process arguments rclpy was initialised with (default ``sys.argv``),
        searched with ``cli_args`` for params files and ``-p`` names to check."""
        precheck_params_files(cli_args or [])
        super().__init__(NODE_NAME, context=context, cli_args=cli_args,
                         parameter_overrides=parameter_overrides)
        self.params_warnings = declare_parameters(self, cli_args, parameter_overrides or [], argv,
                                                  lambda: LifecycleNode.destroy_node(self))  # type: ignore[no-untyped-call]
        self.core: AdvisorCore | None = None
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

    @property
    def advisor(self) -> Advisor | None:
        """The pure advisor, while the node is configured."""
        return self.core.advisor if self.core is not None else None

    # -- the transitions ---------------------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Read the parameters, build the model and the advisor, create the publishers."""
        try:
            self.core = AdvisorCore(self, self.create_lifecycle_publisher)
        except BhaAdvisorError as exc:
            self.get_logger().error(f"configure failed: {exc}")  # type: ignore[no-untyped-call]
            return TransitionCallbackReturn.FAILURE
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Activate the publishers, then open the inputs (the current advisory goes out)."""
        result = super().on_activate(state)
        if result == TransitionCallbackReturn.SUCCESS and self.core is not None:
            self.core.open()
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Close the inputs, then deactivate the publishers."""
        if self.core is not None:
            self.core.close_inputs()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Save the calibration state and destroy the publishers and the advisor."""
        self._release()
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """As cleanup, from whichever state the node is in."""
        self._release()
        return super().on_shutdown(state)

    def _release(self) -> None:
        if self.core is not None:
            self.core.close(self.destroy_lifecycle_publisher)
            self.core = None

    # -- parameters --------------------------------------------------------------------------

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """The on-set-parameters callback: validate the whole new set, change nothing."""
        return validate_change(self, params)

    def _apply_parameters(self, _params: list[Parameter]) -> None:
        """The post-set-parameters callback: reconfigure a configured advisor; else the next
        configure reads the values."""
        if self.core is not None:
            self.core.apply_parameters()

    def destroy_node(self) -> None:
        """Save the calibration state and close the live view (if configured), then destroy."""
        self._release()
        super().destroy_node()  # type: ignore[no-untyped-call]


def usage_text() -> str:
    """The --help text of ``bha_advisor_lifecycle_node``."""
    return usage(PROGRAM, SUMMARY, LIFECYCLE_INTERFACE)


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``bha_advisor_lifecycle_node`` console script."""
    return run(PROGRAM, lambda argv: LifecycleAdvisorNode(argv=argv), usage_text, args)


if __name__ == "__main__":
    sys.exit(main())
