//! Gain files: ROS 2 parameter YAML (the format `--params-file` takes), so one file works
//! with `ros2 launch`, with `--params-file` and with the daemon's own loader.
//!
//! ```yaml
//! rpp_controller:            # or /rpp_controller, /ns/rpp_controller, /**, /*
//!   ros__parameters:
//!     mode: fuzzy_pd         # pd | fuzzy_pd | fuzzy_pid | robust | adaptive | fuzzy_direct
//!     pd:       {kp: [50.0, 30.0, 40.0], kd: [14.0, 10.0, 12.0]}
//!     fuzzy_pd: {kp_base: [...], kp_reg: [...], kd_base: [...], kd_reg: [...]}   # also for fuzzy_pid, robust
//!     fuzzy_pid: {ki: [...], integral_limit: [...]}
//!     robust:   {lambda: [...], boundary_layer: [...], margin: [...], theta_min: [8], theta_max: [8]}
//!     adaptive: {lambda: [...], kd: [...], gamma: [8], theta_min: [8], theta_max: [8]}
//!     fuzzy_direct: {kp_base: [...], kp_reg: [...], kd_base: [...], kd_reg: [...]}   # effort units
//!     fuzzy:    {error_scale: [...], rate_scale: [...], dw2_input: error, width: 1.0, outer: 1.0, centre: 0.5}
//!     provenance: {tool: rpp_tune, seed: 42, objective: 0.31, ...}
//! ```
//!
//! Nested maps are ROS's dotted parameter names (`pd.kp`, `fuzzy.error_scale`). Entries
//! of every node key that matches (exact name, `/**`, `/*`) are applied in file order.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

use nalgebra::Vector3;

use crate::control::{
    AdaptiveGains, Dw2Input, FuzzyPdGains, FuzzyPidGains, Gains, PdGains, RobustGains, RobustParams, SchedulerConfig,
    Theta, ThetaBounds, N_THETA,
};

pub use crate::params::{ParamMap, ParamValue};

/// Why a parameter file or parameter was refused; names the file and the parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GainFileError {
    #[error("{file}: cannot read: {message}")]
    Io { file: String, message: String },
    #[error("{file}: not a ROS 2 parameter file: {message}")]
    Format { file: String, message: String },
    #[error("{file}: parameter `{param}`: {problem}")]
    Param {
        file: String,
        param: String,
        problem: String,
    },
    #[error("{file}: not a ROS 2 parameter file for this node: no entry for node `{node}` (nor `/**`)")]
    NoEntry { file: String, node: String },
}

fn fmt_err(file: &str, message: impl Into<String>) -> GainFileError {
    GainFileError::Format {
        file: file.to_string(),
        message: message.into(),
    }
}

fn param_err(file: &str, param: &str, problem: impl Into<String>) -> GainFileError {
    GainFileError::Param {
        file: file.to_string(),
        param: param.to_string(),
        problem: problem.into(),
    }
}

fn yaml_to_param(file: &str, name: &str, v: &serde_yaml::Value) -> Result<ParamValue, GainFileError> {
    use serde_yaml::Value as Y;
    Ok(match v {
        Y::Bool(b) => ParamValue::Bool(*b),
        Y::Number(n) => {
            if let Some(i) = n.as_i64() {
                ParamValue::Integer(i)
            } else {
                ParamValue::Double(n.as_f64().ok_or_else(|| param_err(file, name, "number out of range"))?)
            }
        }
        Y::String(s) => ParamValue::String(s.clone()),
        Y::Sequence(seq) => {
            if seq.is_empty() {
                return Err(param_err(
                    file,
                    name,
                    "empty arrays have no type in ROS 2 parameter files",
                ));
            }
            let all = |f: fn(&Y) -> bool| seq.iter().all(f);
            if all(|x| x.is_bool()) {
                ParamValue::BoolArray(seq.iter().map(|x| x.as_bool().unwrap_or_default()).collect())
            } else if all(|x| x.is_i64()) {
                ParamValue::IntegerArray(seq.iter().map(|x| x.as_i64().unwrap_or_default()).collect())
            } else if all(|x| x.is_number()) {
                ParamValue::DoubleArray(seq.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
            } else if all(|x| x.is_string()) {
                ParamValue::StringArray(seq.iter().map(|x| x.as_str().unwrap_or_default().to_string()).collect())
            } else {
                return Err(param_err(
                    file,
                    name,
                    "array elements must all have one type (bool, integer, double or string)",
                ));
            }
        }
        Y::Null => return Err(param_err(file, name, "has no value")),
        Y::Mapping(_) | Y::Tagged(_) => return Err(param_err(file, name, "unexpected nested value")),
    })
}

fn flatten(file: &str, prefix: &str, map: &serde_yaml::Mapping, out: &mut ParamMap) -> Result<(), GainFileError> {
    for (k, v) in map {
        let key = match k {
            serde_yaml::Value::String(s) => s.clone(),
            other => {
                return Err(fmt_err(
                    file,
                    format!("parameter name {other:?} under `{prefix}` is not a string"),
                ))
            }
        };
        let name = if prefix.is_empty() {
            key
        } else {
            format!("{prefix}.{key}")
        };
        match v {
            serde_yaml::Value::Mapping(m) => flatten(file, &name, m, out)?,
            other => {
                out.insert(name.clone(), yaml_to_param(file, &name, other)?);
            }
        }
    }
    Ok(())
}

/// Does a parameter-file node key match the node `fqn` (e.g. `/rpp_controller`, `/arm/rpp_controller`)?
/// Keys: `/**` (every node), `/*` (every node in the root namespace... and, as rcl treats a
/// lone `/*`, any single-token name), `name`, `/name`, `/ns/name`, `/ns/*`.
pub fn node_key_matches(key: &str, fqn: &str) -> bool {
    let key = key.trim();
    if key == "/**" || key == "**" {
        return true;
    }
    let key_abs = if key.starts_with('/') {
        key.to_string()
    } else {
        format!("/{key}")
    };
    let kt: Vec<&str> = key_abs.trim_start_matches('/').split('/').collect();
    let nt: Vec<&str> = fqn.trim_start_matches('/').split('/').collect();
    fn m(k: &[&str], n: &[&str]) -> bool {
        match (k.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => (0..=n.len()).any(|i| m(&k[1..], &n[i..])),
            (Some(kk), Some(nn)) => (*kk == "*" || kk == nn) && m(&k[1..], &n[1..]),
            _ => false,
        }
    }
    m(&kt, &nt)
}

/// Parse ROS 2 parameter YAML text and return the parameters for the node `fqn`.
pub fn parse_params_for_node(text: &str, file: &str, fqn: &str) -> Result<ParamMap, GainFileError> {
    let doc: serde_yaml::Value = serde_yaml::from_str(text).map_err(|e| fmt_err(file, e.to_string()))?;
    let top = doc
        .as_mapping()
        .ok_or_else(|| fmt_err(file, "top level must be a map of node names"))?;
    let mut out = ParamMap::new();
    let mut matched = false;
    for (k, v) in top {
        let key = k.as_str().ok_or_else(|| fmt_err(file, "node names must be strings"))?;
        let section = v
            .as_mapping()
            .ok_or_else(|| fmt_err(file, format!("node `{key}` must map to `ros__parameters:`")))?;
        let params = section
            .get("ros__parameters")
            .ok_or_else(|| fmt_err(file, format!("node `{key}` has no `ros__parameters:`")))?;
        let pm = params
            .as_mapping()
            .ok_or_else(|| fmt_err(file, format!("`{key}.ros__parameters` must be a map")))?;
        if node_key_matches(key, fqn) {
            matched = true;
            flatten(file, "", pm, &mut out)?;
        }
    }
    if !matched {
        return Err(GainFileError::NoEntry {
            file: file.to_string(),
            node: fqn.to_string(),
        });
    }
    Ok(out)
}

/// The controller's gains and scheduler, with the provenance that came with them.
#[derive(Clone, Debug, PartialEq)]
pub struct GainSet {
    pub gains: Gains,
    pub scheduler: SchedulerConfig,
    /// `provenance.*` parameters, as text.
    pub provenance: BTreeMap<String, String>,
}

fn vec3(file: &str, params: &ParamMap, name: &str) -> Result<Option<Vector3<f64>>, GainFileError> {
    match params.get(name) {
        None => Ok(None),
        Some(ParamValue::DoubleArray(v)) => {
            if v.len() != 3 {
                return Err(param_err(
                    file,
                    name,
                    format!("needs 3 values (one per joint), got {}", v.len()),
                ));
            }
            for (i, x) in v.iter().enumerate() {
                if !x.is_finite() {
                    return Err(param_err(file, name, format!("element {i} = {x} is not finite")));
                }
            }
            Ok(Some(Vector3::new(v[0], v[1], v[2])))
        }
        Some(ParamValue::IntegerArray(v)) => {
            if v.len() != 3 {
                return Err(param_err(
                    file,
                    name,
                    format!("needs 3 values (one per joint), got {}", v.len()),
                ));
            }
            Ok(Some(Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64)))
        }
        Some(other) => Err(param_err(
            file,
            name,
            format!("must be a double array, got {}", other.type_name()),
        )),
    }
}

/// An array of θ's eight entries (see `control::regressor`).
fn vec_theta(file: &str, params: &ParamMap, name: &str, mode: &str) -> Result<Theta, GainFileError> {
    let v: Vec<f64> = match params.get(name) {
        None => return Err(param_err(file, name, format!("missing (required by mode `{mode}`)"))),
        Some(ParamValue::DoubleArray(v)) => v.clone(),
        Some(ParamValue::IntegerArray(v)) => v.iter().map(|x| *x as f64).collect(),
        Some(other) => {
            return Err(param_err(
                file,
                name,
                format!("must be a double array, got {}", other.type_name()),
            ))
        }
    };
    if v.len() != N_THETA {
        return Err(param_err(
            file,
            name,
            format!("needs {N_THETA} values (one per model parameter), got {}", v.len()),
        ));
    }
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(param_err(file, name, format!("element {i} = {x} is not finite")));
        }
    }
    Ok(Theta::from_iterator(v))
}

fn fuzzy_pd_gains(file: &str, params: &ParamMap, group: &str, mode: &str) -> Result<FuzzyPdGains, GainFileError> {
    Ok(FuzzyPdGains {
        kp_base: req3(file, params, &format!("{group}.kp_base"), mode)?,
        kp_reg: req3(file, params, &format!("{group}.kp_reg"), mode)?,
        kd_base: req3(file, params, &format!("{group}.kd_base"), mode)?,
        kd_reg: req3(file, params, &format!("{group}.kd_reg"), mode)?,
    })
}

fn req3(file: &str, params: &ParamMap, name: &str, mode: &str) -> Result<Vector3<f64>, GainFileError> {
    vec3(file, params, name)?.ok_or_else(|| param_err(file, name, format!("missing (required by mode `{mode}`)")))
}

fn scalar(file: &str, params: &ParamMap, name: &str) -> Result<Option<f64>, GainFileError> {
    match params.get(name) {
        None => Ok(None),
        Some(ParamValue::Double(x)) if x.is_finite() => Ok(Some(*x)),
        Some(ParamValue::Double(x)) => Err(param_err(file, name, format!("{x} is not finite"))),
        Some(ParamValue::Integer(i)) => Ok(Some(*i as f64)),
        Some(other) => Err(param_err(
            file,
            name,
            format!("must be a double, got {}", other.type_name()),
        )),
    }
}

impl GainSet {
    /// Build from a flat parameter map (from a file or from `ros2 param set`); `file`
    /// names the source in errors. Validates every value.
    pub fn from_params(params: &ParamMap, file: &str) -> Result<Self, GainFileError> {
        let mode = match params.get("mode") {
            Some(ParamValue::String(s)) => s.clone(),
            Some(other) => {
                return Err(param_err(
                    file,
                    "mode",
                    format!("must be a string, got {}", other.type_name()),
                ))
            }
            None => return Err(param_err(file, "mode", "missing (pd or fuzzy_pd)")),
        };
        let gains = gains_of_mode(&mode, params, file)?;
        gains.validate().map_err(|p| {
            let name = p.split(['[', ' ']).next().unwrap_or("").to_string();
            let name = match gains {
                Gains::Pd(_) => format!("pd.{name}"),
                Gains::FuzzyPd(_) => format!("fuzzy_pd.{name}"),
                // the other modes' messages name the parameter as the file does
                _ => name,
            };
            param_err(file, &name, p)
        })?;
        Ok(Self {
            gains,
            scheduler: scheduler_of(params, file)?,
            provenance: provenance_of(params),
        })
    }

    /// Parse a gain file's text for node `fqn`.
    pub fn from_yaml_str(text: &str, file: &str, fqn: &str) -> Result<Self, GainFileError> {
        Self::from_params(&parse_params_for_node(text, file, fqn)?, file)
    }

    /// Read a gain file for node `fqn` (default node: `/rpp_controller`).
    pub fn from_file(path: &Path, fqn: &str) -> Result<Self, GainFileError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| GainFileError::Io {
            file: file.clone(),
            message: e.to_string(),
        })?;
        Self::from_yaml_str(&text, &file, fqn)
    }

    /// The ROS 2 parameter YAML text of this gain set for node key `node` (e.g.
    /// `rpp_controller`), with a comment header. Doubles are always written with a decimal
    /// point (ROS infers the type from the text). Provenance values that parse as numbers
    /// are written as numbers, the rest as quoted strings.
    pub fn to_yaml(&self, node: &str, header: &str) -> String {
        let mut s = String::new();
        for line in header.lines() {
            let _ = writeln!(s, "# {line}");
        }
        let _ = writeln!(s, "{node}:");
        let _ = writeln!(s, "  ros__parameters:");
        let _ = writeln!(s, "    mode: {}", self.gains.mode_name());
        yaml_gains(&mut s, &self.gains);
        yaml_scheduler(&mut s, &self.scheduler);
        yaml_provenance(&mut s, &self.provenance);
        s
    }
}

/// A vector as a YAML flow sequence, each value as Rust's `{:?}` writes it (round-trips).
fn yaml_arr(v: &Vector3<f64>) -> String {
    format!("[{:?}, {:?}, {:?}]", v[0], v[1], v[2])
}

/// A parameter vector θ as a YAML flow sequence (`{:?}` values).
fn yaml_theta(v: &Theta) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", parts.join(", "))
}

/// A fuzzy PD gain group (`fuzzy_pd`, `fuzzy_direct`): base and range of K_P and K_D.
fn yaml_fuzzy(s: &mut String, group: &str, g: &FuzzyPdGains) {
    let _ = writeln!(s, "    {group}:");
    let _ = writeln!(s, "      kp_base: {}", yaml_arr(&g.kp_base));
    let _ = writeln!(s, "      kp_reg: {}", yaml_arr(&g.kp_reg));
    let _ = writeln!(s, "      kd_base: {}", yaml_arr(&g.kd_base));
    let _ = writeln!(s, "      kd_reg: {}", yaml_arr(&g.kd_reg));
}

/// The groups of the mode's gains (the fuzzy PD group under the modes built on it).
fn yaml_gains(s: &mut String, gains: &Gains) {
    match gains {
        Gains::Pd(g) => {
            let _ = writeln!(s, "    pd:");
            let _ = writeln!(s, "      kp: {}", yaml_arr(&g.kp));
            let _ = writeln!(s, "      kd: {}", yaml_arr(&g.kd));
        }
        Gains::FuzzyPd(g) => yaml_fuzzy(s, "fuzzy_pd", g),
        Gains::FuzzyPid(g) => {
            yaml_fuzzy(s, "fuzzy_pd", &g.pd);
            let _ = writeln!(s, "    fuzzy_pid:");
            let _ = writeln!(s, "      ki: {}", yaml_arr(&g.ki));
            let _ = writeln!(s, "      integral_limit: {}", yaml_arr(&g.integral_limit));
        }
        Gains::Robust(g) => {
            yaml_fuzzy(s, "fuzzy_pd", &g.pd);
            let r = &g.robust;
            let _ = writeln!(s, "    robust:");
            let _ = writeln!(s, "      lambda: {}", yaml_arr(&r.lambda));
            let _ = writeln!(s, "      boundary_layer: {}", yaml_arr(&r.boundary_layer));
            let _ = writeln!(s, "      margin: {}", yaml_arr(&r.margin));
            let _ = writeln!(s, "      theta_min: {}", yaml_theta(&r.bounds.lower));
            let _ = writeln!(s, "      theta_max: {}", yaml_theta(&r.bounds.upper));
        }
        Gains::Adaptive(g) => {
            let _ = writeln!(s, "    adaptive:");
            let _ = writeln!(s, "      lambda: {}", yaml_arr(&g.lambda));
            let _ = writeln!(s, "      kd: {}", yaml_arr(&g.kd));
            let _ = writeln!(s, "      gamma: {}", yaml_theta(&g.gamma));
            let _ = writeln!(s, "      theta_min: {}", yaml_theta(&g.bounds.lower));
            let _ = writeln!(s, "      theta_max: {}", yaml_theta(&g.bounds.upper));
        }
        Gains::FuzzyDirect(g) => yaml_fuzzy(s, "fuzzy_direct", g),
    }
}

/// The `fuzzy` group: the scheduler's scales, its second input, its membership shape.
fn yaml_scheduler(s: &mut String, sc: &SchedulerConfig) {
    let _ = writeln!(s, "    fuzzy:");
    let _ = writeln!(s, "      error_scale: {}", yaml_arr(&sc.error_scale));
    let _ = writeln!(s, "      rate_scale: {}", yaml_arr(&sc.rate_scale));
    let _ = writeln!(
        s,
        "      dw2_input: {}",
        match sc.dw2_input {
            Dw2Input::Error => "error",
            Dw2Input::ErrorRate => "error_rate",
        }
    );
    let _ = writeln!(s, "      width: {:?}", sc.width);
    let _ = writeln!(s, "      outer: {:?}", sc.outer);
    let _ = writeln!(s, "      centre: {:?}", sc.centre);
}

/// The `provenance` group (none when empty): integers and finite numbers as numbers,
/// anything else quoted.
fn yaml_provenance(s: &mut String, provenance: &BTreeMap<String, String>) {
    if provenance.is_empty() {
        return;
    }
    let _ = writeln!(s, "    provenance:");
    for (k, v) in provenance {
        let text = if let Ok(i) = v.parse::<i64>() {
            i.to_string()
        } else if let Ok(d) = v.parse::<f64>() {
            if d.is_finite() {
                format!("{d:?}")
            } else {
                format!("{:?}", v)
            }
        } else {
            format!("{v:?}")
        };
        let _ = writeln!(s, "      {k}: {text}");
    }
}

/// The gains of `mode` from the flat parameter map (each value required where the mode
/// needs it; `file` names the source in errors).
fn gains_of_mode(mode: &str, params: &ParamMap, file: &str) -> Result<Gains, GainFileError> {
    match mode {
        "pd" => Ok(Gains::Pd(PdGains {
            kp: req3(file, params, "pd.kp", "pd")?,
            kd: req3(file, params, "pd.kd", "pd")?,
        })),
        "fuzzy_pd" => Ok(Gains::FuzzyPd(fuzzy_pd_gains(file, params, "fuzzy_pd", "fuzzy_pd")?)),
        "fuzzy_pid" => Ok(Gains::FuzzyPid(FuzzyPidGains {
            pd: fuzzy_pd_gains(file, params, "fuzzy_pd", "fuzzy_pid")?,
            ki: req3(file, params, "fuzzy_pid.ki", "fuzzy_pid")?,
            integral_limit: req3(file, params, "fuzzy_pid.integral_limit", "fuzzy_pid")?,
        })),
        "robust" => Ok(Gains::Robust(RobustGains {
            pd: fuzzy_pd_gains(file, params, "fuzzy_pd", "robust")?,
            robust: RobustParams {
                lambda: req3(file, params, "robust.lambda", "robust")?,
                boundary_layer: req3(file, params, "robust.boundary_layer", "robust")?,
                margin: vec3(file, params, "robust.margin")?.unwrap_or_else(Vector3::zeros),
                bounds: ThetaBounds {
                    lower: vec_theta(file, params, "robust.theta_min", "robust")?,
                    upper: vec_theta(file, params, "robust.theta_max", "robust")?,
                },
            },
        })),
        "adaptive" => Ok(Gains::Adaptive(AdaptiveGains {
            lambda: req3(file, params, "adaptive.lambda", "adaptive")?,
            kd: req3(file, params, "adaptive.kd", "adaptive")?,
            gamma: vec_theta(file, params, "adaptive.gamma", "adaptive")?,
            bounds: ThetaBounds {
                lower: vec_theta(file, params, "adaptive.theta_min", "adaptive")?,
                upper: vec_theta(file, params, "adaptive.theta_max", "adaptive")?,
            },
        })),
        "fuzzy_direct" => Ok(Gains::FuzzyDirect(fuzzy_pd_gains(
            file,
            params,
            "fuzzy_direct",
            "fuzzy_direct",
        )?)),
        other => Err(param_err(
            file,
            "mode",
            format!("unknown mode `{other}` (pd, fuzzy_pd, fuzzy_pid, robust, adaptive or fuzzy_direct)"),
        )),
    }
}

/// The scheduler's `fuzzy.*` settings over the defaults, validated.
fn scheduler_of(params: &ParamMap, file: &str) -> Result<SchedulerConfig, GainFileError> {
    let mut scheduler = SchedulerConfig::default();
    if let Some(v) = vec3(file, params, "fuzzy.error_scale")? {
        scheduler.error_scale = v;
    }
    if let Some(v) = vec3(file, params, "fuzzy.rate_scale")? {
        scheduler.rate_scale = v;
    }
    if let Some(v) = scalar(file, params, "fuzzy.width")? {
        scheduler.width = v;
    }
    if let Some(v) = scalar(file, params, "fuzzy.outer")? {
        scheduler.outer = v;
    }
    if let Some(v) = scalar(file, params, "fuzzy.centre")? {
        scheduler.centre = v;
    }
    match params.get("fuzzy.dw2_input") {
        None => {}
        Some(ParamValue::String(s)) if s == "error" => scheduler.dw2_input = Dw2Input::Error,
        Some(ParamValue::String(s)) if s == "error_rate" => scheduler.dw2_input = Dw2Input::ErrorRate,
        Some(other) => {
            return Err(param_err(
                file,
                "fuzzy.dw2_input",
                format!("must be `error` or `error_rate`, got {other:?}"),
            ))
        }
    }
    scheduler.validate().map_err(|p| {
        let name = p.split([' ', '[']).next().unwrap_or("").to_string();
        param_err(file, &format!("fuzzy.{name}"), p)
    })?;
    Ok(scheduler)
}

/// `provenance.*` entries, as text.
fn provenance_of(params: &ParamMap) -> BTreeMap<String, String> {
    params
        .iter()
        .filter_map(|(k, v)| {
            k.strip_prefix("provenance.").map(|name| {
                let text = match v {
                    ParamValue::String(s) => s.clone(),
                    ParamValue::Double(d) => format!("{d:?}"),
                    ParamValue::Integer(i) => i.to_string(),
                    ParamValue::Bool(b) => b.to_string(),
                    other => format!("{other:?}"),
                };
                (name.to_string(), text)
            })
        })
        .collect()
}
