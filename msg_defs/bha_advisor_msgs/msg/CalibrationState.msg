# The twin's calibration state (docs/model.md §7): a linear Kalman filter over four physically
# named parameters, published on "calibration" (reliable, transient local) after every update.

std_msgs/Header header

# "online" or "off".
string mode

# steering_gain, gravity_gain (1), build_bias_deg_per_30m, walk_bias_deg_per_30m (deg/30 m).
string[] names
float64[] values
float64[] sigmas
# Covariance in the filter's internal units (gains 1, biases 1/m), row-major 4x4.
float64[16] covariance

# The md the covariance refers to, and the last survey station used (NaN before the first).
float64 md_m
float64 last_station_md_m
float64 last_station_inclination_rad
float64 last_station_azimuth_rad
builtin_interfaces/Time last_station_stamp

uint32 updates
uint32 outliers
uint32 approximate
uint32 skipped
# The last survey's outcome ("updated", "outlier", "skipped" or "") and its reason.
string last_status
string last_reason

# SHA-256 of the assembly, bit and model parameters the state belongs to.
string assembly_hash
# The state file ("" = none) and, when one was refused at start, why.
string state_path
string load_error
