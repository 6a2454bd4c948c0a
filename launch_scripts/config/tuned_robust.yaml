# Gains tuned by rpp_tune (preset `default`, seed 1), stage Robust.
# Load with: rpp_controller --ros-args --params-file tuned_robust.yaml
rpp_controller:
  ros__parameters:
    mode: robust
    fuzzy_pd:
      kp_base: [840.8178520272888, 50.93252505778426, 796.339234518021]
      kp_reg: [76.69295318501229, 1010.6967140401073, 1119.6067729978315]
      kd_base: [7.27107552421082, 21.695041016094116, 1.0]
      kd_reg: [46.12815567073569, 14.516327669436834, 18.14038368810652]
    robust:
      lambda: [59.64966307842863, 57.88607246514763, 18.583380086154424]
      boundary_layer: [0.006473559741961401, 0.014164663836279215, 0.0014922570633243383]
      margin: [4.429542571750532, 1.6268200670103863, 3.6449716362389815]
      theta_min: [0.126, -0.52, 1.4, 3.5, 1.4, -10.0, -30.0, -20.0]
      theta_max: [0.23400000000000004, -0.27999999999999997, 8.6, 12.5, 8.6, 10.0, 30.0, 20.0]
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
      objective: 0.25058003139884505
      objective_kind: "sum_i w_i IAE_i (SI) + 0.05 * sum_i RMS(u_i)/u_max_i + 1000 * sum_i |e_i(T)| (SI); mean over 6 scenario(s) [table4_step, table4_step_payload20, table4_step_mass_minus20, table4_step_mass_plus20, table4_step_payload5kg, table4_step_disturbance]; saturation on"
      preset: "default"
      pso: "{\"particles\":20,\"max_iterations\":100,\"inertia\":{\"Constant\":0.7213475204444817},\"c1\":1.1931471805599454,\"c2\":1.1931471805599454,\"velocity_clamp_frac\":0.5,\"seed\":1,\"stall_iterations\":null,\"stall_tolerance\":0.0,\"target_cost\":null}"
      seed: 1
      stage: "robust"
      stop: "MaxIterations"
      tool: "rpp_tune 0.1.0"
      tuning_wall_s: 10.5
