# The paper's PSO-tuned fuzzy-PD gains (Mahmoodabadi & Ziaei 2019, Table 5), as a ROS 2
# parameter file. Variable order as in Table 5: K_P^b, K_P^r, K_D^b, K_D^r per joint.
#
# K_D1^r is lost from the extracted table. We use 14.0: the two other regulation D gains
# (K_D2^r = 10.00, K_D3^r = 12.00) equal Table 3's K_D2 and K_D3, so Table 3's K_D1 = 14
# is the value that fits the pattern (they sit on the same bound). This is our choice,
# not the paper's number.
rpp_controller:
  ros__parameters:
    mode: fuzzy_pd
    fuzzy_pd:
      kp_base: [50.0, 27.92, 35.69]
      kp_reg: [50.0, 27.79, 35.03]
      kd_base: [10.99, 10.61, 12.0]
      kd_reg: [14.0, 10.0, 12.0]
    fuzzy:
      error_scale: [0.3490658503988659, 0.4, 0.5]
      rate_scale: [0.3490658503988659, 0.4, 0.5]
      dw2_input: error
      width: 1.0
      outer: 1.0
      centre: 0.5
    provenance:
      source: "Mahmoodabadi & Ziaei 2019, Table 5"
      kd_reg_1: "chosen (lost in the extracted table): 14.0 = Table 3 K_D1"
