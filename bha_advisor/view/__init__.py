"""What people look at: the Rerun sink and blueprint (and, as they arrive, reports and
figures).

Layer rule: may import ``model``, ``well``, ``twin`` and ``io``; never rclpy. Imported only on
request (rerun-sdk is heavy), so nothing below depends on it.
"""
