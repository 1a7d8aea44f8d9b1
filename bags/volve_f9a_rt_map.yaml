# Log map of the Volve 15/9-F-9 A real-time depth logs (WITSML 1.4.1.1, Schlumberger; "Equinor,
# Volve field data"), for `bha-advisor import --log-map bags/volve_f9a_rt_map.yaml`, with the
# MWD continuous inclination and azimuth. WITSML declares every curve's unit (unitList), so no
# unit is given here; a unit the importer does not know is refused by name.
# Copy this file for another real-time log: change the mnemonics under `fields`, start_utc and
# the sensor offsets.
description: Volve F-9 A real-time depth logs (12.25 in and 8.5 in sections), one row per 0.15 m
format: witsml
index: depth            # depth-indexed: the stamps come from the ROP clock below
fields:
  md: DEPTH             # the index curve (equal to DMEA, the hole depth, on every row); not DEPT
  wob: SWOB             # surface WOB: equal to the USROP log's "Weight on Bit" at the same md
  rop: ROP
  continuous_inclination: INCL_CONT_RT   # MWD continuous inclination (dega)
  continuous_azimuth: AZIM_CONT_RT       # MWD continuous azimuth (dega)
  # GTF_RT (gravity toolface) is in the logs, but whether it is the RSS's set toolface is not
  # labelled, and there is no steering ratio or force: no steering field is mapped.
start_utc: "2016-09-29T00:00:00Z"   # the same origin as bags/volve_usrop_map.yaml; a reconstruction
min_rop_m_per_h: 1.0    # ROP below this (or missing) holds the last valid ROP
sensor_to_bit_m: 15.0   # assumed MWD survey sensor to bit distance (as bags/volve_usrop_map.yaml)
steer_period_s: 5.0     # period of the zero steering commands
# The continuous inclination is logged at the bit depth of its row; against the gyro survey
# of the 12.25 in build it matches the survey 2.4 m shallower (the offset where the median
# difference is zero; see bags/README.md), so the reading is placed 2.4 m behind the bit.
continuous_sensor_to_bit_m: 2.4
continuous_min_spacing_m: 0.1   # at most one reading per 0.1 m of sensor depth
continuous_spike_deg: 5.0       # a reading this far from its neighbours' median is a spike
continuous_max_dls_deg_per_30m: 10.0  # beyond 5 deg + this over the distance from the last survey: left out
