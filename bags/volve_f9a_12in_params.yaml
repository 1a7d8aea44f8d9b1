# ASSUMED 12 1/4 in rotary point-the-bit assembly for the Volve F-9 A section 491-883 m.
# The Volve data hold no BHA description for this run; these values are plausible choices
# from the thesis's Table 3 ranges for a 12 1/4 in hole, not the real tool:
#   ell = 9 m, k1 = k2 = k4 = 1/6 (1.5 m each), OD 9 1/2 in, ID 2 13/16 in (equivalent
#   collar), actuator mid-housing, bit radius 6.125 in, gauge height 6 in (nu ~ 1), xi = 75,
#   G1 = 10 kN, actuator limit 20 kN (Table 4), buoyancy in the logged 1.21 g/cm^3 mud.
# The steering force is unknown (published as 0 N): the advisories are gravity-only.
bha_advisor:
  ros__parameters:
    assembly:
      length_m: 9.0
      lambda1_m: 1.5
      lambda2_m: 1.5
      lambda3_m: 4.5
      lambda4_m: 1.5
      actuator_fraction_of_lambda3: 0.5   # actuator mid-housing: Lambda = 0.4167
      od_m: 0.2413
      id_m: 0.0714375
      youngs_modulus_pa: 2.1e+11       # 210 GPa
      steel_density_kg_m3: 8000.0
      mud_density_kg_m3: 1210.0
      first_stabilizer: true
    actuator:
      force_max_n: 20000.0
    bit:
      radius_m: 0.155575
      gauge_height_m: 0.1524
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
      wob_stale_s: 600.0             # the time base is derived from ROP (depth log)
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
