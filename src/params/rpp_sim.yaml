# rpp_sim's parameters (all read-only: the plant is built at start-up): the one declaration
# of them, in generate_parameter_library's format; see rpp_controller.yaml for what is
# generated from it and for our two keys `default_computed` / `default_absent`.
rpp_sim:
  rate_hz:
    type: double
    default_value: 1000.0
    read_only: true
    description: "plant integration and publishing rate (Hz)"
    validation:
      rpp::finite: null
      gt<>: [0.0]
  substeps:
    type: int
    default_value: 1
    read_only: true
    description: "RK4 substeps per period"
    validation:
      bounds<>: [1, 1000]
  model:
    type: string
    default_value: "physical"
    read_only: true
    description: "the plant's model: `physical`, `paper` or a model file (as `rpp_model` reads)"
    validation:
      not_empty<>: null
  joint_names:
    type: string_array
    default_absent: "the model's (`theta1`, `d2`, `d3`)"
    read_only: true
    description: "the three joint names (model order)"
    validation:
      fixed_size<>: [3]
      unique<>: null
      rpp::non_empty_elements: null
  initial_position:
    type: double_array
    default_value: [0.5235987755982988, 0.1, 0.5]
    read_only: true
    description: "initial joint positions (rad, m, m): Table 4's start [30°, 0.1, 0.5]"
    additional_constraints: "within the joint limits"
    validation:
      fixed_size<>: [3]
      rpp::finite: null
  command_timeout:
    type: double
    default_value: 0.25
    read_only: true
    description: "s without a command before `timeout_action`"
    validation:
      rpp::finite: null
      gt<>: [0.0]
  timeout_action:
    type: string
    default_value: "brake"
    read_only: true
    description: "what the plant feels without commands: `brake` (τ = G − D·`brake_rate`·q̇) or `zero_effort`"
    validation:
      one_of<>: [["brake", "zero_effort"]]
  brake_rate:
    type: double
    default_value: 30.0
    read_only: true
    description: "viscous brake rate of `timeout_action` brake (1/s)"
    validation:
      rpp::finite: null
      gt<>: [0.0]
  end_stops:
    type: bool
    default_value: true
    read_only: true
    description: "the joint limits are inelastic end stops"
  noise:
    position_std:
      type: double_array
      default_value: [0.0, 0.0, 0.0]
      read_only: true
      description: "measurement noise std per joint (rad, m, m)"
      validation: &nonneg3
        fixed_size<>: [3]
        rpp::finite: null
        lower_element_bounds<>: [0.0]
    velocity_std:
      type: double_array
      default_value: [0.0, 0.0, 0.0]
      read_only: true
      description: "measurement noise std per joint (rad/s, m/s, m/s)"
      validation: *nonneg3
    seed:
      type: int
      default_value: 0
      read_only: true
      description: "seed of the measurement noise"
      validation:
        gt_eq<>: [0]
  payload_kg:
    type: double
    default_value: 0.0
    read_only: true
    description: "point payload at the tool the controller does not know (kg): model mismatch"
    validation:
      rpp::finite: null
      gt_eq<>: [0.0]
  friction:
    viscous:
      type: double_array
      default_value: [0.0, 0.0, 0.0]
      read_only: true
      description: "joint viscous friction F_v of the plant (N·m·s/rad, N·s/m, N·s/m); replaces the model file's"
      validation: *nonneg3
    coulomb:
      type: double_array
      default_value: [0.0, 0.0, 0.0]
      read_only: true
      description: "joint Coulomb friction F_c of the plant (N·m, N, N), as F_c tanh(q̇/ε); replaces the model file's"
      validation: *nonneg3
    epsilon:
      type: double_array
      default_value: [0.01, 0.01, 0.01]
      read_only: true
      description: "smoothing velocity ε of the Coulomb term's tanh(q̇/ε) (rad/s, m/s, m/s)"
      validation:
        fixed_size<>: [3]
        rpp::finite: null
        rpp::positive_elements: null
  use_sim_time:
    type: bool
    default_value: false
    read_only: true
    description: "stamp with plant time and publish `/clock`"
  lockstep:
    type: bool
    default_value: true
    read_only: true
    description: "with `use_sim_time`: advance only when the command for the last state arrived"
  diagnostics_period:
    type: double
    default_value: 1.0
    read_only: true
    description: "period of the `/diagnostics` status (s)"
    validation:
      rpp::finite: null
      gt<>: [0.0]
  realtime:
    priority:
      type: int
      default_value: 50
      read_only: true
      description: "SCHED_FIFO priority of the plant loop thread (it stands in for the hardware, which `ros2_control_node` reads and writes in its real-time thread); when not permitted, the node runs on with one warning; wall clock only"
      additional_constraints: "0 = the default scheduler"
      validation:
        bounds<>: [0, 99]
    io_priority:
      type: int
      default_value: -1
      read_only: true
      description: "SCHED_FIFO priority of the node's other threads (the I/O thread and RustDDS's, as `rpp_controller`'s `realtime.io_priority`); below `priority`; wall clock only"
      additional_constraints: "automatic = `priority` − 10 (40 at the default, 0 with `priority` 0), 0 = the default scheduler, else below `priority`"
      validation:
        bounds<>: [-1, 98]
    cpu_affinity:
      type: int_array
      default_value: []
      read_only: true
      description: "CPU cores every thread of the node may run on, as `rpp_controller`'s `realtime.cpu_affinity` (set before the DDS participant exists: RustDDS's threads and the plant thread inherit it); cores this machine does not offer are named in one warning and left out; wall clock and lockstep alike"
      additional_constraints: "[] = as started (taskset, systemd CPUAffinity=)"
      validation:
        element_bounds<>: [0, 1023]
        unique<>: null
    direct_send:
      type: bool
      default_value: true
      read_only: true
      description: "the plant thread sends `joint_states` itself, to best-effort and reliable subscribers alike, as `rpp_controller`'s `realtime.direct_send`; wall clock only"
  disturbance:
    effort:
      type: double_array
      default_value: [0.0, 0.0, 0.0]
      read_only: true
      description: "constant generalized force added to the actuators' effort (after their limits) (N·m, N, N)"
      validation:
        fixed_size<>: [3]
        rpp::finite: null
    start:
      type: double
      default_value: 0.0
      read_only: true
      description: "plant time from which `disturbance.effort` acts (s)"
      validation:
        rpp::finite: null
        gt_eq<>: [0.0]
  lifecycle:
    autostart:
      type: bool
      default_value: true
      read_only: true
      description: "configure and activate at start (a managed node driven by `ros2 lifecycle set` or a lifecycle manager: false = wait unconfigured)"
  publish_tf:
    type: bool
    default_value: true
    read_only: true
    description: "publish `/tf` (the URDF's link transforms of the published state, at most every 20 ms) and `robot_description` (transient local)"
  command_interface:
    type: string
    default_value: "joint_state"
    read_only: true
    description: "message type read on `joint_commands`: `joint_state` (`sensor_msgs/JointState`, efforts matched by name) or `float64_multi_array` (`std_msgs/Float64MultiArray` in the order of `joints`, as ros2_control's `JointGroupEffortController` takes on `<controller>/commands`: remap `joint_commands` there)"
    validation:
      one_of<>: [["joint_state", "float64_multi_array"]]
      rpp::stamped_for_lockstep: null
  joints:
    type: string_array
    default_value: []
    read_only: true
    description: "order of a `float64_multi_array` command's entries (ros2_control's `joints` list); empty = `joint_names`' order"
    additional_constraints: "empty or each of joint_names once"
    validation:
      unique<>: null
