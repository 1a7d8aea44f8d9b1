"""The messages without ROS: the one ``.msg`` parser, the CDR codec, RIHS01 type hashes, the
QoS table of every topic, and message <-> sample conversion.

Layer rule: may import ``io``, ``params``, ``model``, ``well`` and ``twin``; never rclpy, never
Rerun.
"""
