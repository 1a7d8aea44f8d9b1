# WITS Level 0 mapping of bha_advisor_wits_bridge and `bha-advisor wits-serve`:
# code RRII -> field, unit (by name; others are refused) and an optional scale
# (SI value = raw * scale * unit factor). Codes must be quoted strings.
#
# Fields and their units:
#   date YYMMDD, time HHMMSS (item 05/06 of a record; UTC; decimals of a second allowed)
#   wob, steering_force: N, KN, KDN (10 kN), KLB (1000 lbf)
#   bit_depth, survey_md: M, F
#   inclination, azimuth, toolface: DEG, RAD
#   steering_ratio: PCT, FRACTION (of actuator.force_max_n; signed, > 0 builds)
codes:
  # Record 01, time-based general drilling (standard WITS items).
  "0105": {field: date, unit: YYMMDD}
  "0106": {field: time, unit: HHMMSS}
  "0108": {field: bit_depth, unit: M}          # DBTM, bit depth (measured)
  "0116": {field: wob, unit: KDN}              # WOBA, weight on bit, surface average
  # Record 07, survey (standard WITS items; event-driven, one frame per new survey).
  "0705": {field: date, unit: YYMMDD}
  "0706": {field: time, unit: HHMMSS}
  "0708": {field: survey_md, unit: M}          # DSVM, survey depth (measured)
  "0713": {field: inclination, unit: DEG}      # SINC
  "0715": {field: azimuth, unit: DEG}          # SAZC, corrected azimuth
  # ---------------------------------------------------------------------------------------
  # CUSTOM CODES: WITS has no standard item for an RSS steering command. Record 80 below is
  # an EXAMPLE only. CHANGE THESE to the spare or job-specific items your rig or service
  # company actually sends. For a force in kN instead of a ratio, use e.g.
  #   "8010": {field: steering_force, unit: KN}
  "8005": {field: date, unit: YYMMDD}          # CUSTOM: date of the steering record
  "8006": {field: time, unit: HHMMSS}          # CUSTOM: time of the steering record
  "8010": {field: steering_ratio, unit: PCT}   # CUSTOM: steering ratio, % of actuator.force_max_n
  "8011": {field: toolface, unit: DEG}         # CUSTOM: toolface set-point
