//! Parameters of the nodes: defaults, `--params-file` files (node-name keys, `/**`,
//! `/*`), `-p` overrides, all as one flat [`ParamMap`]; typed views with validation that
//! names the parameter; conversion to and from ros2-client's `ParameterValue`.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use ros2_client::parameters::ParameterValue;

use crate::control::regressor::{theta_of, ThetaBounds};
use crate::control::{ControllerConfig, Gains, MODE_NAMES};
use crate::gains::{parse_params_for_node, GainFileError, GainSet, ParamMap, ParamValue};
use crate::model::ModelParams;
use crate::ros::args::{ParamArg, RosArgs};
use crate::ros::param_schema;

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

/// A duration within a period (s): `-1` picks `automatic`, anything else must be in
/// [0, T/2) for T = 1 / `rate_hz`.
fn sub_period(map: &ParamMap, name: &str, automatic: f64, rate_hz: f64) -> Result<f64, NodeParamError> {
    let v = get_f64(map, name)?;
    if v == -1.0 {
        Ok(automatic)
    } else if v.is_finite() && v >= 0.0 && v < 0.5 / rate_hz {
        Ok(v)
    } else {
        Err(invalid(
            name,
            format!(
                "{v} s must be -1 (automatic) or in [0, half the period = {} s)",
                0.5 / rate_hz
            ),
        ))
    }
}

fn invalid(param: &str, problem: impl Into<String>) -> NodeParamError {
    NodeParamError::Invalid {
        param: param.to_string(),
        problem: problem.into(),
    }
}

/// `-p` value → parameter value.
pub fn from_arg(a: &ParamArg) -> ParamValue {
    match a {
        ParamArg::Bool(b) => ParamValue::Bool(*b),
        ParamArg::Integer(i) => ParamValue::Integer(*i),
        ParamArg::Double(d) => ParamValue::Double(*d),
        ParamArg::String(s) => ParamValue::String(s.clone()),
        ParamArg::BoolArray(v) => ParamValue::BoolArray(v.clone()),
        ParamArg::IntegerArray(v) => ParamValue::IntegerArray(v.clone()),
        ParamArg::DoubleArray(v) => ParamValue::DoubleArray(v.clone()),
        ParamArg::StringArray(v) => ParamValue::StringArray(v.clone()),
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
/// parameters applied *under* explicit `-p` overrides.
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
    let overrides: ParamMap = args.params.iter().map(|(k, v)| (k.clone(), from_arg(v))).collect();
    for k in overrides.keys() {
        sources.insert(k.clone(), format!("-p {k}:=…"));
    }
    merge(&mut map, overrides.clone());
    if let Some(ParamValue::String(g)) = map.get("gains_file").cloned() {
        if !g.is_empty() {
            let before = map.clone();
            apply_gains_file(&mut map, Path::new(&g), fqn)?;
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

fn get_f64(map: &ParamMap, name: &str) -> Result<f64, NodeParamError> {
    match map.get(name) {
        Some(ParamValue::Double(d)) => Ok(*d),
        Some(ParamValue::Integer(i)) => Ok(*i as f64),
        Some(o) => Err(invalid(name, format!("must be a double, got {}", o.type_name()))),
        None => Err(invalid(name, "missing")),
    }
}

fn get_bool(map: &ParamMap, name: &str) -> Result<bool, NodeParamError> {
    match map.get(name) {
        Some(ParamValue::Bool(b)) => Ok(*b),
        Some(o) => Err(invalid(name, format!("must be a bool, got {}", o.type_name()))),
        None => Err(invalid(name, "missing")),
    }
}

fn get_i64(map: &ParamMap, name: &str) -> Result<i64, NodeParamError> {
    match map.get(name) {
        Some(ParamValue::Integer(i)) => Ok(*i),
        Some(o) => Err(invalid(name, format!("must be an integer, got {}", o.type_name()))),
        None => Err(invalid(name, "missing")),
    }
}

fn get_str(map: &ParamMap, name: &str) -> Result<String, NodeParamError> {
    match map.get(name) {
        Some(ParamValue::String(s)) => Ok(s.clone()),
        Some(o) => Err(invalid(name, format!("must be a string, got {}", o.type_name()))),
        None => Err(invalid(name, "missing")),
    }
}

fn get_vec3(map: &ParamMap, name: &str) -> Result<Vector3<f64>, NodeParamError> {
    let v: Vec<f64> = match map.get(name) {
        Some(ParamValue::DoubleArray(v)) => v.clone(),
        Some(ParamValue::IntegerArray(v)) => v.iter().map(|x| *x as f64).collect(),
        Some(o) => return Err(invalid(name, format!("must be a double array, got {}", o.type_name()))),
        None => return Err(invalid(name, "missing")),
    };
    if v.len() != 3 {
        return Err(invalid(
            name,
            format!("needs 3 values (one per joint), got {}", v.len()),
        ));
    }
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(invalid(name, format!("element {i} = {x} is not finite")));
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

fn positive(name: &str, v: f64) -> Result<f64, NodeParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(name, format!("{v} must be finite and > 0")))
    }
}

fn joint_names(map: &ParamMap, model: &ModelParams) -> Result<[String; 3], NodeParamError> {
    match map.get("joint_names") {
        None => Ok(model.joint_names()),
        Some(ParamValue::StringArray(v)) => {
            if v.len() != 3 {
                return Err(invalid("joint_names", format!("needs 3 names, got {}", v.len())));
            }
            if v.iter().any(|s| s.trim().is_empty()) {
                return Err(invalid("joint_names", "names must not be empty"));
            }
            if v[0] == v[1] || v[1] == v[2] || v[0] == v[2] {
                return Err(invalid("joint_names", "names must be distinct"));
            }
            Ok([v[0].clone(), v[1].clone(), v[2].clone()])
        }
        Some(o) => Err(invalid(
            "joint_names",
            format!("must be a string array, got {}", o.type_name()),
        )),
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

fn command_interface(map: &ParamMap) -> Result<CommandInterface, NodeParamError> {
    match get_str(map, "command_interface")?.as_str() {
        "joint_state" => Ok(CommandInterface::JointState),
        "float64_multi_array" => Ok(CommandInterface::Float64MultiArray),
        other => Err(invalid(
            "command_interface",
            format!(
                "unknown interface `{other}` (one of {})",
                CommandInterface::NAMES.join(", ")
            ),
        )),
    }
}

/// `joints`: the order of the entries of a `float64_multi_array` command, as indices into
/// `joint_names` (`order[k]` = the joint of entry k). Empty (the default) = `joint_names`'
/// order; otherwise each of `joint_names` exactly once (ros2_control's `joints` list).
fn command_order(map: &ParamMap, joint_names: &[String; 3]) -> Result<[usize; 3], NodeParamError> {
    let names = match map.get("joints") {
        None => return Ok([0, 1, 2]),
        Some(ParamValue::StringArray(v)) if v.is_empty() => return Ok([0, 1, 2]),
        Some(ParamValue::StringArray(v)) => v,
        Some(o) => {
            return Err(invalid(
                "joints",
                format!("must be a string array, got {}", o.type_name()),
            ))
        }
    };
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

fn load_model(map: &ParamMap) -> Result<(String, ModelParams), NodeParamError> {
    let spec = get_str(map, "model")?;
    let m = ModelParams::load(&spec).map_err(|e| NodeParamError::Model {
        param: "model".into(),
        model: spec.clone(),
        problem: e.to_string(),
    })?;
    Ok((spec, m))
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
    pub realtime_mlockall: bool,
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
}

/// Defaults of the controller: the schema's ([`param_schema::CONTROLLER`]), with the gains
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
    param_schema::CONTROLLER.defaults(&computed)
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
/// [`controller_defaults`] has them around `physical`). Returns the names set. A model that
/// does not load is left for validation to report.
pub fn complete_controller_params(map: &mut ParamMap, sources: &ParamSources) -> Vec<String> {
    let Ok((_, model)) = load_model(map) else {
        return Vec::new();
    };
    let mut filled = Vec::new();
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

/// `rate_hz` (Hz): finite, > 0 and at most the supported 20 kHz.
fn controller_rate_hz(map: &ParamMap) -> Result<f64, NodeParamError> {
    let rate_hz = positive("rate_hz", get_f64(map, "rate_hz")?)?;
    if rate_hz > 20_000.0 {
        return Err(invalid(
            "rate_hz",
            format!("{rate_hz} Hz is above the supported 20 kHz"),
        ));
    }
    Ok(rate_hz)
}

/// A string `mode` names one of [`MODE_NAMES`] (any other value is left to [`mode_gains`]).
fn check_mode_name(map: &ParamMap) -> Result<(), NodeParamError> {
    match map.get("mode") {
        Some(ParamValue::String(m)) if !MODE_NAMES.contains(&m.as_str()) => Err(invalid(
            "mode",
            format!("unknown mode `{m}` (one of {})", MODE_NAMES.join(", ")),
        )),
        _ => Ok(()),
    }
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
    check_mode_name(map)?;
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

/// `realtime.priority`: 0 (the default scheduler) or a SCHED_FIFO priority in 1..=99.
fn realtime_priority(map: &ParamMap) -> Result<i32, NodeParamError> {
    let priority = get_i64(map, "realtime.priority")?;
    if !(0..=99).contains(&priority) {
        return Err(invalid("realtime.priority", "must be 0 (off) or 1..=99"));
    }
    Ok(priority as i32)
}

/// `state_publish_every`: publish the state topics every N commands, N in 1..=10000.
fn state_publish_every(map: &ParamMap) -> Result<u32, NodeParamError> {
    let every = get_i64(map, "state_publish_every")?;
    if !(1..=10_000).contains(&every) {
        return Err(invalid("state_publish_every", "must be in 1..=10000"));
    }
    Ok(every as u32)
}

impl ControllerParams {
    /// Typed, validated view of the controller's parameters.
    pub fn from_map(map: &ParamMap) -> Result<Self, NodeParamError> {
        let rate_hz = controller_rate_hz(map)?;
        let state_timeout_s = positive("state_timeout", get_f64(map, "state_timeout")?)?;
        let (model_spec, model) = load_model(map)?;
        let joint_names = joint_names(map, &model)?;
        let saturate = get_bool(map, "saturate")?;
        let controller = controller_config(map, &model, saturate)?;
        let realtime_priority = realtime_priority(map)?;
        let diagnostics_period_s = positive("diagnostics_period", get_f64(map, "diagnostics_period")?)?;
        let state_publish_every = state_publish_every(map)?;
        // -1 = automatic: 70 µs, at most a quarter period (25 µs at 10 kHz); a state later
        // than that is waited for by `state_grace`
        let phase_lock_offset_s = sub_period(map, "phase_lock.offset", 7e-5_f64.min(0.25 / rate_hz), rate_hz)?;
        let state_grace_s = sub_period(map, "state_grace", 2.5e-4_f64.min(0.25 / rate_hz), rate_hz)?;
        // 20 µs, at most a twentieth of the period (10 µs at 5 kHz): at most 5 % of a core
        let realtime_spin_s = sub_period(map, "realtime.spin", 2e-5_f64.min(0.05 / rate_hz), rate_hz)?;
        let command_interface = command_interface(map)?;
        let command_order = command_order(map, &joint_names)?;
        Ok(Self {
            rate_hz,
            state_timeout_s,
            use_sim_time: get_bool(map, "use_sim_time")?,
            model_spec,
            model,
            joint_names,
            command_interface,
            command_order,
            saturate,
            controller,
            realtime_priority,
            realtime_cpu: get_i64(map, "realtime.cpu")?.clamp(-1, 4096) as i32,
            realtime_mlockall: get_bool(map, "realtime.mlockall")?,
            realtime_spin_s,
            state_grace_s,
            diagnostics_period_s,
            state_publish_every,
            phase_lock: get_bool(map, "phase_lock.enabled")?,
            phase_lock_offset_s,
            publish_tf: get_bool(map, "publish_tf")?,
            autostart: get_bool(map, "lifecycle.autostart")?,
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
    pub use_sim_time: bool,
    pub lockstep: bool,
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

/// Defaults of the sim: the schema's ([`param_schema::SIM`]; Table 4's initial position).
pub fn sim_defaults() -> ParamMap {
    param_schema::SIM.defaults(&ParamMap::new())
}

/// `substeps`: integration steps per sim cycle, in 1..=1000.
fn sim_substeps(map: &ParamMap) -> Result<u32, NodeParamError> {
    let substeps = get_i64(map, "substeps")?;
    if !(1..=1000).contains(&substeps) {
        return Err(invalid("substeps", "must be in 1..=1000"));
    }
    Ok(substeps as u32)
}

/// `initial_position` (m or rad per joint): inside `model`'s joint limits.
fn initial_position(map: &ParamMap, model: &ModelParams) -> Result<Vector3<f64>, NodeParamError> {
    let initial_position = get_vec3(map, "initial_position")?;
    if !model.limits().contains_position(&initial_position) {
        return Err(invalid(
            "initial_position",
            format!("{initial_position:?} is outside the joint limits"),
        ));
    }
    Ok(initial_position)
}

/// `timeout_action`: `brake` or `zero_effort`.
fn timeout_action(map: &ParamMap) -> Result<TimeoutAction, NodeParamError> {
    match get_str(map, "timeout_action")?.as_str() {
        "brake" => Ok(TimeoutAction::Brake),
        "zero_effort" => Ok(TimeoutAction::ZeroEffort),
        other => Err(invalid(
            "timeout_action",
            format!("`{other}`: must be `brake` or `zero_effort`"),
        )),
    }
}

/// `name`: three standard deviations (one per joint), each >= 0.
fn std_devs(map: &ParamMap, name: &str) -> Result<Vector3<f64>, NodeParamError> {
    let v = get_vec3(map, name)?;
    if v.iter().any(|x| *x < 0.0) {
        return Err(invalid(name, "standard deviations must be >= 0"));
    }
    Ok(v)
}

/// `payload_kg` (kg): finite and >= 0.
fn payload_kg(map: &ParamMap) -> Result<f64, NodeParamError> {
    let payload_kg = get_f64(map, "payload_kg")?;
    if !(payload_kg.is_finite() && payload_kg >= 0.0) {
        return Err(invalid("payload_kg", "must be finite and >= 0"));
    }
    Ok(payload_kg)
}

/// `noise.seed`: >= 0.
fn noise_seed(map: &ParamMap) -> Result<u64, NodeParamError> {
    let seed = get_i64(map, "noise.seed")?;
    if seed < 0 {
        return Err(invalid("noise.seed", "must be >= 0"));
    }
    Ok(seed as u64)
}

/// `disturbance.start` (s of plant time): finite and >= 0.
fn disturbance_start_s(map: &ParamMap) -> Result<f64, NodeParamError> {
    let disturbance_start_s = get_f64(map, "disturbance.start")?;
    if !(disturbance_start_s.is_finite() && disturbance_start_s >= 0.0) {
        return Err(invalid(
            "disturbance.start",
            format!("{disturbance_start_s} s must be finite and >= 0"),
        ));
    }
    Ok(disturbance_start_s)
}

/// Lockstep (`use_sim_time` with `lockstep`) needs stamped commands, which
/// `float64_multi_array` does not carry.
fn check_lockstep_commands(
    command_interface: CommandInterface,
    use_sim_time: bool,
    lockstep: bool,
) -> Result<(), NodeParamError> {
    if command_interface == CommandInterface::Float64MultiArray && use_sim_time && lockstep {
        return Err(invalid(
            "command_interface",
            "float64_multi_array commands carry no stamp, so lockstep (use_sim_time with lockstep) \
             cannot tell which state they answer: use joint_state, or lockstep:=false",
        ));
    }
    Ok(())
}

impl SimParams {
    /// Typed, validated view of the sim's parameters.
    pub fn from_map(map: &ParamMap) -> Result<Self, NodeParamError> {
        let rate_hz = positive("rate_hz", get_f64(map, "rate_hz")?)?;
        let substeps = sim_substeps(map)?;
        let (model_spec, model) = load_model(map)?;
        let joint_names = joint_names(map, &model)?;
        let initial_position = initial_position(map, &model)?;
        let timeout_action = timeout_action(map)?;
        let payload_kg = payload_kg(map)?;
        let noise_seed = noise_seed(map)?;
        let disturbance_effort = get_vec3(map, "disturbance.effort")?;
        let disturbance_start_s = disturbance_start_s(map)?;
        let command_interface = command_interface(map)?;
        let command_order = command_order(map, &joint_names)?;
        let use_sim_time = get_bool(map, "use_sim_time")?;
        let lockstep = get_bool(map, "lockstep")?;
        check_lockstep_commands(command_interface, use_sim_time, lockstep)?;
        Ok(Self {
            rate_hz,
            substeps,
            model_spec,
            model,
            joint_names,
            command_interface,
            command_order,
            initial_position,
            command_timeout_s: positive("command_timeout", get_f64(map, "command_timeout")?)?,
            timeout_action,
            brake_rate: positive("brake_rate", get_f64(map, "brake_rate")?)?,
            end_stops: get_bool(map, "end_stops")?,
            noise_position_std: std_devs(map, "noise.position_std")?,
            noise_velocity_std: std_devs(map, "noise.velocity_std")?,
            noise_seed,
            payload_kg,
            use_sim_time,
            lockstep,
            diagnostics_period_s: positive("diagnostics_period", get_f64(map, "diagnostics_period")?)?,
            disturbance_effort,
            disturbance_start_s,
            publish_tf: get_bool(map, "publish_tf")?,
            autostart: get_bool(map, "lifecycle.autostart")?,
        })
    }
}

/// A path relative to the repository (for shipped files), resolved from the executable.
pub fn shipped_path(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// `(description, additional constraints)` of a controller parameter, for
/// `describe_parameters` (`ros2 param describe`): the schema's.
pub fn controller_description(name: &str) -> Option<(&'static str, &'static str)> {
    param_schema::CONTROLLER
        .get(name)
        .map(|p| (p.description, p.constraints))
}

/// `(description, additional constraints)` of an `rpp_sim` parameter (all read-only).
pub fn sim_description(name: &str) -> Option<(&'static str, &'static str)> {
    param_schema::SIM.get(name).map(|p| (p.description, p.constraints))
}
