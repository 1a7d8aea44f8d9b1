"""What people look at: the Rerun sink and blueprint, the well report, the thesis figures and
the writer of their files.

Layer rule: may import ``model``, ``well``, ``twin``, ``io``, ``params``, ``msgs`` and ``bag``;
never rclpy. Imported only on request (rerun-sdk and matplotlib are heavy), so nothing below
depends on it.
"""
