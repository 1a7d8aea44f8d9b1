"""The DDS network exposure of bha_advisor's processes: loopback only unless asked otherwise.

Fast DDS (the Jazzy wheels' RMW) binds its UDP sockets to every interface by default, even
with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``. :func:`use_loopback_by_default` points
Fast DDS at ``bha_advisor/config/dds_loopback.xml`` (every socket on 127.0.0.1, no
multicast) before rclpy starts, unless the user chose a profile (``FASTRTPS_DEFAULT_PROFILES_FILE``
or ``FASTDDS_DEFAULT_PROFILES_FILE`` set) or ``BHA_ADVISOR_DDS=network`` opens the graph to a
rig network. It must run before the first participant is created (``rclpy.init``).
"""

from __future__ import annotations

import os
from pathlib import Path

LOOPBACK_PROFILE = Path(__file__).resolve().parents[1] / "config" / "dds_loopback.xml"
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
RANGE_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
OPEN_VAR = "BHA_ADVISOR_DDS"  # "network": Fast DDS defaults (all interfaces, multicast)


def use_loopback_by_default() -> str | None:
    """Select the loopback profile unless another was chosen; returns the profile in force."""
    for var in PROFILE_VARS:
        if os.environ.get(var):
            return os.environ[var]
    if os.environ.get(OPEN_VAR, "").strip().lower() == "network":
        return None
    os.environ[PROFILE_VARS[0]] = str(LOOPBACK_PROFILE)
    if os.environ.get(RANGE_VAR) == "LOCALHOST":
        # The profile already confines every socket to 127.0.0.1; Jazzy's rmw_fastrtps in
        # LOCALHOST mode would add transports of its own, bound to 0.0.0.0 and to the
        # machine's other interfaces (tests/test_network.py shows it).
        os.environ[RANGE_VAR] = "SUBNET"
    return str(LOOPBACK_PROFILE)
