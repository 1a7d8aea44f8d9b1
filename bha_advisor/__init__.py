"""bha_advisor: a ROS 2 digital-twin drilling advisor for point-the-bit RSS assemblies.

The folders are the architecture; imports run downward only (a test enforces it):

========  ================================================================  ==============
layer     what it holds                                                     may import
========  ================================================================  ==============
model     the beam physics: coefficients, stationary solve, validity        numpy
well      trajectory geometry: minimum curvature, positions                 numpy
twin      the pure digital twin: settings, advisor (calibration, hindcast)   model, well
io        files and wire formats without ROS: bags, CDR, configs, builders   + twin
jobs      offline jobs: replay                                              + io, view
view      Rerun sink and blueprint (reports, figures)                        + io
ros       everything that imports rclpy: node, conversions, QoS, play       everything
cli.py    the ``bha-advisor`` command line                                  everything
========  ================================================================  ==============

``errors`` and ``units`` at the root are the shared foundation (stdlib only).
"""

__version__ = "0.1.0"
