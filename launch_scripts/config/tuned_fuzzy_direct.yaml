# Gains tuned by rpp_tune (preset `default`, seed 1), stage FuzzyDirect.
# Load with: rpp_controller --ros-args --params-file tuned_fuzzy_direct.yaml
rpp_controller:
  ros__parameters:
    mode: fuzzy_direct
    fuzzy_direct:
      kp_base: [400.0, 3000.0, 1500.0]
      kp_reg: [400.0, 3000.0, 1500.0]
      kd_base: [1.0, 251.76095391867835, 41.039435222714665]
      kd_reg: [80.0, 1.0, 200.0]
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
      objective: 5.730298867148453
      objective_kind: "sum_i w_i IAE_i (SI) + 0.05 * sum_i RMS(u_i)/u_max_i + 1000 * sum_i |e_i(T)| (SI); mean over 6 scenario(s) [table4_step, table4_step_payload20, table4_step_mass_minus20, table4_step_mass_plus20, table4_step_payload5kg, table4_step_disturbance]; saturation on"
      preset: "default"
      pso: "{\"particles\":20,\"max_iterations\":100,\"inertia\":{\"Constant\":0.7213475204444817},\"c1\":1.1931471805599454,\"c2\":1.1931471805599454,\"velocity_clamp_frac\":0.5,\"seed\":1,\"stall_iterations\":null,\"stall_tolerance\":0.0,\"target_cost\":null}"
      seed: 1
      stage: "fuzzydirect"
      stop: "MaxIterations"
      tool: "rpp_tune 0.1.0"
      tuning_wall_s: 12.554
