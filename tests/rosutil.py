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

from bha_advisor.ros.convert import steering_to_msg, survey_to_msg, wob_to_msg
from bha_advisor.ros.qos import DIAGNOSTICS_QOS, LATCHED_QOS, SURVEY_QOS, input_qos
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


MATCH_SETTLE_S = 1.0  # s: for the reader side of a DDS match to complete after the writer's


class Harness:
    """A test-side node: publishes the three inputs, records advisories and diagnostics."""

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
        ok = self.wait_for(lambda: all(p.get_subscription_count() > 0 for p in (self.wob, self.steer,
                                                                                  self.survey)), timeout_s)
        assert ok, "the advisor node's subscriptions were not discovered"
        # The writer side matches first; with the loopback profile's unicast discovery the
        # reader side may lag (samples sent meanwhile are lost to a volatile reader).
        self.spin_for(MATCH_SETTLE_S)

    def send_wob(self, t_s: float, wob_n: float, bit_depth_m: float = math.nan) -> None:
        self.wob.publish(wob_to_msg(WobSample(int(t_s * NS), wob_n, bit_depth_m)))

    def send_steer(self, t_s: float, force_n: float) -> None:
        self.steer.publish(steering_to_msg(SteeringSample(int(t_s * NS), force_n)))

    def send_survey(self, t_s: float, md_m: float, inc_rad: float, azi_rad: float = 1.0) -> None:
        self.survey.publish(survey_to_msg(SurveySample(int(t_s * NS), md_m, inc_rad, azi_rad)))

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
