"""The pure digital twin: settings, the advisor state machine with publish-on-change, the
calibration and its assimilation of surveys, the projection, the hindcast scoring, the input
limits and the synthetic well.

Layer rule: may import ``model`` and ``well``; never rclpy, never a file format (MCAP, YAML,
XML, Rerun). Time comes from message stamps only.
"""
