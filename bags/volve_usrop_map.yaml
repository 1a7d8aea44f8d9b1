# Log map of the USROP Volve depth logs (Tunkiel, Sui, Wiktorski 2021; "Equinor, Volve field
# data", CC BY-NC-SA 4.0), for `bha-advisor import --log-map bags/volve_usrop_map.yaml`.
# The USROP headers end in their unit ("Weight on Bit kkgf"), so the units are read from
# the file (header_units: last_word); a column whose unit is not in the importer's table
# is refused by name.
# Copy this file for your own well: change the column names under `fields`, the units
# convention, start_utc and the survey sensor offset.
description: USROP_A depth logs (first column a row index), 1 row per 0.03-0.05 m MD
format: csv
delimiter: ","
header_units: last_word
index: depth            # depth-indexed: the stamps come from the ROP clock below
fields:
  md: "Measured Depth m"
  wob: "Weight on Bit kkgf"
  rop: "Rate of Penetration m/h"
  # No RSS settings in these logs: with no steer_force/steer_ratio field the importer
  # publishes 0 N every steer_period_s. A rig log with them would add, e.g.:
  #   steer_ratio: {column: "RSS Steering Ratio", unit: "%"}   # x actuator.force_max_n (--params)
  #   toolface: "RSS Toolface dega"
start_utc: "2016-09-29T00:00:00Z"   # the F-9 A trajectory's survey date; the clock is a reconstruction
min_rop_m_per_h: 1.0    # ROP below this (or missing) holds the last valid ROP
sensor_to_bit_m: 15.0   # assumed MWD survey sensor to bit distance
steer_period_s: 5.0     # period of the zero steering commands
