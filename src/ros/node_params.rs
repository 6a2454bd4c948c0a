//! Parameters of the nodes: defaults, `--params-file` files (node-name keys, `/**`,
//! `/*`), `-p` overrides, all as one flat [`ParamMap`]; typed views with validation that
//! names the parameter; conversion to and from ros2-client's `ParameterValue`.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use ros2_client::parameters::ParameterValue;

use crate::control::regressor::{theta_of, ThetaBounds};
use crate::control::{ControllerConfig, Gains};
use crate::gains::{parse_params_for_node, GainFileError, GainSet};
use crate::model::ModelParams;
use crate::params::generated::{rpp_controller, rpp_sim};
use crate::params::{ParamError, ParamMap, ParamValue, CONTROLLER, SIM};
use crate::ros::args::RosArgs;

/// The gain file the controller loads when none is given (tuned by `rpp_tune`, default preset).
pub const DEFAULT_GAINS_YAML: &str = include_str!("../../launch_scripts/config/tuned_fuzzy_pd.yaml");
/// Its name in messages.
pub const DEFAULT_GAINS_NAME: &str = "launch_scripts/config/tuned_fuzzy_pd.yaml (built in)";

/// Why parameters were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NodeParamError {
    #[error(transparent)]
    File(#[from] GainFileError),
    #[error("parameter `{param}`: {problem}")]
    Invalid { param: String, problem: String },
    #[error("parameter `{param}` (model {model}): {problem}")]
    Model {
        param: String,
        model: String,
        problem: String,
    },
}

impl From<ParamError> for NodeParamError {
    fn from(e: ParamError) -> Self {
        NodeParamError::Invalid {
            param: e.param,
            problem: e.problem,
        }
    }
}

/// A duration within a period (s) the schema has checked (`rpp::sub_period`): `-1` picks
/// `automatic`.
fn sub_period(v: f64, automatic: f64) -> f64 {
    if v == -1.0 {
        automatic
    } else {
        v
    }
}

/// `realtime.io_priority` resolved against the loop's `realtime.priority`: -1 (automatic)
/// gives `priority` − 10 (0 with `priority` ≤ 10); an explicit value must be 0 or below
/// `priority`, so the loop always preempts the node's I/O and DDS threads.
pub fn io_priority(io: i64, priority: i64) -> Result<i32, NodeParamError> {
    if io == -1 {
        return Ok((priority - 10).max(0) as i32);
    }
    if io != 0 && io >= priority {
        return Err(invalid(
            "realtime.io_priority",
            format!(
                "{io} must be below realtime.priority ({priority}) or 0: the loop must preempt the I/O and DDS threads"
            ),
        ));
    }
    Ok(io as i32)
}

/// `realtime.cpu_affinity` as core indices (the schema bounds each to [0, 1023]).
fn cores(v: &[i64]) -> Vec<usize> {
    v.iter().map(|&c| c.clamp(0, 1023) as usize).collect()
}

fn invalid(param: &str, problem: impl Into<String>) -> NodeParamError {
    NodeParamError::Invalid {
        param: param.to_string(),
        problem: problem.into(),
    }
}

/// Project value → ros2-client value.
pub fn to_ros(v: &ParamValue) -> ParameterValue {
    match v {
        ParamValue::Bool(b) => ParameterValue::Boolean(*b),
        ParamValue::Integer(i) => ParameterValue::Integer(*i),
        ParamValue::Double(d) => ParameterValue::Double(*d),
        ParamValue::String(s) => ParameterValue::String(s.clone()),
        ParamValue::BoolArray(v) => ParameterValue::BooleanArray(v.clone()),
        ParamValue::IntegerArray(v) => ParameterValue::IntegerArray(v.clone()),
        ParamValue::DoubleArray(v) => ParameterValue::DoubleArray(v.clone()),
        ParamValue::StringArray(v) => ParameterValue::StringArray(v.clone()),
    }
}

/// ros2-client value → project value (`None` for NotSet and byte arrays).
pub fn from_ros(v: &ParameterValue) -> Option<ParamValue> {
    Some(match v {
        ParameterValue::Boolean(b) => ParamValue::Bool(*b),
        ParameterValue::Integer(i) => ParamValue::Integer(*i),
        ParameterValue::Double(d) => ParamValue::Double(*d),
        ParameterValue::String(s) => ParamValue::String(s.clone()),
        ParameterValue::BooleanArray(v) => ParamValue::BoolArray(v.clone()),
        ParameterValue::IntegerArray(v) => ParamValue::IntegerArray(v.clone()),
        ParameterValue::DoubleArray(v) => ParamValue::DoubleArray(v.clone()),
        ParameterValue::StringArray(v) => ParamValue::StringArray(v.clone()),
        _ => return None,
    })
}

/// Merge `over` into `base` (later sources win).
pub fn merge(base: &mut ParamMap, over: ParamMap) {
    for (k, v) in over {
        base.insert(k, v);
    }
}

/// Where each parameter's value came from (`defaults`, a file path, `-p`).
pub type ParamSources = std::collections::BTreeMap<String, String>;

/// Read a parameters file for node `fqn` into `map`. A file without a section for this
/// node (another node's parameters, as launch files pass one file to several nodes) is
/// ignored, as rcl does.
pub fn merge_file(map: &mut ParamMap, path: &Path, fqn: &str) -> Result<(), NodeParamError> {
    merge_file_tracked(map, &mut ParamSources::new(), path, fqn)
}

fn merge_file_tracked(
    map: &mut ParamMap,
    sources: &mut ParamSources,
    path: &Path,
    fqn: &str,
) -> Result<(), NodeParamError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| GainFileError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    match parse_params_for_node(&text, &file, fqn) {
        Ok(m) => {
            for k in m.keys() {
                sources.insert(k.clone(), file.clone());
            }
            merge(map, m);
            Ok(())
        }
        Err(GainFileError::NoEntry { .. }) => {
            tracing::warn!("{file}: no parameters for node `{fqn}` in this file; ignored");
            Ok(())
        }
        Err(e) => Err(e.into()),
    }
}

/// A parameter error with the source of the offending value named (file or `-p`).
pub fn explain(err: &NodeParamError, sources: &ParamSources) -> String {
    let param = match err {
        NodeParamError::Invalid { param, .. } | NodeParamError::Model { param, .. } => Some(param),
        NodeParamError::File(GainFileError::Param { param, .. }) => Some(param),
        _ => None,
    };
    match param.and_then(|p| sources.get(p)) {
        Some(src) => format!("{src}: {err}"),
        None => err.to_string(),
    }
}

/// Build the parameter map: `defaults`, then the files of `args` in order, then the
/// `-p` overrides. `gains_file` (if present after that) is loaded and its gain
/// parameters applied *under* explicit `-p` overrides; a gain file that does not load is
/// an error, unless `lifecycle.autostart` is false: then the node starts unconfigured
/// without it and its `configure` reports the reason.
pub fn collect(defaults: ParamMap, args: &RosArgs, fqn: &str) -> Result<ParamMap, NodeParamError> {
    collect_with_sources(defaults, args, fqn).map(|(m, _)| m)
}

/// [`collect`], also returning where each value came from.
pub fn collect_with_sources(
    defaults: ParamMap,
    args: &RosArgs,
    fqn: &str,
) -> Result<(ParamMap, ParamSources), NodeParamError> {
    let mut sources: ParamSources = defaults.keys().map(|k| (k.clone(), "defaults".to_string())).collect();
    let mut map = defaults;
    for f in &args.params_files {
        merge_file_tracked(&mut map, &mut sources, f, fqn)?;
    }
    let overrides: ParamMap = args.params.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    for k in overrides.keys() {
        sources.insert(k.clone(), format!("-p {k}:=…"));
    }
    merge(&mut map, overrides.clone());
    if let Some(ParamValue::String(g)) = map.get("gains_file").cloned() {
        if !g.is_empty() {
            let before = map.clone();
            if let Err(e) = apply_gains_file(&mut map, Path::new(&g), fqn) {
                // a managed node waiting unconfigured loads its gain file at `configure`,
                // which fails with this reason until the file (or `gains_file`) is fixed
                if map.get("lifecycle.autostart") != Some(&ParamValue::Bool(false)) {
                    return Err(e);
                }
                tracing::warn!("{fqn}: {e}; lifecycle.autostart is false: starting unconfigured, and configure fails until gains_file loads");
            }
            for (k, v) in &map {
                if before.get(k) != Some(v) {
                    sources.insert(k.clone(), g.clone());
                }
            }
            merge(&mut map, overrides);
        }
    }
    Ok((map, sources))
}

/// Load a gain file and write its gain and scheduler parameters into `map` (validated
/// first: on error `map` is unchanged).
pub fn apply_gains_file(map: &mut ParamMap, path: &Path, fqn: &str) -> Result<(), NodeParamError> {
    let set = GainSet::from_file(path, fqn)?;
    apply_gain_set(map, &set);
    Ok(())
}

/// What setting `gains_file` does to the controller's set before it is validated: the
/// file's gains are written into it (an empty path loads nothing). Other names: nothing.
pub fn expand_gains_file(map: &mut ParamMap, name: &str, value: &ParamValue, fqn: &str) -> Result<(), String> {
    match (name, value) {
        ("gains_file", ParamValue::String(path)) if !path.is_empty() => {
            apply_gains_file(map, Path::new(path), fqn).map_err(|e| e.to_string())
        }
        _ => Ok(()),
    }
}

/// Write a gain set's parameters into `map`.
pub fn apply_gain_set(map: &mut ParamMap, set: &GainSet) {
    let text = set.to_yaml("n", "");
    if let Ok(m) = parse_params_for_node(&text, "gains", "/n") {
        for (k, v) in m {
            if !k.starts_with("provenance.") {
                map.insert(k, v);
            }
        }
    }
}

/// How the controller sends its efforts (`command_interface`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommandInterface {
    /// `sensor_msgs/JointState` with `name` and `effort` (what `rpp_sim` reads).
    JointState,
    /// `std_msgs/Float64MultiArray`, the efforts in the order of `joints`: what
    /// ros2_control's `effort_controllers/JointGroupEffortController` reads on
    /// `<controller>/commands` (remap `joint_commands` there).
    Float64MultiArray,
}

impl CommandInterface {
    /// The parameter values, in the order of the enum.
    pub const NAMES: [&'static str; 2] = ["joint_state", "float64_multi_array"];

    /// The parameter value naming it.
    pub fn name(&self) -> &'static str {
        match self {
            Self::JointState => Self::NAMES[0],
            Self::Float64MultiArray => Self::NAMES[1],
        }
    }
}

impl CommandInterface {
    /// The interface a `command_interface` value the schema has checked (`one_of`) names.
    fn of(name: &str) -> Self {
        match name {
            "float64_multi_array" => Self::Float64MultiArray,
            _ => Self::JointState,
        }
    }
}

/// The joint names: `joint_names` (checked by the schema: 3, distinct, non-empty) or the
/// model's.
fn joint_names(given: &Option<Vec<String>>, model: &ModelParams) -> [String; 3] {
    match given {
        Some(v) if v.len() == 3 => [v[0].clone(), v[1].clone(), v[2].clone()],
        _ => model.joint_names(),
    }
}

fn vec3(v: &[f64]) -> Vector3<f64> {
    Vector3::from_iterator(v.iter().copied().chain(std::iter::repeat(0.0)).take(3))
}

/// `joints`: the order of the entries of a `float64_multi_array` command, as indices into
/// `joint_names` (`order[k]` = the joint of entry k). Empty (the default) = `joint_names`'
/// order; otherwise each of `joint_names` exactly once (ros2_control's `joints` list).
fn command_order(names: &[String], joint_names: &[String; 3]) -> Result<[usize; 3], NodeParamError> {
    if names.is_empty() {
        return Ok([0, 1, 2]);
    }
    if names.len() != 3 {
        return Err(invalid(
            "joints",
            format!(
                "needs the 3 joints {joint_names:?} in some order, got {} names",
                names.len()
            ),
        ));
    }
    let mut order = [0usize; 3];
    for (k, n) in names.iter().enumerate() {
        let Some(i) = joint_names.iter().position(|j| j == n) else {
            return Err(invalid(
                "joints",
                format!("`{n}` is not one of joint_names {joint_names:?}"),
            ));
        };
        if order[..k].contains(&i) {
            return Err(invalid("joints", format!("`{n}` is listed twice")));
        }
        order[k] = i;
    }
    Ok(order)
}

fn load_model(spec: &str) -> Result<ModelParams, NodeParamError> {
    ModelParams::load(spec).map_err(|e| NodeParamError::Model {
        param: "model".into(),
        model: spec.to_string(),
        problem: e.to_string(),
    })
}

/// What the controller node runs with.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerParams {
    pub rate_hz: f64,
    pub state_timeout_s: f64,
    pub use_sim_time: bool,
    pub model_spec: String,
    pub model: ModelParams,
    pub joint_names: [String; 3],
    pub saturate: bool,
    pub controller: ControllerConfig,
    pub realtime_priority: i32,
    pub realtime_cpu: i32,
    /// The cores every thread of the node may run on (empty: as started).
    pub realtime_cpu_affinity: Vec<usize>,
    pub realtime_mlockall: bool,
    /// SCHED_FIFO priority of the I/O and DDS threads (0 = the default scheduler), resolved by
    /// [`io_priority`].
    pub realtime_io_priority: i32,
    /// The publisher thread sends what it writes itself where RustDDS allows it (patch 23).
    pub realtime_direct_send: bool,
    /// Wall clock: RustDDS's event loop validates each joint state and hands it to the loop
    /// (patch 24), no I/O thread wake-up per state.
    pub realtime_take_states_on_event_loop: bool,
    /// Wall clock: the loop thread publishes each command itself after its cycle (the
    /// publisher thread the state topics and `/tf` only).
    pub realtime_publish_on_loop: bool,
    /// Busy-wait this long before each deadline instead of sleeping through it (s; 0 = off).
    pub realtime_spin_s: f64,
    /// How long a wall-clock cycle whose state has not arrived by its deadline waits for it
    /// (s; the parameter's -1 = automatic: min(T/4, 250 µs); 0 = off).
    pub state_grace_s: f64,
    pub diagnostics_period_s: f64,
    pub state_publish_every: u32,
    /// Lock the loop's phase to the joint states' arrival (wall-clock mode only).
    pub phase_lock: bool,
    /// Wanted delay from a state's arrival to the cycle that uses it, s (in [0, T/2));
    /// the parameter's -1 (automatic) gives min(70 µs, T/4).
    pub phase_lock_offset_s: f64,
    /// The message type of the commands on `joint_commands`.
    pub command_interface: CommandInterface,
    /// `joints`: entry k of a `float64_multi_array` command is the effort of joint
    /// `joint_names[command_order[k]]`.
    pub command_order: [usize; 3],
    /// Publish `/tf` (the URDF's link transforms of each state the controller answers and
    /// its reference as frame `tool0_setpoint`, at most every [`SIM_TF_PERIOD_S`]) and
    /// `robot_description` (transient local) of its model.
    pub publish_tf: bool,
    /// Configure and activate at start (`lifecycle.autostart`); false: wait unconfigured.
    pub autostart: bool,
    /// The action's feedback rate (Hz, `action_monitor_rate`).
    pub action_monitor_rate_hz: f64,
    /// The action goals' default tolerances (`constraints.*`).
    pub tolerances: crate::action::tolerance::Tolerances,
}

/// A per-joint parameter (`constraints.<joint>.goal`) of each joint.
fn per_joint(map: &ParamMap, name: &str, joints: &[String; 3]) -> Result<[f64; 3], NodeParamError> {
    let spec = CONTROLLER
        .get(name)
        .ok_or_else(|| invalid(name, "internal error: not declared"))?;
    Ok(spec.read_joint_f64s(map, joints)?)
}

/// Defaults of the controller: the schema's ([`CONTROLLER`]), with the gains
/// of `pd` and `fuzzy_pd` and the scheduler from the built-in tuned gain files and the θ
/// bounds of `robust` and `adaptive` around `physical` ([`complete_controller_params`]
/// moves them to the start-up model). The hand-picked gains of the other modes (the values
/// `tests/core/controller_modes.rs` checks; `fuzzy_pid` and `robust` use the `fuzzy_pd.*` gains)
/// are the schema's constants, so `mode` can be switched to any of them at run time.
pub fn controller_defaults() -> ParamMap {
    let mut computed = ParamMap::new();
    if let Ok(set) = GainSet::from_yaml_str(DEFAULT_GAINS_YAML, DEFAULT_GAINS_NAME, "/rpp_controller") {
        // both modes' gains are always present so `mode` can be switched at run time
        let pd = GainSet::from_yaml_str(
            include_str!("../../launch_scripts/config/tuned_pd.yaml"),
            "tuned_pd",
            "/rpp_controller",
        );
        if let Ok(pd) = pd {
            apply_gain_set(&mut computed, &pd);
        }
        apply_gain_set(&mut computed, &set);
    }
    if let Ok(physical) = ModelParams::load("physical") {
        for (prefix, b) in default_theta_bounds(&physical) {
            computed.insert(
                format!("{prefix}.theta_min"),
                ParamValue::DoubleArray(b.lower.iter().copied().collect()),
            );
            computed.insert(
                format!("{prefix}.theta_max"),
                ParamValue::DoubleArray(b.upper.iter().copied().collect()),
            );
        }
    }
    if let Ok(physical) = ModelParams::load("physical") {
        computed.extend(CONTROLLER.joint_defaults(&physical.joint_names()));
    }
    let mut d = CONTROLLER.defaults(&computed);
    d.extend(
        computed
            .into_iter()
            .filter(|(k, _)| CONTROLLER.get(k).is_some_and(|p| p.per_joint())),
    );
    d
}

/// The default bounds on θ around a model: `robust` ±30 % (masses up to +6 kg of
/// payload, biases ±(10 N·m, 30 N, 20 N)), `adaptive` ±50 % (+10 kg, ±(20 N·m, 50 N, 30 N)).
pub fn default_theta_bounds(model: &ModelParams) -> [(&'static str, ThetaBounds); 2] {
    let d = model.dynamics();
    [
        (
            "robust",
            ThetaBounds::around(&d, 0.3, 6.0, Vector3::new(10.0, 30.0, 20.0)),
        ),
        (
            "adaptive",
            ThetaBounds::around(&d, 0.5, 10.0, Vector3::new(20.0, 50.0, 30.0)),
        ),
    ]
}

/// Recompute the controller's model-dependent defaults that no file, gain file or `-p`
/// gave (`sources` says `defaults`, or they are missing): `robust.theta_min/max` and
/// `adaptive.theta_min/max` around the start-up model ([`default_theta_bounds`];
/// [`controller_defaults`] has them around `physical`), and the per-joint parameters
/// (`constraints.<joint>.*`) of the start-up joint names (the defaults' entries for other
/// names go). Returns the names set. A model that does not load is left for validation to
/// report.
pub fn complete_controller_params(map: &mut ParamMap, sources: &ParamSources) -> Vec<String> {
    let Some(Ok(model)) = map.get("model").map(|m| match m {
        ParamValue::String(spec) => load_model(spec),
        _ => Err(invalid("model", "not a string")),
    }) else {
        return Vec::new();
    };
    let mut filled = Vec::new();
    let joints = match map.get("joint_names") {
        Some(ParamValue::StringArray(v)) => v.clone(),
        _ => model.joint_names().to_vec(),
    };
    let from_defaults = |k: &String| sources.get(k).is_none_or(|s| s == "defaults");
    map.retain(|k, _| {
        let stale = CONTROLLER.get(k).is_some_and(|p| p.per_joint())
            && !joints.iter().any(|j| k.split('.').any(|seg| seg == j))
            && from_defaults(k);
        !stale
    });
    for (k, v) in CONTROLLER.joint_defaults(&joints) {
        if !map.contains_key(&k) {
            map.insert(k.clone(), v);
            filled.push(k);
        }
    }
    for (prefix, b) in default_theta_bounds(&model) {
        for (suffix, t) in [("theta_min", &b.lower), ("theta_max", &b.upper)] {
            let key = format!("{prefix}.{suffix}");
            let from_defaults = sources.get(&key).is_none_or(|s| s == "defaults");
            if from_defaults || !map.contains_key(&key) {
                map.insert(key.clone(), ParamValue::DoubleArray(t.iter().copied().collect()));
                filled.push(key);
            }
        }
    }
    filled
}

/// A parameter named by a core validation message (`adaptive.theta_min[3] (m_lift_kg) = …`
/// → `adaptive.theta_min`).
fn named_in(message: &str) -> String {
    message.split(['[', ' ']).next().unwrap_or("gains").to_string()
}

/// The first key each mode needs (its gains are validated whenever it is present).
const MODE_KEYS: [(&str, &str); 6] = [
    ("pd", "pd.kp"),
    ("fuzzy_pd", "fuzzy_pd.kp_base"),
    ("fuzzy_pid", "fuzzy_pid.ki"),
    ("robust", "robust.lambda"),
    ("adaptive", "adaptive.lambda"),
    ("fuzzy_direct", "fuzzy_direct.kp_base"),
];

/// The gains of `mode` from the parameters, validated against the controller's model
/// (the bounds of `robust` and `adaptive` must contain its θ); errors name the parameter.
fn mode_gains(map: &ParamMap, model: &crate::model::Dynamics) -> Result<crate::gains::GainSet, NodeParamError> {
    let set = GainSet::from_params(map, "gains")?;
    let theta = theta_of(model);
    let check = match &set.gains {
        Gains::Robust(g) => g.robust.bounds.check_contains(&theta, "robust"),
        Gains::Adaptive(g) => g.bounds.check_contains(&theta, "adaptive"),
        _ => Ok(()),
    };
    check.map_err(|p| invalid(&named_in(&p), p))?;
    Ok(set)
}

/// The gains of the inactive modes (all but `active`) present in `map` must be valid too:
/// a later `mode` switch uses them.
fn check_inactive_mode_gains(
    map: &ParamMap,
    active: &str,
    model: &crate::model::Dynamics,
) -> Result<(), NodeParamError> {
    for (mode, key) in MODE_KEYS {
        if mode != active && map.contains_key(key) {
            let mut other = map.clone();
            other.insert("mode".into(), ParamValue::String(mode.into()));
            mode_gains(&other, model)?;
        }
    }
    Ok(())
}

/// The controller's configuration: `model`'s dynamics, the gains of `mode` (those of the
/// other modes present validated too) and, with `saturate`, `model`'s effort limits
/// (N·m, N, N); refused unless a controller can be built from it.
fn controller_config(map: &ParamMap, model: &ModelParams, saturate: bool) -> Result<ControllerConfig, NodeParamError> {
    let dynamics = model.dynamics();
    let set = mode_gains(map, &dynamics)?;
    check_inactive_mode_gains(map, set.gains.mode_name(), &dynamics)?;
    let controller = ControllerConfig {
        model: dynamics,
        gains: set.gains,
        scheduler: set.scheduler,
        effort_limit: saturate.then(|| model.limits().effort_max),
    };
    crate::control::Controller::new(controller).map_err(|e| invalid("gains", e.to_string()))?;
    Ok(controller)
}

impl ControllerParams {
    /// Typed, validated view of the controller's parameters.
    /// Typed, validated view of the controller's parameters: the generated reading
    /// ([`rpp_controller::Params::from_map`]), then what needs the model loaded.
    pub fn from_map(map: &ParamMap) -> Result<Self, NodeParamError> {
        let p = rpp_controller::Params::from_map(map)?;
        let rate_hz = p.rate_hz;
        let model = load_model(&p.model)?;
        let joint_names = joint_names(&p.joint_names, &model);
        let controller = controller_config(map, &model, p.saturate)?;
        let command_order = command_order(&p.joints, &joint_names)?;
        let tolerances = crate::action::tolerance::Tolerances::defaults(
            per_joint(map, "constraints.<joint>.trajectory", &joint_names)?,
            per_joint(map, "constraints.<joint>.goal", &joint_names)?,
            p.constraints_stopped_velocity_tolerance,
            p.constraints_goal_time,
        );
        Ok(Self {
            rate_hz,
            state_timeout_s: p.state_timeout,
            use_sim_time: p.use_sim_time,
            model_spec: p.model,
            model,
            joint_names,
            command_interface: CommandInterface::of(&p.command_interface),
            command_order,
            saturate: p.saturate,
            controller,
            realtime_priority: p.realtime_priority as i32,
            realtime_cpu: p.realtime_cpu as i32,
            realtime_cpu_affinity: cores(&p.realtime_cpu_affinity),
            realtime_mlockall: p.realtime_mlockall,
            realtime_io_priority: io_priority(p.realtime_io_priority, p.realtime_priority)?,
            realtime_direct_send: p.realtime_direct_send,
            realtime_take_states_on_event_loop: p.realtime_take_states_on_event_loop,
            realtime_publish_on_loop: p.realtime_publish_on_loop,
            // 20 µs, at most a twentieth of the period (10 µs at 5 kHz): at most 5 % of a core
            realtime_spin_s: sub_period(p.realtime_spin, 2e-5_f64.min(0.05 / rate_hz)),
            // 250 µs, at most a quarter period
            state_grace_s: sub_period(p.state_grace, 2.5e-4_f64.min(0.25 / rate_hz)),
            diagnostics_period_s: p.diagnostics_period,
            state_publish_every: p.state_publish_every as u32,
            phase_lock: p.phase_lock_enabled,
            // 70 µs, at most a quarter period (25 µs at 10 kHz); a state later than that is
            // waited for by `state_grace`
            phase_lock_offset_s: sub_period(p.phase_lock_offset, 7e-5_f64.min(0.25 / rate_hz)),
            publish_tf: p.publish_tf,
            autostart: p.lifecycle_autostart,
            action_monitor_rate_hz: p.action_monitor_rate,
            tolerances,
        })
    }

    pub fn mode(&self) -> &'static str {
        self.controller.gains.mode_name()
    }
}

/// What to do when commands stop arriving.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimeoutAction {
    /// Viscous brake that also holds against gravity: τ = G(q) − D(q) b q̇.
    Brake,
    /// No force at all.
    ZeroEffort,
}

impl TimeoutAction {
    /// The parameter value naming it.
    pub fn name(&self) -> &'static str {
        match self {
            TimeoutAction::Brake => "brake",
            TimeoutAction::ZeroEffort => "zero_effort",
        }
    }
}

/// What the sim node runs with.
#[derive(Clone, Debug, PartialEq)]
pub struct SimParams {
    pub rate_hz: f64,
    pub substeps: u32,
    pub model_spec: String,
    pub model: ModelParams,
    pub joint_names: [String; 3],
    /// The message type the sim reads on `joint_commands`.
    pub command_interface: CommandInterface,
    /// `joints`: entry k of a `float64_multi_array` command is the effort of joint
    /// `joint_names[command_order[k]]`.
    pub command_order: [usize; 3],
    pub initial_position: Vector3<f64>,
    pub command_timeout_s: f64,
    pub timeout_action: TimeoutAction,
    pub brake_rate: f64,
    pub end_stops: bool,
    pub noise_position_std: Vector3<f64>,
    pub noise_velocity_std: Vector3<f64>,
    pub noise_seed: u64,
    pub payload_kg: f64,
    /// The plant's friction (`friction.*`); when all zero, the model file's (if any).
    pub friction: crate::model::Friction,
    pub use_sim_time: bool,
    pub lockstep: bool,
    /// SCHED_FIFO priority of the plant loop thread (0 = the default scheduler).
    pub realtime_priority: i32,
    /// SCHED_FIFO priority of the I/O and DDS threads, resolved by [`io_priority`].
    pub realtime_io_priority: i32,
    /// The cores every thread of the node may run on (empty: as started).
    pub realtime_cpu_affinity: Vec<usize>,
    /// The plant thread sends `joint_states` itself where RustDDS allows it (patch 23).
    pub realtime_direct_send: bool,
    pub diagnostics_period_s: f64,
    /// Constant generalized force (N·m, N, N) added to the actuators' effort (after their
    /// limits) from plant time `disturbance_start_s` on.
    pub disturbance_effort: Vector3<f64>,
    pub disturbance_start_s: f64,
    /// Publish `/tf` (the URDF's link transforms of each published state, at most every
    /// [`SIM_TF_PERIOD_S`]) and `robot_description` (transient local).
    pub publish_tf: bool,
    /// Configure and activate at start (`lifecycle.autostart`); false: wait unconfigured.
    pub autostart: bool,
}

/// The sim's bound on `/tf`'s period (s) when `publish_tf` is on.
pub const SIM_TF_PERIOD_S: f64 = 0.02;

/// Defaults of the sim: the schema's ([`SIM`]; Table 4's initial position).
pub fn sim_defaults() -> ParamMap {
    SIM.defaults(&ParamMap::new())
}

/// `initial_position` (m or rad per joint): inside `model`'s joint limits.
fn initial_position(v: &[f64], model: &ModelParams) -> Result<Vector3<f64>, NodeParamError> {
    let initial_position = vec3(v);
    if !model.limits().contains_position(&initial_position) {
        return Err(invalid(
            "initial_position",
            format!("{initial_position:?} is outside the joint limits"),
        ));
    }
    Ok(initial_position)
}

/// The plant's friction: the `friction.*` parameters, or the model file's `friction:` block
/// when both coefficient arrays are zero.
fn sim_friction(p: &rpp_sim::Params, model: &ModelParams) -> crate::model::Friction {
    let (v, c) = (vec3(&p.friction_viscous), vec3(&p.friction_coulomb));
    if v == Vector3::zeros() && c == Vector3::zeros() {
        return model.friction.unwrap_or_default();
    }
    crate::model::Friction {
        viscous: v.into(),
        coulomb: c.into(),
        epsilon: vec3(&p.friction_epsilon).into(),
    }
}

impl SimParams {
    /// Typed, validated view of the sim's parameters: the generated reading
    /// ([`rpp_sim::Params::from_map`]), then what needs the model loaded.
    pub fn from_map(map: &ParamMap) -> Result<Self, NodeParamError> {
        let p = rpp_sim::Params::from_map(map)?;
        let model = load_model(&p.model)?;
        let joint_names = joint_names(&p.joint_names, &model);
        let initial_position = initial_position(&p.initial_position, &model)?;
        let command_order = command_order(&p.joints, &joint_names)?;
        let friction = sim_friction(&p, &model);
        Ok(Self {
            rate_hz: p.rate_hz,
            substeps: p.substeps as u32,
            model_spec: p.model,
            model,
            joint_names,
            command_interface: CommandInterface::of(&p.command_interface),
            command_order,
            initial_position,
            command_timeout_s: p.command_timeout,
            timeout_action: if p.timeout_action == "zero_effort" {
                TimeoutAction::ZeroEffort
            } else {
                TimeoutAction::Brake
            },
            brake_rate: p.brake_rate,
            end_stops: p.end_stops,
            noise_position_std: vec3(&p.noise_position_std),
            noise_velocity_std: vec3(&p.noise_velocity_std),
            noise_seed: p.noise_seed as u64,
            payload_kg: p.payload_kg,
            friction,
            use_sim_time: p.use_sim_time,
            lockstep: p.lockstep,
            realtime_priority: p.realtime_priority as i32,
            realtime_io_priority: io_priority(p.realtime_io_priority, p.realtime_priority)?,
            realtime_cpu_affinity: cores(&p.realtime_cpu_affinity),
            realtime_direct_send: p.realtime_direct_send,
            diagnostics_period_s: p.diagnostics_period,
            disturbance_effort: vec3(&p.disturbance_effort),
            disturbance_start_s: p.disturbance_start,
            publish_tf: p.publish_tf,
            autostart: p.lifecycle_autostart,
        })
    }
}

/// A path relative to the repository (for shipped files), resolved from the executable.
pub fn shipped_path(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// `(description, additional constraints)` of a controller parameter, for
/// `describe_parameters` (`ros2 param describe`): the schema's.
pub fn controller_description(name: &str) -> Option<(&'static str, String)> {
    CONTROLLER.get(name).map(|p| (p.description, p.constraints()))
}

/// `(description, additional constraints)` of an `rpp_sim` parameter (all read-only).
pub fn sim_description(name: &str) -> Option<(&'static str, String)> {
    SIM.get(name).map(|p| (p.description, p.constraints()))
}
