# One MWD continuous inclination (and azimuth) reading, stamped. SI units (REP-103).
# Not a survey station: read while drilling (often rotating), denser and noisier than the
# surveys, by a sensor some metres behind the bit.
# header.stamp: time of the reading.

std_msgs/Header header

# Measured depth of the sensor at the reading (m), not the bit depth.
float64 md_m

# Inclination from vertical (rad), in [0, pi].
float64 inclination_rad

# Azimuth from north, clockwise (rad), in [0, 2 pi); NaN when the reading has none.
float64 azimuth_rad
