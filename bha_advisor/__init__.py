"""bha_advisor: a ROS 2 digital-twin drilling advisor for point-the-bit RSS assemblies.

The folders are the architecture; imports run downward only (``tests/test_pure_imports.py``
imports every module of a layer with the libraries it may not use blocked):

=========  =============================================================  ==================
layer      what it holds                                                  may import
=========  =============================================================  ==================
model      the beam physics: coefficients, stationary solve, validity     numpy
well       trajectory geometry: minimum curvature, positions              numpy
twin       the pure digital twin: advisor, calibration, projection,       model, well
           hindcast, the synthetic well
io         the file system, safely: bounded inputs, atomic outputs        stdlib
params     configuration: parameter table, YAML, calibration state        + io, model, twin
msgs       messages without ROS: ``.msg`` parser, CDR, QoS table          + params
bag        MCAP bags and rosbag2 folders                                  + msgs
importers  WITSML, LAS and CSV into a bag                                 + bag
rig        WITS and OPC UA codecs, maps and rig simulators                + bag
view       Rerun sink, well report, thesis figures                        + bag
jobs       offline jobs: replay, fleet, the simulators' commands          + view, rig
ros        everything that imports rclpy: nodes, bridges, play, record    all of the above
cli.py     the ``bha-advisor`` command line                               everything
=========  =============================================================  ==================

``errors``, ``units`` and ``text`` at the root are the shared foundation (stdlib only).
"""

__version__ = "0.1.0"
