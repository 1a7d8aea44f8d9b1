"""The node's interface as a ROS user sees it: its defaults, its --help and its live graph.

The declared defaults of both node programs are the shipped params file's values (one
schema); ``--help`` lists exactly the topics, services and parameters the running node has
(a real node process on DDS, discovered through the rclpy graph API).
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable

import pytest
import rclpy
from nodegraph import LifecycleClient, help_listing, node_graph
from rclpy.context import Context
from rclpy.node import Node
from rosutil import PARAMS_FILE, Harness, start_node, stop_node

from bha_advisor.params.table import NODE_ONLY_PARAMS, PARAMS, ParameterError, params_from_yaml
from bha_advisor.ros.lifecycle import LifecycleAdvisorNode
from bha_advisor.ros.node import INTERFACE, NODE_PARAMS, ROS_PARAMS, AdvisorNode, check_parameter_names

GRAPH_TIMEOUT_S = 30.0  # s for discovery to show the whole node on a loaded machine


@pytest.mark.parametrize("make", [AdvisorNode, LifecycleAdvisorNode], ids=["plain", "lifecycle"])
def test_declared_defaults_are_the_shipped_params_file(make: Callable[..., Node]) -> None:
    """Every parameter is in the shipped file, at exactly the value (and type) the node declares."""
    shipped = params_from_yaml(PARAMS_FILE)
    context = Context()
    rclpy.init(context=context)
    try:
        node = make(context=context, argv=[])
        try:
            declared = {spec.name: node.get_parameter(spec.name).value for spec in (*PARAMS, *NODE_PARAMS)}
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    missing = sorted(set(declared) - set(shipped))
    assert not missing, f"{PARAMS_FILE.name} lacks {missing} (it lists the whole table at its defaults)"
    assert set(shipped) <= set(declared)
    differ = {k: (declared[k], shipped[k]) for k in declared
              if declared[k] != shipped[k] or type(declared[k]) is not type(shipped[k])}
    assert not differ, f"declared default != {PARAMS_FILE.name}: {differ}"


def test_node_only_parameters_are_the_node_tables() -> None:
    """The names a params file may give beside the advisor's table are the node's and rclpy's own."""
    assert NODE_ONLY_PARAMS == {s.name for s in (*NODE_PARAMS, *ROS_PARAMS)}


def _wait_graph(h: Harness, expected: dict[str, set[tuple[str, str]]]) -> dict[str, set[tuple[str, str]]]:
    """The node's graph once it shows everything expected (or at the deadline, as it is)."""
    end = time.monotonic() + GRAPH_TIMEOUT_S
    graph = node_graph(h.node)
    while time.monotonic() < end and any(not expected[r] <= graph[r] for r in expected):
        h.executor.spin_once(timeout_sec=0.05)
        graph = node_graph(h.node)
    h.spin_for(0.5)  # anything beyond the expected set shows up too
    return node_graph(h.node)


def test_help_lists_exactly_the_running_nodes_topics_services_and_parameters() -> None:
    roles, params = help_listing("bha_advisor_node")
    assert {e.type_name for e in INTERFACE} <= {t for r in roles.values() for _, t in r}
    proc = start_node()
    h = Harness("help_graph_harness")
    try:
        graph = _wait_graph(h, roles)
        for role in roles:
            assert graph[role] == roles[role], (role, graph[role] ^ roles[role])
        names = LifecycleClient(h.node, lambda: h.executor.spin_once(timeout_sec=0.05)).parameter_names()
        assert names == params, names ^ params
    finally:
        h.close()
        code, out = stop_node(proc, signal.SIGINT)
    assert code == 0 and "Traceback" not in out, out


def test_help_of_both_programs_is_generated_from_the_tables() -> None:
    plain_roles, plain_params = help_listing("bha_advisor_node")
    managed_roles, managed_params = help_listing("bha_advisor_lifecycle_node")
    assert managed_params == plain_params
    assert {s.name for s in (*PARAMS, *NODE_PARAMS, *ROS_PARAMS)} == plain_params
    for role in plain_roles:
        assert plain_roles[role] <= managed_roles[role]
    added = {n for r in managed_roles for n, _ in managed_roles[r] - plain_roles[r]}
    assert added == {"/bha_advisor/transition_event", "/bha_advisor/change_state", "/bha_advisor/get_state",
                     "/bha_advisor/get_available_states", "/bha_advisor/get_available_transitions",
                     "/bha_advisor/get_transition_graph"}



def test_every_parameter_help_lists_is_accepted_by_name() -> None:
    """A name --help lists is never refused as unknown (rclpy's own included); a typo is."""
    _, params = help_listing("bha_advisor_node")
    check_parameter_names(sorted(params), "--ros-args -p")
    with pytest.raises(ParameterError, match="start_type_description_servic"):
        check_parameter_names(["start_type_description_servic"], "--ros-args -p")
