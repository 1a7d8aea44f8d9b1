"""bha_advisor: a ROS 2 digital-twin drilling advisor for point-the-bit RSS assemblies.

The package root stays free of ROS imports: ``bha_advisor.model`` is pure numpy.
"""

__version__ = "0.1.0"
