//! One schema per node: every parameter's name, type, default, read-only flag, description
//! and constraints, as `generate_parameter_library` gives a ros2_control controller. From it
//! come the declarations (the defaults), the per-parameter checks of a run-time change
//! (known name, type, read-only: [`Schema::check_change`]), `describe_parameters`
//! (`ros2 param describe`) and the README's parameter tables ([`Schema::markdown_table`],
//! kept equal to the README by `tests/ros/param_schema.rs`). Value bounds and the rules between
//! parameters are checked by the node's typed view (`ControllerParams::from_map`,
//! `SimParams::from_map`) over the whole set; the constraints text here states them.
//! Pure: no I/O.

use crate::gains::{ParamMap, ParamValue};

/// A parameter's ROS 2 type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamKind {
    Bool,
    Integer,
    Double,
    String,
    DoubleArray,
    StringArray,
}

impl ParamKind {
    /// ROS's type name (as [`ParamValue::type_name`]).
    pub fn name(self) -> &'static str {
        match self {
            ParamKind::Bool => "bool",
            ParamKind::Integer => "integer",
            ParamKind::Double => "double",
            ParamKind::String => "string",
            ParamKind::DoubleArray => "double array",
            ParamKind::StringArray => "string array",
        }
    }

    /// Whether `v` may be stored under this type (an integer where a double is declared, as
    /// `-p rate_hz:=500` gives one, is taken).
    pub fn accepts(self, v: &ParamValue) -> bool {
        matches!(
            (self, v),
            (ParamKind::Bool, ParamValue::Bool(_))
                | (ParamKind::Integer, ParamValue::Integer(_))
                | (ParamKind::Double, ParamValue::Double(_) | ParamValue::Integer(_))
                | (ParamKind::String, ParamValue::String(_))
                | (ParamKind::DoubleArray, ParamValue::DoubleArray(_))
                | (ParamKind::StringArray, ParamValue::StringArray(_))
        )
    }
}

/// A default the schema states as a constant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Const {
    Bool(bool),
    Integer(i64),
    Double(f64),
    Str(&'static str),
    Doubles(&'static [f64]),
    NoStrings,
}

impl Const {
    fn value(self) -> ParamValue {
        match self {
            Const::Bool(b) => ParamValue::Bool(b),
            Const::Integer(i) => ParamValue::Integer(i),
            Const::Double(d) => ParamValue::Double(d),
            Const::Str(s) => ParamValue::String(s.to_string()),
            Const::Doubles(v) => ParamValue::DoubleArray(v.to_vec()),
            Const::NoStrings => ParamValue::StringArray(Vec::new()),
        }
    }

    fn text(self) -> String {
        let num = |x: f64| {
            if x.fract() == 0.0 && x.abs() < 1e15 {
                format!("{x:.0}")
            } else {
                format!("{x}")
            }
        };
        match self {
            Const::Bool(b) => b.to_string(),
            Const::Integer(i) => i.to_string(),
            Const::Double(d) => format!("{d:?}"),
            Const::Str("") => "`\"\"`".to_string(),
            Const::Str(s) => format!("`{s}`"),
            Const::Doubles(v) if v.len() > 1 && v.iter().all(|x| *x == v[0]) => {
                format!("[{}]×{}", num(v[0]), v.len())
            }
            Const::Doubles(v) => format!("[{}]", v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(", ")),
            Const::NoStrings => "`[]`".to_string(),
        }
    }
}

/// Where a parameter's default comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamDefault {
    /// A constant.
    Value(Const),
    /// Computed by the node (from the built-in gain files, around the model); the text
    /// says what it is in the tables.
    Computed(&'static str),
    /// Not declared unless given at start-up; the text says what applies without it.
    Absent(&'static str),
}

/// One parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamSpec {
    pub name: &'static str,
    pub kind: ParamKind,
    pub default: ParamDefault,
    /// Only settable at start-up.
    pub read_only: bool,
    /// What it is, with its unit.
    pub description: &'static str,
    /// The values it takes (`additional_constraints` of its descriptor).
    pub constraints: &'static str,
}

/// A node's parameters.
#[derive(Debug)]
pub struct Schema {
    /// The node's default name.
    pub node: &'static str,
    pub params: &'static [ParamSpec],
}

impl Schema {
    /// The parameter called `name`.
    pub fn get(&self, name: &str) -> Option<&'static ParamSpec> {
        self.params.iter().find(|p| p.name == name)
    }

    /// The defaults: the constants, and the computed ones taken from `computed` (which
    /// must hold every [`ParamDefault::Computed`] parameter; others in it are ignored).
    pub fn defaults(&self, computed: &ParamMap) -> ParamMap {
        let mut m = ParamMap::new();
        for p in self.params {
            match p.default {
                ParamDefault::Value(c) => {
                    m.insert(p.name.to_string(), c.value());
                }
                ParamDefault::Computed(_) => {
                    if let Some(v) = computed.get(p.name) {
                        m.insert(p.name.to_string(), v.clone());
                    }
                }
                ParamDefault::Absent(_) => {}
            }
        }
        m
    }

    /// Names in `map` the schema does not have.
    pub fn unknown<'a>(&self, map: &'a ParamMap) -> Vec<&'a str> {
        map.keys()
            .map(String::as_str)
            .filter(|k| self.get(k).is_none())
            .collect()
    }

    /// The checks of one run-time change that need no other parameter: a parameter of this
    /// node, not read-only, of its type. The error is the reason `set_parameters` gives.
    pub fn check_change(&self, name: &str, value: &ParamValue) -> Result<&'static ParamSpec, String> {
        let Some(spec) = self.get(name) else {
            return Err(format!("`{name}` is not a parameter of {}", self.node));
        };
        if spec.read_only {
            return Err(format!(
                "`{name}` is read-only at run time: restart {} to change it",
                self.node
            ));
        }
        if !spec.kind.accepts(value) {
            return Err(format!(
                "`{name}` must be a {}, got a {}",
                spec.kind.name(),
                value.type_name()
            ));
        }
        Ok(spec)
    }

    /// The README's table of these parameters (one row each, in schema order).
    pub fn markdown_table(&self) -> String {
        let mut s = String::from("| parameter | type | default | meaning |\n|---|---|---|---|\n");
        for p in self.params {
            let default = match p.default {
                ParamDefault::Value(c) => c.text(),
                ParamDefault::Computed(t) | ParamDefault::Absent(t) => t.to_string(),
            };
            let mut meaning = p.description.to_string();
            if !p.constraints.is_empty() {
                meaning.push_str(&format!("; {}", p.constraints));
            }
            if p.read_only {
                meaning.push_str(" (read-only)");
            }
            s.push_str(&format!(
                "| `{}` | {} | {} | {} |\n",
                p.name,
                p.kind.name(),
                default,
                meaning.replace('|', "\\|")
            ));
        }
        s
    }
}

use Const as C;
use ParamDefault::{Absent, Computed, Value};
use ParamKind as K;

const fn spec(
    name: &'static str,
    kind: ParamKind,
    default: ParamDefault,
    read_only: bool,
    description: &'static str,
    constraints: &'static str,
) -> ParamSpec {
    ParamSpec {
        name,
        kind,
        default,
        read_only,
        description,
        constraints,
    }
}

const THETA: &str = "8 doubles, one per model parameter: j_a_kg_m2, h_kg_m, mu_kg, m_lift_kg, m_rad_kg, \
                     bias_theta1_n_m, bias_d2_n, bias_d3_n";
const GAINS3: &str = "3 doubles, finite, >= 0";
const POS3: &str = "3 doubles, finite, > 0";

/// `rpp_controller`'s parameters.
pub static CONTROLLER: Schema = Schema {
    node: "rpp_controller",
    params: &[
        spec("rate_hz", K::Double, Value(C::Double(1000.0)), true, "control loop rate (Hz)", "finite, > 0, <= 20000"),
        spec("state_timeout", K::Double, Value(C::Double(0.2)), false,
            "s without a fresh joint state before the controller stops commanding; it resumes by holding the current position",
            "finite, > 0"),
        spec("use_sim_time", K::Bool, Value(C::Bool(false)), true,
            "one step per new joint state, on plant time (lockstep with the sim) instead of the timer", ""),
        spec("model", K::String, Value(C::Str("physical")), true,
            "the controller's model of the arm: `physical`, `paper` or a model file (as `rpp_model` reads)", ""),
        spec("joint_names", K::StringArray, Absent("the model's (`theta1`, `d2`, `d3`)"), true,
            "the names matched in `joint_states` and sent in `joint_commands` (model order)",
            "3 distinct non-empty names"),
        spec("saturate", K::Bool, Value(C::Bool(true)), false,
            "clamp the effort to the model's actuator limits and report it", ""),
        spec("gains_file", K::String, Value(C::Str("")), false,
            "a gain file (ROS 2 parameter YAML of any mode, as `rpp_tune` writes) to load now; SIGHUP reloads it",
            "empty = none"),
        spec("realtime.priority", K::Integer, Value(C::Integer(50)), true,
            "SCHED_FIFO priority of the loop thread (the publisher thread runs one below); as `ros2_control_node`, 50 is tried and, when not permitted, the node runs on with one warning; wall clock only: with `use_sim_time` the I/O thread steps the loop per state and publishes (lockstep), and `realtime.*` do not apply",
            "0 (the default scheduler) or 1..=99"),
        spec("realtime.cpu", K::Integer, Value(C::Integer(-1)), true, "CPU to pin the loop thread to", "-1 = none"),
        spec("realtime.mlockall", K::Bool, Value(C::Bool(false)), true,
            "lock the process' memory (a warning when not permitted)", ""),
        spec("realtime.spin", K::Double, Value(C::Double(-1.0)), true,
            "busy-wait this long before each deadline instead of sleeping through it (s): the loop wakes early and spins to the deadline, trading up to spin/T of a core for less wake-up lateness (wall clock, and only while the loop runs SCHED_FIFO; see README Speed)",
            "-1 = automatic: min(20 µs, T/20), 0 = off, else [0, T/2)"),
        spec("diagnostics_period", K::Double, Value(C::Double(1.0)), false, "period of the `/diagnostics` status (s)", "finite, > 0"),
        spec("state_publish_every", K::Integer, Value(C::Integer(1)), false,
            "publish `controller_state`, `fuzzy_state` and `adaptive_state` every N commands", "1..=10000"),
        spec("phase_lock.enabled", K::Bool, Value(C::Bool(true)), true,
            "lock the loop's phase so each cycle comes `phase_lock.offset` after a joint state arrives (wall clock; moves a deadline by <= T/500 per cycle)", ""),
        spec("phase_lock.offset", K::Double, Value(C::Double(-1.0)), true,
            "wanted delay from a state's arrival to the cycle that uses it (s)",
            "-1 = automatic: min(70 µs, T/4), else [0, T/2)"),
        spec("state_grace", K::Double, Value(C::Double(-1.0)), true,
            "take the state as it arrives: how long a cycle whose joint state has not come by its deadline waits for it, parked and woken as it arrives (s; wall clock; the deadlines do not move; see README Speed)",
            "0 = off, -1 = automatic: min(250 µs, T/4), else [0, T/2)"),
        spec("lifecycle.autostart", K::Bool, Value(C::Bool(true)), true,
            "configure and activate at start (a managed node driven by `ros2 lifecycle set` or a lifecycle manager: false = wait unconfigured)", ""),
        spec("publish_tf", K::Bool, Value(C::Bool(false)), true,
            "publish `/tf` (the URDF's link transforms of each answered state, and the reference as frame `tool0_setpoint`, at most every 20 ms) and `robot_description` (transient local)", ""),
        spec("command_interface", K::String, Value(C::Str("joint_state")), true,
            "message type on `joint_commands`: `joint_state` (`sensor_msgs/JointState`, name + effort) or `float64_multi_array` (`std_msgs/Float64MultiArray` in the order of `joints`, as ros2_control's `JointGroupEffortController` reads on `<controller>/commands`: remap `joint_commands` there)",
            "joint_state or float64_multi_array"),
        spec("joints", K::StringArray, Value(C::NoStrings), true,
            "order of a `float64_multi_array` command's entries (ros2_control's `joints` list); empty = `joint_names`' order",
            "empty or each of joint_names once"),
        spec("mode", K::String, Computed("`fuzzy_pd`"), false,
            "control law: `pd`, `fuzzy_pd`, `fuzzy_pid` (fuzzy PD + integral), `robust` (fuzzy PD + boundary-layer robust term), `adaptive` (Slotine-Li, estimates on `rpp_controller/adaptive_state`), `fuzzy_direct` (fuzzy PD + gravity, no inverse dynamics)",
            "switching at run time is bumpless into fuzzy_pid, robust, adaptive and fuzzy_direct"),
        spec("pd.kp", K::DoubleArray, Computed("tuned"), false, "pd: K_P per joint (1/s²)", GAINS3),
        spec("pd.kd", K::DoubleArray, Computed("tuned"), false, "pd: K_D per joint (1/s)", GAINS3),
        spec("fuzzy_pd.kp_base", K::DoubleArray, Computed("tuned"), false,
            "fuzzy_pd, fuzzy_pid, robust: K_P base per joint (1/s²)", GAINS3),
        spec("fuzzy_pd.kp_reg", K::DoubleArray, Computed("tuned"), false,
            "fuzzy_pd, fuzzy_pid, robust: K_P regulation part (× ΔW1) (1/s²)", GAINS3),
        spec("fuzzy_pd.kd_base", K::DoubleArray, Computed("tuned"), false,
            "fuzzy_pd, fuzzy_pid, robust: K_D base per joint (1/s)", GAINS3),
        spec("fuzzy_pd.kd_reg", K::DoubleArray, Computed("tuned"), false,
            "fuzzy_pd, fuzzy_pid, robust: K_D regulation part (× ΔW2) (1/s)", GAINS3),
        spec("fuzzy_pid.ki", K::DoubleArray, Value(C::Doubles(&[1000.0, 1000.0, 1000.0])), false,
            "fuzzy_pid: K_I per joint (1/s³), a = q̈_d − K_P e − K_D ė − K_I ∫e",
            "3 doubles, finite, >= 0 (stable for K_I < K_D K_P)"),
        spec("fuzzy_pid.integral_limit", K::DoubleArray, Value(C::Doubles(&[0.005, 0.02, 0.01])), false,
            "fuzzy_pid: limit on |∫e| per joint (rad·s, m·s)", GAINS3),
        spec("robust.lambda", K::DoubleArray, Value(C::Doubles(&[20.0, 20.0, 20.0])), false,
            "robust: Λ of σ = ė + Λe (1/s)", POS3),
        spec("robust.boundary_layer", K::DoubleArray, Value(C::Doubles(&[0.02, 0.02, 0.02])), false,
            "robust: boundary-layer half-width φ on σ (rad/s, m/s)", POS3),
        spec("robust.margin", K::DoubleArray, Value(C::Doubles(&[0.5, 0.5, 0.5])), false,
            "robust: reaching margin η beyond the bounds (rad/s², m/s²)", GAINS3),
        spec("robust.theta_min", K::DoubleArray, Computed("model θ −30 %, bias −(10, 30, 20)"), false,
            "robust: lower bounds on the true model parameters θ (must contain the model's θ; follows the start-up model unless given)", THETA),
        spec("robust.theta_max", K::DoubleArray, Computed("model θ +30 %, +6 kg, bias +(10, 30, 20)"), false,
            "robust: upper bounds on the true model parameters θ (must contain the model's θ; follows the start-up model unless given)", THETA),
        spec("adaptive.lambda", K::DoubleArray, Value(C::Doubles(&[15.0, 15.0, 15.0])), false,
            "adaptive: Λ of s = ė + Λe (1/s)", POS3),
        spec("adaptive.kd", K::DoubleArray, Value(C::Doubles(&[60.0, 250.0, 150.0])), false,
            "adaptive: K_D on s (N·m·s/rad, N·s/m, N·s/m)", POS3),
        spec("adaptive.gamma", K::DoubleArray, Value(C::Doubles(&[0.5, 0.5, 5.0, 5.0, 5.0, 100.0, 500.0, 500.0])), false,
            "adaptive: adaptation gains Γ (diagonal; 0 freezes an estimate); the estimates start at the model's θ", THETA),
        spec("adaptive.theta_min", K::DoubleArray, Computed("model θ −50 %, bias −(20, 50, 30)"), false,
            "adaptive: lower bounds of the projection box on the estimates (must contain the model's θ; follows the start-up model unless given)", THETA),
        spec("adaptive.theta_max", K::DoubleArray, Computed("model θ +50 %, +10 kg, bias +(20, 50, 30)"), false,
            "adaptive: upper bounds of the projection box on the estimates (must contain the model's θ; follows the start-up model unless given)", THETA),
        spec("fuzzy_direct.kp_base", K::DoubleArray, Value(C::Doubles(&[150.0, 1000.0, 500.0])), false,
            "fuzzy_direct: K_P base per joint (N·m/rad, N/m, N/m)", GAINS3),
        spec("fuzzy_direct.kp_reg", K::DoubleArray, Value(C::Doubles(&[150.0, 1000.0, 500.0])), false,
            "fuzzy_direct: K_P regulation part (× ΔW1)", GAINS3),
        spec("fuzzy_direct.kd_base", K::DoubleArray, Value(C::Doubles(&[30.0, 150.0, 80.0])), false,
            "fuzzy_direct: K_D base per joint (N·m·s/rad, N·s/m, N·s/m)", GAINS3),
        spec("fuzzy_direct.kd_reg", K::DoubleArray, Value(C::Doubles(&[5.0, 10.0, 10.0])), false,
            "fuzzy_direct: K_D regulation part (× ΔW2)", GAINS3),
        spec("fuzzy.error_scale", K::DoubleArray, Computed("Table 4's steps [20°, 0.4, 0.5]"), false,
            "fuzzy scheduler: error normalisation E per joint (rad, m, m)", POS3),
        spec("fuzzy.rate_scale", K::DoubleArray, Computed("Table 4's steps [20°, 0.4, 0.5]"), false,
            "fuzzy scheduler: error-rate normalisation per joint (rad/s, m/s, m/s)", POS3),
        spec("fuzzy.dw2_input", K::String, Computed("`error`"), false, "fuzzy scheduler: input of ΔW2", "error or error_rate"),
        spec("fuzzy.width", K::Double, Computed("1.0"), false,
            "fuzzy scheduler: breakpoint of the sets on the normalised axis", "finite, > 0"),
        spec("fuzzy.outer", K::Double, Computed("1.0"), false, "fuzzy scheduler: rule output of NL and PL", "finite"),
        spec("fuzzy.centre", K::Double, Computed("0.5"), false, "fuzzy scheduler: rule output of Z", "finite"),
    ],
};

/// `rpp_sim`'s parameters (all read-only: the plant is built at start-up).
pub static SIM: Schema = Schema {
    node: "rpp_sim",
    params: &[
        spec("rate_hz", K::Double, Value(C::Double(1000.0)), true, "plant integration and publishing rate (Hz)", "finite, > 0"),
        spec("substeps", K::Integer, Value(C::Integer(1)), true, "RK4 substeps per period", "1..=1000"),
        spec("model", K::String, Value(C::Str("physical")), true,
            "the plant's model: `physical`, `paper` or a model file (as `rpp_model` reads)", ""),
        spec("joint_names", K::StringArray, Absent("the model's (`theta1`, `d2`, `d3`)"), true,
            "the three joint names (model order)", "3 distinct non-empty names"),
        spec("initial_position", K::DoubleArray, Value(C::Doubles(&[0.5235987755982988, 0.1, 0.5])), true,
            "initial joint positions (rad, m, m): Table 4's start [30°, 0.1, 0.5]", "3 doubles within the joint limits"),
        spec("command_timeout", K::Double, Value(C::Double(0.25)), true,
            "s without a command before `timeout_action`", "finite, > 0"),
        spec("timeout_action", K::String, Value(C::Str("brake")), true,
            "what the plant feels without commands: `brake` (τ = G − D·`brake_rate`·q̇) or `zero_effort`", "brake or zero_effort"),
        spec("brake_rate", K::Double, Value(C::Double(30.0)), true, "viscous brake rate of `timeout_action` brake (1/s)", "finite, > 0"),
        spec("end_stops", K::Bool, Value(C::Bool(true)), true, "the joint limits are inelastic end stops", ""),
        spec("noise.position_std", K::DoubleArray, Value(C::Doubles(&[0.0, 0.0, 0.0])), true,
            "measurement noise std per joint (rad, m, m)", GAINS3),
        spec("noise.velocity_std", K::DoubleArray, Value(C::Doubles(&[0.0, 0.0, 0.0])), true,
            "measurement noise std per joint (rad/s, m/s, m/s)", GAINS3),
        spec("noise.seed", K::Integer, Value(C::Integer(0)), true, "seed of the measurement noise", ">= 0"),
        spec("payload_kg", K::Double, Value(C::Double(0.0)), true,
            "point payload at the tool the controller does not know (kg): model mismatch", "finite, >= 0"),
        spec("use_sim_time", K::Bool, Value(C::Bool(false)), true, "stamp with plant time and publish `/clock`", ""),
        spec("lockstep", K::Bool, Value(C::Bool(true)), true,
            "with `use_sim_time`: advance only when the command for the last state arrived", ""),
        spec("diagnostics_period", K::Double, Value(C::Double(1.0)), true, "period of the `/diagnostics` status (s)", "finite, > 0"),
        spec("disturbance.effort", K::DoubleArray, Value(C::Doubles(&[0.0, 0.0, 0.0])), true,
            "constant generalized force added to the actuators' effort (after their limits) (N·m, N, N)", "3 doubles, finite"),
        spec("disturbance.start", K::Double, Value(C::Double(0.0)), true,
            "plant time from which `disturbance.effort` acts (s)", "finite, >= 0"),
        spec("lifecycle.autostart", K::Bool, Value(C::Bool(true)), true,
            "configure and activate at start (a managed node driven by `ros2 lifecycle set` or a lifecycle manager: false = wait unconfigured)", ""),
        spec("publish_tf", K::Bool, Value(C::Bool(true)), true,
            "publish `/tf` (the URDF's link transforms of the published state, at most every 20 ms) and `robot_description` (transient local)", ""),
        spec("command_interface", K::String, Value(C::Str("joint_state")), true,
            "message type read on `joint_commands`: `joint_state` (`sensor_msgs/JointState`, efforts matched by name) or `float64_multi_array` (`std_msgs/Float64MultiArray` in the order of `joints`, as ros2_control's `JointGroupEffortController` takes on `<controller>/commands`: remap `joint_commands` there)",
            "joint_state or float64_multi_array (not with lockstep in simulated time: no stamp)"),
        spec("joints", K::StringArray, Value(C::NoStrings), true,
            "order of a `float64_multi_array` command's entries (ros2_control's `joints` list); empty = `joint_names`' order",
            "empty or each of joint_names once"),
    ],
};
