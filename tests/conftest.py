"""Shared test set-up: the beam_fem helper path and an isolated ROS environment.

ROS settings must be in the environment before the first rclpy.init() of the process:
a per-process ROS_DOMAIN_ID, discovery on localhost only, and logs in a temporary folder.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

TESTS_DIR = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS_DIR))  # for the beam_fem and rosutil helpers

_TMP = Path(tempfile.mkdtemp(prefix="bha_advisor_tests_"))
# One domain per test process. A pytest-xdist worker (PYTEST_XDIST_WORKER=gwN) is a child of
# its run's controller: it takes the controller's pid plus N, so the workers of a run never share one.
_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "")
_WORKER_INDEX = int(_WORKER[2:]) if _WORKER.startswith("gw") and _WORKER[2:].isdigit() else 0
_RUN_PID = os.getppid() if _WORKER else os.getpid()
os.environ["ROS_DOMAIN_ID"] = str(1 + (_RUN_PID + _WORKER_INDEX) % 100)
if not _WORKER:  # a worker inherits the range and the profile below from its controller's environment
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_LOG_DIR"] = str(_TMP / "ros_log")
os.environ["XDG_CONFIG_HOME"] = str(_TMP / "xdg")
# Every DDS socket of the tests and the processes they start on 127.0.0.1 (the shipped
# loopback profile, as the node, play and record use it by default; test_network.py checks).
from bha_advisor.ros.dds import use_loopback_by_default  # noqa: E402  (no rclpy import)

use_loopback_by_default()
