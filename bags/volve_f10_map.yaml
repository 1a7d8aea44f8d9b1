# Log map of bags/volve_f10_reports_log.csv, the drilling log tools/make_f10.py rebuilds from
# the Volve 15/9-F-10 daily reports ("Equinor, Volve field data"), for `bha-advisor import`.
# Time-indexed: the stamps are the reports' clock (each line's start and end time, the bit
# depth linear in time between), not the rig's sensors. WOB is the midpoint of each line's
# stated range, in metric tonnes (an approximation: the reports give ranges).
description: F-10 daily reports, drilling lines rebuilt as a log (a row every 5 s while drilling)
format: csv
delimiter: ","
index: time
fields:
  time: time
  md: {column: md_m, unit: m}
  wob: {column: wob_t, unit: tf}
sensor_to_bit_m: 15.0   # assumed MWD survey sensor to bit distance
steer_period_s: 5.0     # the steering table's setting is repeated this often
