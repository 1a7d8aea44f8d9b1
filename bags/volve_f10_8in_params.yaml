# Volve 15/9-F-10, 8 1/2 in section, 3863-4306 m MD: the bag volve_f10_8in.mcap.
# MEASURED: the surveys (the WITSML trajectory), the PowerDrive settings the daily reports
# write (bags/volve_f10_steering.csv), the reports' clock and WOB ranges.
# ASSUMED, where the reports are silent (the tool is named, PD Xceed, a point-the-bit RSS;
# the assembly is not described): the thesis case-study tool (Gyrodata Well-Guide 7-100,
# made for 8 3/8-9 7/8 in holes; docs/model.md §5) as for volve_f9a_8in, buoyancy in the
# 1.30 sg oil-based mud the reports give, and a rated curvature of 6 deg/30 m at 100 %
# (6.6 deg/100 ft, the middle of the 5-8 deg/100 ft point-the-bit tools are rated; PD Xceed's
# own sheet is not in the data). WOB is the midpoint of each report line's range: approximate.
bha_advisor:
  ros__parameters:
    assembly:
      length_m: 7.62                  # 25 ft, bit -> upper stabilizer
      lambda1_m: 1.143                # 3.75 ft, bit -> first stabilizer (k1 = 0.15)
      lambda2_m: 1.143                # 3.75 ft, first stabilizer -> lower housing bearing
      lambda3_m: 4.191                # 13.75 ft, between the housing bearings
      lambda4_m: 1.143                # 3.75 ft, upper housing bearing -> upper stabilizer
      actuator_fraction_of_lambda3: 0.5   # actuator mid-housing: Lambda = 0.425
      od_m: 0.18415                   # 7 1/4 in equivalent collar
      id_m: 0.05715                   # 2 1/4 in
      youngs_modulus_pa: 2.1e+11       # 210 GPa
      steel_density_kg_m3: 8000.0
      mud_density_kg_m3: 1300.0        # 1.30 sg OBM (report line 691)
      first_stabilizer: true
    actuator:
      force_max_n: 7500.0             # Table 7: max RSS force 7.5 kN (100 % steering ratio)
      rated_dls_deg_per_30m: 6.0      # ASSUMED rating at 100 % (see above)
    bit:
      radius_m: 0.10795               # 4.25 in (8 1/2 in bit)
      gauge_height_m: 0.2159          # 8.5 in (docs/model.md §5 reading of Table 7)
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
