"""Configuration files: the parameter table and its two spellings, the bounded strict YAML
reader, and the calibration state file.

Layer rule: may import ``io``, ``model``, ``well`` and ``twin``; never rclpy, never Rerun.
"""
