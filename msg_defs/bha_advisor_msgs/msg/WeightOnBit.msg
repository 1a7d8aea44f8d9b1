# Surface weight on bit (WOB), stamped. SI units (REP-103).
# header.stamp: time of the measurement (the advisor decides staleness from it).

std_msgs/Header header

# Weight on bit (N), >= 0.
float64 wob_n

# Measured depth of the bit (m); NaN when unknown.
float64 bit_depth_m
