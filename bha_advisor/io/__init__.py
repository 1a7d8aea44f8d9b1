"""Files and wire formats, without ROS: MCAP bags, the CDR encoder and ``.msg`` schema texts,
configuration and parameter files, the synthetic well and the Volve builder, and (as they
arrive) the WITS codec and the log importers.

Layer rule: may import ``model``, ``well`` and ``twin``; never rclpy, never Rerun.
"""
