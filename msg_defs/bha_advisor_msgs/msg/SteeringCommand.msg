# RSS steering-force command, stamped. SI units (REP-103).

std_msgs/Header header

# Signed actuator force (N). Positive pushes the shaft toward the low side (the same way as
# gravity), which points the bit up and builds for typical assemblies (MODEL.md §1).
float64 force_n

# Toolface (rad), reserved for 3D steering; NaN when not given. The planar model ignores it.
float64 toolface_rad
