"""Well-path geometry: minimum curvature, positions, projection along a path.

Layer rule: numpy and ``bha_advisor.errors``/``units`` only. No ROS, no file formats, and
nothing from ``twin``, ``io``, ``ros`` or ``view``.
"""
