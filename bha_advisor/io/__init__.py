"""Files and wire formats, without ROS: MCAP bags, the CDR encoder and ``.msg`` schema texts,
configuration and parameter files, the synthetic well, the WITS codec, and the log importers
(``importers/``: WITSML, LAS and CSV logs and surveys into input bags).

Layer rule: may import ``model``, ``well`` and ``twin``; never rclpy, never Rerun.
"""
