# One drilling advisory from the stationary model of the near-bit assembly. SI units; the
# deg/30 m and deg/100 ft fields are the industry's dog-leg units, named as such.

std_msgs/Header header

# Status level (the same levels as diagnostic_msgs/DiagnosticStatus).
uint8 STATUS_OK=0
uint8 STATUS_WARN=1
uint8 STATUS_ERROR=2
uint8 status

# Validity bits. Bits 0-6 are the model's (MODEL.md §6); bits 16+ are about the inputs.
uint32 FLAG_WOB_AT_OR_BELOW_G1=1
uint32 FLAG_LARGE_BIT_ANGLE=2
uint32 FLAG_SHORT_BIT_TO_STABILIZER=4
uint32 FLAG_BUCKLING=8
uint32 FLAG_OUT_OF_FIELD_RANGE=16
uint32 FLAG_FORCE_BEYOND_LIMIT=32
uint32 FLAG_TARGET_UNREACHABLE=64
uint32 FLAG_INPUT_REJECTED=65536
uint32 FLAG_INPUT_MISSING=131072
uint32 FLAG_INPUT_STALE=262144
uint32 FLAG_STAMP_OUT_OF_ORDER=524288
uint32 FLAG_SURVEY_MD_BACKWARDS=1048576
uint32 FLAG_INPUT_RATE_HIGH=2097152
uint32 FLAG_NO_PREDICTION=4194304
uint32 validity_mask
# One human-readable reason per raised condition, naming the field and the value.
string[] reasons

# The formulation ("consistent" or "thesis") and the upper-stabilizer condition used.
string formulation
string upper_condition

# Prediction (NaN when no prediction could be made: see FLAG_NO_PREDICTION).
float64 curvature_per_m
# Signed build rate: > 0 builds inclination, < 0 drops.
float64 build_rate_deg_per_30m
float64 build_rate_deg_per_100ft
# Dog-leg severity: the magnitude of the build rate (planar model).
float64 dls_deg_per_30m
float64 dls_deg_per_100ft
# "build", "drop", "hold", or "" without a prediction.
string tendency
# Tendency region I-IV of thesis §3.1 as 1-4; 0 on a boundary or without a prediction.
uint8 region
float64 bit_tilt_rad
float64 penetration_inclination_rad
float64 overgauge
# BHA chord inclination theta_m used by the model (rad).
float64 chord_inclination_rad

# Steering advice: the force that reaches the target build rate, clamped to the actuator
# limit, and the build-rate range achievable at +/- the actuator limit.
float64 target_build_rate_deg_per_30m
float64 recommended_force_n
bool recommended_force_clamped
float64 achievable_min_deg_per_30m
float64 achievable_max_deg_per_30m
float64 actuator_force_max_n

# Drift from the surveys: build rate measured between the last two stations and the predicted
# build rate in force when the newest station arrived (NaN until two stations exist).
float64 measured_build_rate_deg_per_30m
float64 predicted_build_rate_at_survey_deg_per_30m

# The inputs actually used, with their stamps and their ages relative to the newest stamp
# seen on any input (s). Ages are NaN and stamps zero for an input never received.
float64 wob_n
builtin_interfaces/Time wob_stamp
float64 wob_age_s
float64 force_n
builtin_interfaces/Time force_stamp
float64 force_age_s
float64 survey_md_m
float64 survey_inclination_rad
float64 survey_azimuth_rad
builtin_interfaces/Time survey_stamp
float64 survey_age_s
