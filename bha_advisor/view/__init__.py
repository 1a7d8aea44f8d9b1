"""What people look at: the Rerun sink and blueprint, the well report, the thesis figures and
the writer of their files.

They draw the advisories as the twin wrote them and compute no physics (the tendency map's
regions come from :mod:`bha_advisor.model.tendency`).

Layer rule: may import ``model``, ``well``, ``twin``, ``io``, ``params``, ``msgs`` and ``bag``;
never rclpy. Imported only on request (rerun-sdk and matplotlib are heavy), so nothing below
depends on it.
"""
