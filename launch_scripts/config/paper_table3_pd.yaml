# The paper's PD gains (Mahmoodabadi & Ziaei 2019, Table 3), as a ROS 2 parameter file.
# Load with: rpp_controller --ros-args --params-file launch_scripts/config/paper_table3_pd.yaml
rpp_controller:
  ros__parameters:
    mode: pd
    pd:
      kp: [50.0, 30.0, 40.0]
      kd: [14.0, 10.0, 12.0]
    fuzzy:
      error_scale: [0.3490658503988659, 0.4, 0.5]
      rate_scale: [0.3490658503988659, 0.4, 0.5]
      dw2_input: error
      width: 1.0
      outer: 1.0
      centre: 0.5
    provenance:
      source: "Mahmoodabadi & Ziaei 2019, Table 3"
