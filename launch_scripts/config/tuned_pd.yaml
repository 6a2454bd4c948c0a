# Gains tuned by rpp_tune (preset `default`, seed 1), stage Pd.
# Load with: rpp_controller --ros-args --params-file pd_gains.yaml
rpp_controller:
  ros__parameters:
    mode: pd
    pd:
      kp: [150.0, 150.0, 150.0]
      kd: [16.80050866640229, 16.959578466780197, 17.16096500997181]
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
      objective: 0.2310348241935628
      objective_kind: "sum_i w_i IAE_i (SI) + 0.05 * sum_i RMS(u_i)/u_max_i; mean over 4 scenario(s) [table4_step, table4_step_payload20, table4_step_mass_minus20, table4_step_mass_plus20]; saturation on"
      preset: "default"
      pso: "{\"particles\":20,\"max_iterations\":100,\"inertia\":{\"Constant\":0.7213475204444817},\"c1\":1.1931471805599454,\"c2\":1.1931471805599454,\"velocity_clamp_frac\":0.5,\"seed\":1,\"stall_iterations\":null,\"stall_tolerance\":0.0,\"target_cost\":null}"
      seed: 1
      stage: "pd"
      stop: "MaxIterations"
      tool: "rpp_tune 0.1.0"
      tuning_wall_s: 1.253
