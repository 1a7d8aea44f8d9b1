"""Offline jobs composed from the layers: replay (and, as they arrive, calibration runs and
fleet replays).

Layer rule: may import ``model``, ``well``, ``twin``, ``io`` and, on request, ``view``; never
rclpy (live tools live in ``ros``).
"""
