# The synthetic truth bag synthetic.mcap: written by tools/make_bags.py (do not edit). The
# case-study assembly the truth drilled with (bha_advisor/config/advisor_params.yaml, every
# value as there) and the rating its tool has: the truth's steering gain (1) times the
# model's curvature at full force for this assembly at 100 kN WOB, horizontal
# (bha_advisor.twin.simulate.truth_rated_dls_deg_per_30m): 0.1941 deg/30 m at 100 %, where
# the package's default is a real point-the-bit tool's 6 deg/30 m.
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
      mud_density_kg_m3: 0.0          # no buoyancy (reproduces the thesis tables)
      first_stabilizer: true
    actuator:
      force_max_n: 7500.0             # Table 7: max RSS force 7.5 kN
      rated_dls_deg_per_30m: 0.1941286071512066   # the truth's tool (see the top of this file)
    bit:
      radius_m: 0.10795               # 4.25 in (8 1/2 in bit)
      gauge_height_m: 0.2159          # 8.5 in (docs/model.md reading of Table 7)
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
      target_build_rate_deg_per_30m: 0.2
      project_survey_to_bit: false
      sensor_to_bit_m: 15.0
      wob_stale_s: 10.0
      force_stale_s: 10.0
      survey_stale_s: 7200.0
      max_input_rate_hz: 5000.0
      max_stamp_lead_s: 86400.0       # a stamp further ahead of the newest input is refused
      max_wall_clock_lead_s: 31622400.0   # live node: 366 d ahead of the wall clock (0: no check)
      stamp_resync_after: 10          # consecutive refused stamps on one input before a resync
      plan_file: ""                   # well plan (WITSML trajectory or CSV md/inc/azi; "" = none): docs/plan.md
      plan_look_ahead_m: 30.0         # the arc back reaches the plan's direction this far ahead
      off_plan_sigma: 3.0             # FLAG_OFF_PLAN beyond this many sigma of the projected bit position
    topics:
      wob: wob
      steering: rss_command
      survey: survey
      continuous_inclination: continuous_inclination
      advisory: advisory
    qos:
      input_depth: 100
      advisory_depth: 1               # the newest advisory is latched for late joiners
    rerun:
      mode: "off"                     # or connect (to rerun.url) or save (to rerun.path)
      url: rerun+http://127.0.0.1:9876/proxy
      path: bha_advisor_live.rrd
    calibration:                      # the twin (docs/model.md §7): physical priors, fitted to no well
      mode: "off"                     # or online: learn from every survey
      state_path: ""                  # state file loaded at start, saved after each update ('' = none)
      prior_steering_gain: 1.0
      prior_gravity_gain: 1.0
      prior_build_bias_deg_per_30m: 0.0
      prior_walk_bias_deg_per_30m: 0.0
      sigma_steering_gain: 1.0
      sigma_gravity_gain: 1.0
      sigma_build_bias_deg_per_30m: 2.0
      sigma_walk_bias_deg_per_30m: 2.0
      process_gain_per_sqrt_m: 0.005
      process_bias_deg_per_30m_per_sqrt_m: 0.02
      survey_inclination_sigma_deg: 0.1
      survey_azimuth_sigma_deg: 0.1
      gate_sigma: 4.0
      estimator: adaptive             # or fixed: a fixed bias noise and a 4 sigma gate
      bias_noise_prior_deg_per_30m_per_sqrt_m: 0.3   # adaptive: centre of the bias noise's hyperprior
      bias_noise_prior_decades: 0.5   # adaptive: its spread (log-normal, decades)
    continuous:                       # MWD continuous inclination/azimuth (docs/twin.md)
      mode: assimilate                # or off: the readings are not used
      inclination_sigma_deg: 0.5      # its own noise: noisier than a survey (0.2-0.3 by specification)
      azimuth_sigma_deg: 3.0          # cross-axial direction noise (read while rotating)
      interval_m: 10.0                # one observation spans at least this much sensor depth
      min_spacing_m: 0.1              # rate limit: readings closer than this are dropped
      spike_deg: 5.0                  # beyond this (+ 10 deg/30 m over the distance): a spike
    projection:
      ahead_m: 30.0                   # projection ahead of the bit
      tie_in_tvd_m: 0.0               # position of the first survey station received
      tie_in_north_m: 0.0
      tie_in_east_m: 0.0
      tvd_datum: ""                   # what tie_in_tvd_m is measured from (RKB, MSL); "" = below the first station
    target:
      mode: rate                      # rate (advisor.target_build_rate + turn_rate) or attitude
      turn_rate_deg_per_30m: 0.0
      md_m: 0.0                       # the attitude target (target.mode attitude)
      inclination_deg: 0.0
      azimuth_deg: 0.0
    executor: events                  # EventsExecutor (about 3x the throughput); or single
