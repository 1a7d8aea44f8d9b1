"""The pure digital twin: settings, the advisor state machine, and (as they arrive) the
calibration, the projection and the hindcast scoring.

Layer rule: may import ``model`` and ``well``; never rclpy, never a file format (MCAP, YAML,
XML, Rerun). Time comes from message stamps only.
"""
