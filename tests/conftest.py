"""Shared test set-up: the beam_fem helper path and an isolated ROS environment.

ROS settings must be in the environment before the first rclpy.init() of the process:
a per-run ROS_DOMAIN_ID, discovery on localhost only, and logs in a temporary folder.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

TESTS_DIR = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS_DIR))  # for the beam_fem and rosutil helpers

_TMP = Path(tempfile.mkdtemp(prefix="bha_advisor_tests_"))
os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 100)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_LOG_DIR"] = str(_TMP / "ros_log")
os.environ["XDG_CONFIG_HOME"] = str(_TMP / "xdg")
# Every DDS socket of the tests and the processes they start on 127.0.0.1 (the shipped
# loopback profile, as the node, play and record use it by default; test_network.py checks).
from bha_advisor.ros.dds import use_loopback_by_default  # noqa: E402  (no rclpy import)

use_loopback_by_default()
