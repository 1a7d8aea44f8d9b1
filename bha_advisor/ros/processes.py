"""The package's ROS processes run from a script (the live demo, the benches): set-up and stop.

:func:`isolated_environment` prepares the environment before the script's own ``rclpy.init``
and before it starts ``bha_advisor_node`` or ``bha_advisor_wits_bridge``: a ROS domain of its
own (unless ``ROS_DOMAIN_ID`` is set), discovery on localhost and the loopback Fast DDS
profile (:func:`bha_advisor.ros.dds.use_loopback_by_default`), inherited by every child, the
set-up the tests use. :func:`stop_processes` stops the children the way their entry points
expect (SIGINT, then a bounded wait) and kills what does not exit in time. No rclpy import.
"""

from __future__ import annotations

import os
import signal
import subprocess
from collections.abc import Sequence
from typing import Any

from bha_advisor.ros.dds import RANGE_VAR, use_loopback_by_default

STOP_TIMEOUT_S = 10.0  # s a child may take to exit after SIGINT before it is killed


def isolated_environment(domain_id: int) -> None:
    """Before the first DDS participant: ROS_DOMAIN_ID (unless set), localhost discovery, loopback profile."""
    os.environ.setdefault("ROS_DOMAIN_ID", str(domain_id))
    os.environ[RANGE_VAR] = "LOCALHOST"  # no network needed or used
    use_loopback_by_default()


def stop_processes(procs: Sequence[subprocess.Popen[Any]], timeout_s: float = STOP_TIMEOUT_S) -> None:
    """SIGINT to each child still running (the last started first), then wait; kill any that hangs."""
    for p in reversed(procs):
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout_s)
