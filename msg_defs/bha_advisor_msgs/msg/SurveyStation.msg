# One survey station, stamped. SI units (REP-103).

std_msgs/Header header

# Measured depth of the station (m), strictly increasing from station to station.
float64 md_m

# Inclination from vertical (rad), in [0, pi].
float64 inclination_rad

# Azimuth from north, clockwise (rad), in [0, 2 pi).
float64 azimuth_rad
