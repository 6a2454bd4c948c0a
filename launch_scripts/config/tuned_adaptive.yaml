# Gains tuned by rpp_tune (preset `default`, seed 1), stage Adaptive.
# Gamma of m_rad_kg and bias_d3_n adjusted by hand after the PSO (see provenance.hand_adjusted).
# Load with: rpp_controller --ros-args --params-file tuned_adaptive.yaml
rpp_controller:
  ros__parameters:
    mode: adaptive
    adaptive:
      lambda: [28.840975339317126, 29.868998580325982, 19.78538904815261]
      kd: [468.0076045657287, 268.17787950859974, 534.5140780445558]
      gamma: [18.960242217626117, 0.3601708514828223, 3.0915348907108613, 247.7398725599066, 300.0, 5196.7560298541475, 0.45828672350420796, 700.0]
      theta_min: [0.09000000000000001, -0.6000000000000001, 1.0, 2.5, 1.0, -20.0, -50.0, -30.0]
      theta_max: [0.27, -0.2, 13.0, 17.5, 13.0, 20.0, 50.0, 30.0]
    fuzzy:
      error_scale: [0.3490658503988659, 0.4, 0.5]
      rate_scale: [0.3490658503988659, 0.4, 0.5]
      dw2_input: error
      width: 1.0
      outer: 1.0
      centre: 0.5
    provenance:
      hand_adjusted: "gamma[4] (m_rad_kg) 15.699111790573506 -> 300.0 and gamma[7] (bias_d3_n) 10000.0 -> 700.0 by hand after the PSO run: the objective does not see the estimates, and with the tuned values b3 absorbed the payload on d3, so m_rad was not learned on the path (payload estimate 97 % off); the objective recorded here is the PSO winner's, not this file's"
      evaluations: 2020
      iterations: 100
      model: "physical"
      objective: 0.17013879462184547
      objective_kind: "sum_i w_i IAE_i (SI) + 0.05 * sum_i RMS(u_i)/u_max_i + 1000 * sum_i |e_i(T)| (SI); mean over 6 scenario(s) [table4_step, table4_step_payload20, table4_step_mass_minus20, table4_step_mass_plus20, table4_step_payload5kg, table4_step_disturbance]; saturation on"
      preset: "default"
      pso: "{\"particles\":20,\"max_iterations\":100,\"inertia\":{\"Constant\":0.7213475204444817},\"c1\":1.1931471805599454,\"c2\":1.1931471805599454,\"velocity_clamp_frac\":0.5,\"seed\":1,\"stall_iterations\":null,\"stall_tolerance\":0.0,\"target_cost\":null}"
      seed: 1
      stage: "adaptive"
      stop: "MaxIterations"
      tool: "rpp_tune 0.1.0"
      tuning_wall_s: 10.874
