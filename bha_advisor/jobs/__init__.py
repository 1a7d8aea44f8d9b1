"""Offline jobs composed from the layers: replay with its scores, fleet replay of many bags
(a process pool or Dask), and the commands that serve a bag as a WITS or OPC UA rig.

Layer rule: may import every layer but ``ros`` (``model``, ``well``, ``twin``, ``io``,
``params``, ``msgs``, ``bag``, ``rig`` and, on request, ``view``); never rclpy (live tools live
in ``ros``).
"""
