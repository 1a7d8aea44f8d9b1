# ASSUMED 8 1/2 in rotary point-the-bit assembly for the Volve F-9 A section 883-1206 m:
# the thesis case-study tool (Gyrodata Well-Guide 7-100, made for 8 3/8-9 7/8 in holes;
# docs/model.md §5), with buoyancy in the logged mud. The Volve data hold no BHA description
# for this run. The steering force is unknown (published as 0 N): gravity-only advisories.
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
      mud_density_kg_m3: 1200.0        # logged 1.20 g/cm^3
      first_stabilizer: true
    actuator:
      force_max_n: 7500.0             # Table 7: max RSS force 7.5 kN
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
