"""Test helpers for a node's interface: the --help listing, the live ROS graph, lifecycle calls."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.srv import ListParameters
from rclpy.node import Node

from bha_advisor.params.table import NODE_NAME

BIN = Path(sys.executable).parent
ENDPOINT_LINE = re.compile(r"^  (subscribes|publishes|service) +(\S+) +([\w/]+)")
PARAM_LINE = re.compile(r"^  ([\w.]+) = ")
CALL_TIMEOUT_S = 20.0  # s: a service answer on a loaded machine


def resolve(name: str, node: str = NODE_NAME, namespace: str = "/") -> str:
    """A relative or private (~) name as the graph shows it, for a node in ``namespace``."""
    ns = namespace.rstrip("/")
    if name.startswith("~/"):
        return f"{ns}/{node}/{name[2:]}"
    return name if name.startswith("/") else f"{ns}/{name}"


def help_listing(program: str) -> tuple[dict[str, set[tuple[str, str]]], set[str]]:
    """``program --help``: {role: {(resolved name, type)}} and the parameter names it lists."""
    res = subprocess.run([str(BIN / program), "--help"], capture_output=True, text=True, timeout=60,
                         check=False)
    assert res.returncode == 0, res.stderr
    roles: dict[str, set[tuple[str, str]]] = {"subscribes": set(), "publishes": set(), "service": set()}
    params: set[str] = set()
    for line in res.stdout.splitlines():
        if m := ENDPOINT_LINE.match(line):
            roles[m.group(1)].add((resolve(m.group(2)), m.group(3)))
        elif m := PARAM_LINE.match(line):
            params.add(m.group(1))
    return roles, params


def node_graph(observer: Node, node: str = NODE_NAME,
               namespace: str = "/") -> dict[str, set[tuple[str, str]]]:
    """The node's publishers, subscriptions and services as ``observer`` discovered them."""
    def flat(pairs: list[tuple[str, list[str]]]) -> set[tuple[str, str]]:
        return {(name, t) for name, types in pairs for t in types}

    if (node, namespace) not in observer.get_node_names_and_namespaces():  # not discovered (yet)
        return {"publishes": set(), "subscribes": set(), "service": set()}
    return {
        "publishes": flat(observer.get_publisher_names_and_types_by_node(node, namespace)),
        "subscribes": flat(observer.get_subscriber_names_and_types_by_node(node, namespace)),
        "service": flat(observer.get_service_names_and_types_by_node(node, namespace)),
    }


def call(observer: Node, spin_once: Callable[[], None], client: Any, request: Any,
         timeout_s: float = CALL_TIMEOUT_S) -> Any:
    """Call a service (waiting for it first), spinning the observer's executor; bounded."""
    end = time.monotonic() + timeout_s
    while not client.service_is_ready():
        assert time.monotonic() < end, f"service {client.srv_name} not available within {timeout_s} s"
        spin_once()
    future = client.call_async(request)
    while not future.done():
        assert time.monotonic() < end, f"no answer from {client.srv_name} within {timeout_s} s"
        spin_once()
    return future.result()


class LifecycleClient:
    """``~/change_state``, ``~/get_state`` and ``~/list_parameters`` of a node, from another node."""

    def __init__(self, observer: Node, spin_once: Callable[[], None], node: str = NODE_NAME) -> None:
        self._observer = observer
        self._spin_once = spin_once
        self._change = observer.create_client(ChangeState, f"/{node}/change_state")
        self._get = observer.create_client(GetState, f"/{node}/get_state")
        self._list = observer.create_client(ListParameters, f"/{node}/list_parameters")

    def state(self) -> str:
        """The label of the node's current state (unconfigured, inactive, active, finalized)."""
        return str(call(self._observer, self._spin_once, self._get, GetState.Request()).current_state.label)

    def change(self, transition_id: int) -> bool:
        """Request a transition (lifecycle_msgs/Transition id); whether it succeeded."""
        req = ChangeState.Request()
        req.transition.id = transition_id
        return bool(call(self._observer, self._spin_once, self._change, req).success)

    def parameter_names(self) -> set[str]:
        """Every parameter name the node has declared."""
        return set(call(self._observer, self._spin_once, self._list, ListParameters.Request()).result.names)
