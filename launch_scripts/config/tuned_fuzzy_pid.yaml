# Gains tuned by rpp_tune (preset `default`, seed 1), stage FuzzyPid.
# Load with: rpp_controller --ros-args --params-file tuned_fuzzy_pid.yaml
rpp_controller:
  ros__parameters:
    mode: fuzzy_pid
    fuzzy_pd:
      kp_base: [1199.632497555803, 1199.7104670438719, 1043.8560276866847]
      kp_reg: [1197.330980997788, 1133.760773445438, 619.6376126477842]
      kd_base: [78.14568245598004, 40.20745043324323, 79.4585065137105]
      kd_reg: [4.284839603748105, 69.68038086677898, 1.8390029344057313]
    fuzzy_pid:
      ki: [5031.979443588893, 13742.648320759574, 5871.334659909167]
      integral_limit: [0.0010118957981692825, 0.001, 0.001]
    fuzzy:
      error_scale: [0.3490658503988659, 0.4, 0.5]
      rate_scale: [0.3490658503988659, 0.4, 0.5]
      dw2_input: error
      width: 1.0
      outer: 1.0
      centre: 0.5
    provenance:
      evaluations: 2020
      iterations: 100
      model: "physical"
      objective: 0.1715573827697661
      objective_kind: "sum_i w_i IAE_i (SI) + 0.05 * sum_i RMS(u_i)/u_max_i + 1000 * sum_i |e_i(T)| (SI); mean over 6 scenario(s) [table4_step, table4_step_payload20, table4_step_mass_minus20, table4_step_mass_plus20, table4_step_payload5kg, table4_step_disturbance]; saturation on"
      preset: "default"
      pso: "{\"particles\":20,\"max_iterations\":100,\"inertia\":{\"Constant\":0.7213475204444817},\"c1\":1.1931471805599454,\"c2\":1.1931471805599454,\"velocity_clamp_frac\":0.5,\"seed\":1,\"stall_iterations\":null,\"stall_tolerance\":0.0,\"target_cost\":null}"
      seed: 1
      stage: "fuzzypid"
      stop: "MaxIterations"
      tool: "rpp_tune 0.1.0"
      tuning_wall_s: 9.862
