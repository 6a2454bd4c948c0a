# rpp_controller's parameters: the one declaration of them, in generate_parameter_library's
# format (https://github.com/PickNikRobotics/generate_parameter_library). build.rs generates
# from it the schema (types, defaults, read-only flags, descriptions, validation: what
# `ros2 param describe` and the README tables show) and the typed `Params` struct with its
# validation (src/params/generated.rs). Nested maps are dotted names (`realtime.priority`).
#
# Two keys of ours besides generate_parameter_library's: a parameter without
# `default_value` has `default_computed: <text>` (the node computes it: the built-in tuned
# gain files, bounds around the start-up model) or `default_absent: <text>` (not declared
# unless given at start-up; the text says what applies without it). Custom validators
# (`rpp::finite`, …) are the functions of src/params/validators.rs. As in
# generate_parameter_library, `__map_joint_names:` declares one parameter per joint of
# `joint_names` (`constraints.<joint>.goal`: `constraints.theta1.goal`, …), read by the node.
rpp_controller:
  rate_hz:
    type: double
    default_value: 1000.0
    read_only: true
    description: "control loop rate (Hz)"
    validation:
      gt<>: [0.0]
      lt_eq<>: [20000.0]
  state_timeout:
    type: double
    default_value: 0.2
    description: "s without a fresh joint state before the controller stops commanding; it resumes by holding the current position"
    validation:
      rpp::finite: null
      gt<>: [0.0]
  use_sim_time:
    type: bool
    default_value: false
    read_only: true
    description: "one step per new joint state, on plant time (lockstep with the sim) instead of the timer"
  model:
    type: string
    default_value: "physical"
    read_only: true
    description: "the controller's model of the arm: `physical`, `paper` or a model file (as `rpp_model` reads)"
    validation:
      not_empty<>: null
  joint_names:
    type: string_array
    default_absent: "the model's (`theta1`, `d2`, `d3`)"
    read_only: true
    description: "the names matched in `joint_states` and sent in `joint_commands` (model order)"
    validation:
      fixed_size<>: [3]
      unique<>: null
      rpp::non_empty_elements: null
  saturate:
    type: bool
    default_value: true
    description: "clamp the effort to the model's actuator limits and report it"
  gains_file:
    type: string
    default_value: ""
    description: "a gain file (ROS 2 parameter YAML of any mode, as `rpp_tune` writes) to load now; SIGHUP reloads it"
    additional_constraints: "empty = none"
  realtime:
    priority:
      type: int
      default_value: 50
      read_only: true
      description: "SCHED_FIFO priority of the loop thread (the publisher thread runs one below); as `ros2_control_node`, 50 is tried and, when not permitted, the node runs on with one warning; wall clock only: with `use_sim_time` the I/O thread steps the loop per state and publishes (lockstep), and the other `realtime.*` but `realtime.cpu_affinity` do not apply"
      additional_constraints: "0 = the default scheduler"
      validation:
        bounds<>: [0, 99]
    io_priority:
      type: int
      default_value: -1
      read_only: true
      description: "SCHED_FIFO priority of the node's other threads: the I/O thread (subscriptions, services, lifecycle, diagnostics) and RustDDS's event-loop and discovery threads, which inherit it (it is set before the DDS participant is created; Fast DDS's ThreadSettings set the same for its threads), so a busy machine delays neither a state on its way to the loop nor a command on its way out; below `priority`, so the loop preempts them; wall clock only"
      additional_constraints: "automatic = `priority` − 10 (40 at the default, 0 with `priority` 0), 0 = the default scheduler, else below `priority`"
      validation:
        bounds<>: [-1, 98]
    cpu:
      type: int
      default_value: -1
      read_only: true
      description: "CPU to pin the loop thread to"
      additional_constraints: "-1 = none"
      validation:
        bounds<>: [-1, 4095]
    cpu_affinity:
      type: int_array
      default_value: []
      read_only: true
      description: "CPU cores every thread of the node may run on (`sched_setaffinity`, as `ros2_control_node`'s `cpu_affinity`): set on the I/O thread before the DDS participant exists, so RustDDS's threads and the loop and publisher threads inherit it (`realtime.cpu` then moves the loop thread alone); one core for the whole node spares the cross-core wake-ups of its thread hand-offs (README Speed); cores this machine does not offer are named in one warning and left out (none left: it keeps the cores it started on); wall clock and lockstep alike"
      additional_constraints: "[] = as started (taskset, systemd CPUAffinity=)"
      validation:
        element_bounds<>: [0, 1023]
        unique<>: null
    mlockall:
      type: bool
      default_value: false
      read_only: true
      description: "lock the process' memory (a warning when not permitted)"
    direct_send:
      type: bool
      default_value: true
      read_only: true
      description: "the publisher thread sends `joint_commands` and the state topics itself, to best-effort and reliable subscribers alike (a due heartbeat rides along at most every 5 ms), instead of handing each sample to RustDDS's event-loop thread (RustDDS patches 23 and 25: one thread wake-up fewer per cycle, README Speed); a rate-filtered or multicast-only subscriber, a sample too big for one datagram, or DDS Security takes the event loop's path whatever this says; wall clock only"
    take_states_on_event_loop:
      type: bool
      default_value: true
      read_only: true
      description: "RustDDS's event-loop thread, which receives each `joint_states` datagram, validates the state and hands it to the loop itself (RustDDS patch 24: a data listener), instead of waking the I/O thread to do it: one thread wake-up fewer per cycle (README Speed); wall clock only (in lockstep the I/O thread steps the loop per state)"
    publish_on_loop:
      type: bool
      default_value: true
      read_only: true
      description: "the loop thread puts each command on the bus itself right after its cycle (as ros2_control's `write()` runs on the control thread), and the publisher thread only the state topics and `/tf`, waking only while somebody reads them; false: the publisher thread finds each command just after the deadline and sends it, one thread wake-up more per cycle (README Speed) but no serialization, DDS writer lock or `sendto` on the real-time thread (the cycle itself allocates nothing either way); wall clock only"
    spin:
      type: double
      default_value: -1.0
      read_only: true
      description: "busy-wait this long before each deadline instead of sleeping through it (s): the loop wakes early and spins to the deadline, trading up to spin/T of a core for less wake-up lateness (wall clock, and only while the loop runs SCHED_FIFO; see README Speed)"
      additional_constraints: "automatic = min(20 µs, T/20), 0 = off"
      validation:
        rpp::sub_period: null
  diagnostics_period:
    type: double
    default_value: 1.0
    description: "period of the `/diagnostics` status (s)"
    validation:
      rpp::finite: null
      gt<>: [0.0]
  state_publish_every:
    type: int
    default_value: 1
    description: "publish `controller_state`, `fuzzy_state` and `adaptive_state` every N commands, on the wall clock each only while a subscriber is matched (nothing is built for nobody: the topics are volatile)"
    validation:
      bounds<>: [1, 10000]
  phase_lock:
    enabled:
      type: bool
      default_value: true
      read_only: true
      description: "lock the loop's phase so each cycle comes `phase_lock.offset` after a joint state arrives (wall clock; moves a deadline by <= T/500 per cycle)"
    offset:
      type: double
      default_value: -1.0
      read_only: true
      description: "wanted delay from a state's arrival to the cycle that uses it (s)"
      additional_constraints: "automatic = min(70 µs, T/4)"
      validation:
        rpp::sub_period: null
  state_grace:
    type: double
    default_value: -1.0
    read_only: true
    description: "take the state as it arrives: how long a cycle whose joint state has not come by its deadline waits for it, parked and woken as it arrives (s; wall clock; the deadlines do not move; see README Speed)"
    additional_constraints: "automatic = min(250 µs, T/4), 0 = off"
    validation:
      rpp::sub_period: null
  lifecycle:
    autostart:
      type: bool
      default_value: true
      read_only: true
      description: "configure and activate at start (a managed node driven by `ros2 lifecycle set` or a lifecycle manager: false = wait unconfigured)"
  publish_tf:
    type: bool
    default_value: false
    read_only: true
    description: "publish `/tf` (the URDF's link transforms of each answered state, and the reference as frame `tool0_setpoint`, at most every 20 ms) and `robot_description` (transient local)"
  command_interface:
    type: string
    default_value: "joint_state"
    read_only: true
    description: "message type on `joint_commands`: `joint_state` (`sensor_msgs/JointState`, name + effort) or `float64_multi_array` (`std_msgs/Float64MultiArray` in the order of `joints`, as ros2_control's `JointGroupEffortController` reads on `<controller>/commands`: remap `joint_commands` there)"
    validation:
      one_of<>: [["joint_state", "float64_multi_array"]]
  joints:
    type: string_array
    default_value: []
    read_only: true
    description: "order of a `float64_multi_array` command's entries (ros2_control's `joints` list); empty = `joint_names`' order"
    additional_constraints: "empty or each of joint_names once"
    validation:
      unique<>: null
  action_monitor_rate:
    type: double
    default_value: 20.0
    read_only: true
    description: "rate of the `~/follow_joint_trajectory` action's feedback and of its goal checks' results (Hz), as joint_trajectory_controller's"
    validation:
      gt<>: [0.0]
      lt_eq<>: [1000.0]
  constraints:
    stopped_velocity_tolerance:
      type: double
      default_value: 0.01
      description: "action goals: the velocity every joint must be under, from the last point on, for the goal to succeed (rad/s, m/s; 0 = not checked)"
      validation:
        rpp::finite: null
        gt_eq<>: [0.0]
    goal_time:
      type: double
      default_value: 0.0
      description: "action goals: how long after the last point's time a goal may take to get within its goal tolerance before it is aborted (s; 0 = wait for ever)"
      validation:
        rpp::finite: null
        gt_eq<>: [0.0]
    __map_joint_names:
      trajectory:
        type: double
        default_value: 0.0
        description: "action goals: the path tolerance of joint <joint> while the trajectory runs (rad, m; 0 = not checked); a goal's path_tolerance overrides it"
        validation:
          rpp::finite: null
          gt_eq<>: [0.0]
      goal:
        type: double
        default_value: 0.0
        description: "action goals: the position tolerance of joint <joint> from the last point on (rad, m; 0 = not checked); a goal's goal_tolerance overrides it"
        validation:
          rpp::finite: null
          gt_eq<>: [0.0]
  mode:
    type: string
    default_computed: "`fuzzy_pd`"
    description: "control law: `pd`, `fuzzy_pd`, `fuzzy_pid` (fuzzy PD + integral), `robust` (fuzzy PD + boundary-layer robust term), `adaptive` (Slotine-Li, estimates on `rpp_controller/adaptive_state`), `fuzzy_direct` (fuzzy PD + gravity, no inverse dynamics)"
    additional_constraints: "switching at run time is bumpless into fuzzy_pid, robust, adaptive and fuzzy_direct"
    validation:
      one_of<>: [["pd", "fuzzy_pd", "fuzzy_pid", "robust", "adaptive", "fuzzy_direct"]]
  pd:
    kp: &gains3
      type: double_array
      default_computed: "tuned"
      description: "pd: K_P per joint (1/s²)"
      validation: &nonneg3
        fixed_size<>: [3]
        rpp::finite: null
        lower_element_bounds<>: [0.0]
    kd:
      <<: *gains3
      description: "pd: K_D per joint (1/s)"
  fuzzy_pd:
    kp_base:
      <<: *gains3
      description: "fuzzy_pd, fuzzy_pid, robust: K_P base per joint (1/s²)"
    kp_reg:
      <<: *gains3
      description: "fuzzy_pd, fuzzy_pid, robust: K_P regulation part (× ΔW1) (1/s²)"
    kd_base:
      <<: *gains3
      description: "fuzzy_pd, fuzzy_pid, robust: K_D base per joint (1/s)"
    kd_reg:
      <<: *gains3
      description: "fuzzy_pd, fuzzy_pid, robust: K_D regulation part (× ΔW2) (1/s)"
  fuzzy_pid:
    ki:
      type: double_array
      default_value: [1000.0, 1000.0, 1000.0]
      description: "fuzzy_pid: K_I per joint (1/s³), a = q̈_d − K_P e − K_D ė − K_I ∫e"
      additional_constraints: "stable for K_I < K_D K_P"
      validation: *nonneg3
    integral_limit:
      type: double_array
      default_value: [0.005, 0.02, 0.01]
      description: "fuzzy_pid: limit on |∫e| per joint (rad·s, m·s)"
      validation: *nonneg3
  robust:
    lambda:
      type: double_array
      default_value: [20.0, 20.0, 20.0]
      description: "robust: Λ of σ = ė + Λe (1/s)"
      validation: &pos3
        fixed_size<>: [3]
        rpp::finite: null
        rpp::positive_elements: null
    boundary_layer:
      type: double_array
      default_value: [0.02, 0.02, 0.02]
      description: "robust: boundary-layer half-width φ on σ (rad/s, m/s)"
      validation: *pos3
    margin:
      type: double_array
      default_value: [0.5, 0.5, 0.5]
      description: "robust: reaching margin η beyond the bounds (rad/s², m/s²)"
      validation: *nonneg3
    theta_min: &theta
      type: double_array
      default_computed: "model θ −30 %, bias −(10, 30, 20)"
      description: "robust: lower bounds on the true model parameters θ (must contain the model's θ; follows the start-up model unless given)"
      additional_constraints: "one per model parameter: j_a_kg_m2, h_kg_m, mu_kg, m_lift_kg, m_rad_kg, bias_theta1_n_m, bias_d2_n, bias_d3_n"
      validation: &theta8
        fixed_size<>: [8]
        rpp::finite: null
    theta_max:
      <<: *theta
      default_computed: "model θ +30 %, +6 kg, bias +(10, 30, 20)"
      description: "robust: upper bounds on the true model parameters θ (must contain the model's θ; follows the start-up model unless given)"
  adaptive:
    lambda:
      type: double_array
      default_value: [15.0, 15.0, 15.0]
      description: "adaptive: Λ of s = ė + Λe (1/s)"
      validation: *pos3
    kd:
      type: double_array
      default_value: [60.0, 250.0, 150.0]
      description: "adaptive: K_D on s (N·m·s/rad, N·s/m, N·s/m)"
      validation: *pos3
    gamma:
      type: double_array
      default_value: [0.5, 0.5, 5.0, 5.0, 5.0, 100.0, 500.0, 500.0]
      description: "adaptive: adaptation gains Γ (diagonal; 0 freezes an estimate); the estimates start at the model's θ"
      additional_constraints: ">= 0 (the law's check, which names the model parameter), one per model parameter: j_a_kg_m2, h_kg_m, mu_kg, m_lift_kg, m_rad_kg, bias_theta1_n_m, bias_d2_n, bias_d3_n"
      validation: *theta8
    theta_min:
      <<: *theta
      default_computed: "model θ −50 %, bias −(20, 50, 30)"
      description: "adaptive: lower bounds of the projection box on the estimates (must contain the model's θ; follows the start-up model unless given)"
    theta_max:
      <<: *theta
      default_computed: "model θ +50 %, +10 kg, bias +(20, 50, 30)"
      description: "adaptive: upper bounds of the projection box on the estimates (must contain the model's θ; follows the start-up model unless given)"
  fuzzy_direct:
    kp_base:
      type: double_array
      default_value: [150.0, 1000.0, 500.0]
      description: "fuzzy_direct: K_P base per joint (N·m/rad, N/m, N/m)"
      validation: *nonneg3
    kp_reg:
      type: double_array
      default_value: [150.0, 1000.0, 500.0]
      description: "fuzzy_direct: K_P regulation part (× ΔW1)"
      validation: *nonneg3
    kd_base:
      type: double_array
      default_value: [30.0, 150.0, 80.0]
      description: "fuzzy_direct: K_D base per joint (N·m·s/rad, N·s/m, N·s/m)"
      validation: *nonneg3
    kd_reg:
      type: double_array
      default_value: [5.0, 10.0, 10.0]
      description: "fuzzy_direct: K_D regulation part (× ΔW2)"
      validation: *nonneg3
  fuzzy:
    error_scale:
      type: double_array
      default_computed: "Table 4's steps [20°, 0.4, 0.5]"
      description: "fuzzy scheduler: error normalisation E per joint (rad, m, m)"
      validation: *pos3
    rate_scale:
      type: double_array
      default_computed: "Table 4's steps [20°, 0.4, 0.5]"
      description: "fuzzy scheduler: error-rate normalisation per joint (rad/s, m/s, m/s)"
      validation: *pos3
    dw2_input:
      type: string
      default_computed: "`error`"
      description: "fuzzy scheduler: input of ΔW2"
      validation:
        one_of<>: [["error", "error_rate"]]
    width:
      type: double
      default_computed: "1.0"
      description: "fuzzy scheduler: breakpoint of the sets on the normalised axis"
      validation:
        rpp::finite: null
        gt<>: [0.0]
    outer:
      type: double
      default_computed: "1.0"
      description: "fuzzy scheduler: rule output of NL and PL"
      validation:
        rpp::finite: null
    centre:
      type: double
      default_computed: "0.5"
      description: "fuzzy scheduler: rule output of Z"
      validation:
        rpp::finite: null
