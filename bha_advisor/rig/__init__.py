"""Rig data without ROS: the WITS Level 0 codec and mapping, the OPC UA mapping, and the rig
simulators' schedules (a bag's inputs as WITS frames or OPC UA writes).

Layer rule: may import ``model``, ``well``, ``twin``, ``io``, ``params``, ``msgs`` and ``bag``;
never rclpy, never Rerun.
"""
