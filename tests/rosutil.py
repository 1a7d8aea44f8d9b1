"""Test helpers for real rclpy on real DDS: a harness node with its own context."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import rclpy
from bha_advisor_msgs.msg import Advisory, SteeringCommand, SurveyStation, WeightOnBit
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher

from bha_advisor.ros.convert import steering_to_msg, survey_to_msg, wob_to_msg
from bha_advisor.ros.matching import DeliveryGate, unmatched_message, wait_for_subscribers
from bha_advisor.ros.profiles import DIAGNOSTICS_QOS, LATCHED_QOS, SURVEY_QOS, input_qos
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample

REPO = Path(__file__).resolve().parents[1]
PARAMS_FILE = REPO / "bha_advisor" / "config" / "advisor_params.yaml"


def params_for_any_node(folder: Path) -> Path:
    """The shipped parameters under ``/**:`` (every node name), for a node renamed with
    ``-r __node:=...``: the node refuses a file whose only section is for another name."""
    text = PARAMS_FILE.read_text(encoding="utf-8").replace("\nbha_advisor:\n", "\n/**:\n")
    assert "\n/**:\n" in text
    out = folder / "advisor_params_any_node.yaml"
    out.write_text(text, encoding="utf-8")
    return out
NODE_EXE = Path(sys.executable).with_name("bha_advisor_node")
NS = 1_000_000_000


DELIVERY_TIMEOUT_S = 30.0  # s a subscriber gets to acknowledge a publisher's first sample (a loaded machine)


class Harness:
    """A test-side node: publishes the three inputs, records advisories and diagnostics.

    Each input publisher's first sample waits until every matched reader acknowledged it
    (:class:`bha_advisor.ros.matching.DeliveryGate`): after :meth:`wait_subscribers`, nothing
    sent is lost to, or reordered at, a subscriber that was matched.
    """

    def __init__(self, name: str = "test_harness", depth: int = 100) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.advisories: list[Advisory] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.wob = self.node.create_publisher(WeightOnBit, "wob", input_qos(depth))
        self.steer = self.node.create_publisher(SteeringCommand, "rss_command", input_qos(depth))
        self.survey = self.node.create_publisher(SurveyStation, "survey", SURVEY_QOS)
        self.node.create_subscription(Advisory, "advisory", self.advisories.append, LATCHED_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append,
                                      DIAGNOSTICS_QOS)
        self.gate = DeliveryGate(DELIVERY_TIMEOUT_S)

    def _spin_once(self, seconds: float) -> None:
        self.executor.spin_once(timeout_sec=seconds)

    def add(self, node: Node) -> None:
        self.executor.add_node(node)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for(self, pred: Callable[[], bool], timeout_s: float = 10.0) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if pred():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return pred()

    def wait_advisory(self, pred: Callable[[Advisory], bool], timeout_s: float = 10.0) -> Advisory:
        """The first advisory received from now on that satisfies pred (bounded wait)."""
        start = len(self.advisories)
        found: list[Advisory] = []

        def check() -> bool:
            found.extend(a for a in self.advisories[start:] if pred(a))
            del self.advisories[start:]  # keep only unseen ones
            return bool(found)

        if not self.wait_for(check, timeout_s):
            raise AssertionError(f"no matching advisory within {timeout_s} s")
        return found[0]

    def wait_subscribers(self, timeout_s: float = 10.0) -> None:
        """Wait until each input publisher has a matched subscriber (the advisor node's)."""
        pubs = {p.topic_name: p for p in (self.wob, self.steer, self.survey)}
        missing = wait_for_subscribers(pubs, timeout_s, spin=self._spin_once)
        assert not missing, unmatched_message(missing, timeout_s)

    def publish(self, publisher: Publisher, msg: Any) -> None:
        """Publish through the delivery gate (a publisher's first sample: acknowledged or fail)."""
        assert self.gate.publish(publisher, msg), (
            f"{publisher.topic_name}: a subscriber did not acknowledge the first sample within "
            f"{DELIVERY_TIMEOUT_S:g} s")

    def node_received(self) -> dict[str, int]:
        """The samples the advisor node counts as received per input (wob, steering, survey),
        from its newest diagnostics; empty before the first."""
        for d in reversed(self.diagnostics):
            for st in d.status:
                counts = {kv.key.removesuffix(".received"): int(kv.value) for kv in st.values
                          if kv.key.endswith(".received")}
                if counts:
                    return counts
        return {}

    def assert_node_received_all(self, sent: dict[str, int], timeout_s: float = 20.0) -> None:
        """Every sample sent reached the node: its received counts equal ``sent`` (no loss)."""
        self.wait_for(lambda: self.node_received() == sent, timeout_s)
        got = self.node_received()
        lost = {k: n - got.get(k, 0) for k, n in sent.items()}
        assert all(v == 0 for v in lost.values()), f"samples lost on the way to the node: {lost} ({got})"

    def send_wob(self, t_s: float, wob_n: float, bit_depth_m: float = math.nan) -> None:
        self.publish(self.wob, wob_to_msg(WobSample(int(t_s * NS), wob_n, bit_depth_m)))

    def send_steer(self, t_s: float, force_n: float) -> None:
        self.publish(self.steer, steering_to_msg(SteeringSample(int(t_s * NS), force_n)))

    def send_survey(self, t_s: float, md_m: float, inc_rad: float, azi_rad: float = 1.0) -> None:
        self.publish(self.survey, survey_to_msg(SurveySample(int(t_s * NS), md_m, inc_rad, azi_rad)))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def start_node(*ros_args: str, params_file: Path | None = PARAMS_FILE, **popen: Any) -> subprocess.Popen[str]:
    """Start bha_advisor_node as a subprocess in this test run's ROS environment."""
    args = [str(NODE_EXE), "--ros-args"]
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    args += list(ros_args)
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ), **popen)


def stop_node(proc: subprocess.Popen[str], sig: int = 2, timeout_s: float = 10.0) -> tuple[int, str]:
    """Signal the node, wait (bounded) and return (exit code, stderr+stdout)."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate(timeout=timeout_s)
        return -9, out + err
    return proc.returncode, out + err
