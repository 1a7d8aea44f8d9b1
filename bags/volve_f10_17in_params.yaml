# Volve 15/9-F-10, 17 1/2 in section, 1400-1640 m MD: the bag volve_f10_17in.mcap.
# MEASURED: the surveys (the WITSML trajectory), the PowerDrive settings the daily reports
# write (bags/volve_f10_steering.csv: 342 deg / 100 % from 1405 m, 270 deg / 100 % from
# 1443 m, not recorded after the tool change at 1463 m), the reports' clock and WOB ranges.
# ASSUMED, where the reports are silent (the tool is a "powerdrive"; neither its size nor the
# assembly is described): a 17 1/2 in point-the-bit assembly scaled from the thesis's Table 3
# ranges, ell = 10 m, k1 = k2 = k4 = 0.15 (1.5 m each), OD 9 1/2 in, ID 3 in (equivalent
# collar), actuator mid-housing, bit radius 8.75 in, gauge height 6 in, xi = 75, G1 = 10 kN,
# actuator limit 20 kN (Table 4), buoyancy in the 1.40 sg mud the reports give; a rated
# curvature of 3 deg/30 m at 100 % (3.3 deg/100 ft: tools for large holes are rated below the
# 5-8 deg/100 ft of 8 1/2 in point-the-bit tools; the real rating is not in the data). WOB is
# the midpoint of each report line's range: approximate.
bha_advisor:
  ros__parameters:
    assembly:
      length_m: 10.0
      lambda1_m: 1.5
      lambda2_m: 1.5
      lambda3_m: 5.5
      lambda4_m: 1.5
      actuator_fraction_of_lambda3: 0.5   # actuator mid-housing
      od_m: 0.2413                    # 9 1/2 in
      id_m: 0.0762                    # 3 in
      youngs_modulus_pa: 2.1e+11       # 210 GPa
      steel_density_kg_m3: 8000.0
      mud_density_kg_m3: 1400.0        # 1.40 sg (report lines 228, 248)
      first_stabilizer: true
    actuator:
      force_max_n: 20000.0            # Table 4 (100 % steering ratio)
      rated_dls_deg_per_30m: 3.0      # ASSUMED rating at 100 % (see above)
    bit:
      radius_m: 0.22225               # 8.75 in (17 1/2 in bit)
      gauge_height_m: 0.1524          # 6 in
      xi: 75.0
      g1_n: 10000.0                   # frictional threshold G1 = 10 kN
      g0_n_m: 0.0
      g2_n: 0.0
      overgauge0: 0.0
    model:
      formulation: consistent         # or thesis
      upper: blocked                  # or free
      hold_band_deg_per_30m: 0.01
    advisor:
      target_build_rate_deg_per_30m: 0.0   # unknown: hold
      project_survey_to_bit: true
      sensor_to_bit_m: 15.0
      wob_stale_s: 600.0             # the log is rebuilt from report lines (a row every 5 s)
      force_stale_s: 600.0
      survey_stale_s: 1.0e+6
      max_input_rate_hz: 5000.0
    calibration:
      estimator: adaptive             # bias noise estimated online (docs/twin.md); or fixed
    topics:
      wob: wob
      steering: rss_command
      survey: survey
      advisory: advisory
    qos:
      input_depth: 100
      advisory_depth: 1               # the newest advisory is latched for late joiners
    executor: events                  # EventsExecutor (about 3x the throughput); or single
