# One drilling advisory from the stationary model of the near-bit assembly. SI units; the
# deg/30 m and deg/100 ft fields are the industry's dog-leg units, named as such.

std_msgs/Header header

# Status level (the same levels as diagnostic_msgs/DiagnosticStatus).
uint8 STATUS_OK=0
uint8 STATUS_WARN=1
uint8 STATUS_ERROR=2
uint8 status

# Validity bits. Bits 0-6 are the model's (docs/model.md §6); bits 16+ are about the inputs.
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

# The twin (docs/model.md §7-8): calibration against surveys, projection ahead of the bit, target.
# With calibration_mode "off" these are NaN (counts 0) and the fields above are the physics.
# With "online", build_rate_*, curvature_per_m, dls_*, tendency, the achievable range and
# the recommended force above are the calibrated model's.
uint32 FLAG_CALIBRATION_OUTLIER=16777216
uint32 FLAG_CALIBRATION_APPROXIMATE=33554432
# The commanded steering has no effect the surveys can see (they disagree with it at n sigma).
uint32 FLAG_STEERING_NO_RESPONSE=67108864
# The projection at the bit is further from the well plan than n sigma of its position.
uint32 FLAG_OFF_PLAN=134217728
# Survey quality control refused a station (named in the reasons).
uint32 FLAG_SURVEY_REJECTED=268435456
string calibration_mode
float64 physics_build_rate_deg_per_30m
float64 calibrated_build_rate_deg_per_30m
float64 calibrated_build_rate_sigma_deg_per_30m
# Right curvature as a rate (> 0 turns right), the turn rate d(azimuth)/ds (NaN near the
# vertical), the total DLS and the toolface of the hole curvature (rad, 0 high side).
float64 right_rate_deg_per_30m
float64 turn_rate_deg_per_30m
float64 total_dls_deg_per_30m
float64 curvature_toolface_rad
# The 3D recommendation: force magnitude and toolface that land the target build and turn.
float64 target_turn_rate_deg_per_30m
float64 recommended_force_magnitude_n
float64 recommended_toolface_rad
bool recommended_3d_clamped
float64 achieved_build_rate_deg_per_30m
float64 achieved_right_rate_deg_per_30m
# Projection from the latest survey to the bit (through the recorded inputs) and
# projection_ahead_m beyond it (under the current inputs), with 1 sigma; positions by minimum
# curvature from the tie-in of the first survey station received (m).
float64 bit_depth_m
float64 projected_md_at_bit_m
float64 projected_inclination_at_bit_rad
float64 projected_inclination_at_bit_sigma_rad
float64 projected_azimuth_at_bit_rad
float64 projected_azimuth_at_bit_sigma_rad
float64 projected_tvd_at_bit_m
float64 projected_north_at_bit_m
float64 projected_east_at_bit_m
float64 projected_md_ahead_m
float64 projected_inclination_ahead_rad
float64 projected_inclination_ahead_sigma_rad
float64 projected_azimuth_ahead_rad
float64 projected_azimuth_ahead_sigma_rad
float64 projected_tvd_ahead_m
float64 projected_north_ahead_m
float64 projected_east_ahead_m
# The calibration parameters in use with their 1 sigma (reported units; see CalibrationState).
float64 calibration_steering_gain
float64 calibration_steering_gain_sigma
float64 calibration_gravity_gain
float64 calibration_gravity_gain_sigma
float64 calibration_build_bias_deg_per_30m
float64 calibration_build_bias_deg_per_30m_sigma
float64 calibration_walk_bias_deg_per_30m
float64 calibration_walk_bias_deg_per_30m_sigma
uint32 calibration_updates
uint32 calibration_outliers

# The advice in the driller's words: one line built from the fields below, and what it steers to
# ("plan", "build_rate" or "attitude"; "" without a prediction).
string advice
string target_source
# A point-the-bit tool commanded as a steering ratio (0-100 %) at recommended_toolface_rad: its
# rated curvature at 100 %, the ratio to downlink (clamped to 0-100) and the ratio the target
# needs (unclamped: > 100 when the target is beyond the tool).
float64 tool_rated_dls_deg_per_30m
float64 recommended_steering_ratio_pct
float64 required_steering_ratio_pct
# The well plan at the bit's projected md (NaN without a plan): its attitude, the projected bit's
# offset from it (> 0: above the plan, right of it) and that distance in units of its 1 sigma;
# the one circular arc from the bit's attitude back to the plan's (DLS, toolface, length).
float64 plan_inclination_at_bit_rad
float64 plan_azimuth_at_bit_rad
float64 plan_offset_high_m
float64 plan_offset_right_m
float64 plan_offset_sigma
float64 plan_arc_dls_deg_per_30m
float64 plan_arc_toolface_rad
float64 plan_arc_length_m
# What projected_tvd_* are measured from (a datum named in the plan or params, or "" when unknown).
string tvd_datum
# The published projection's model-average weight of the twin (1 - the constant rate's), and
# the bias process noise q_b adapted online (NaN with the fixed estimator).
float64 published_twin_weight
float64 bias_noise_deg_per_30m_per_sqrt_m
# The latest continuous inclination/azimuth assimilated, and how many were.
float64 continuous_md_m
float64 continuous_inclination_rad
float64 continuous_azimuth_rad
uint32 continuous_updates
