//! The named custom validators the parameter files use (`rpp::finite: null` under a
//! parameter's `validation:`), for what generate_parameter_library's built-in rules cannot
//! say: finiteness, and the rules that read another parameter of the set. A test checks
//! that every name the files use is here. Pure: no I/O.

use crate::params::{ParamMap, ParamValue};

/// `(name, value, the whole set)` → what is wrong.
pub type Check = fn(&str, &ParamValue, &ParamMap) -> Result<(), String>;

/// A custom validator.
#[derive(Clone, Copy, Debug)]
pub struct Custom {
    /// Its name in the files (`rpp::finite`).
    pub name: &'static str,
    /// The rule in the tables and `ros2 param describe`.
    pub text: &'static str,
    pub check: Check,
}

/// Every custom validator.
pub static CUSTOM: &[Custom] = &[
    Custom {
        name: "rpp::finite",
        text: "finite",
        check: finite,
    },
    Custom {
        name: "rpp::positive_elements",
        text: "> 0",
        check: positive_elements,
    },
    Custom {
        name: "rpp::sub_period",
        text: "-1 = automatic, else [0, T/2) for T = 1/rate_hz",
        check: sub_period,
    },
    Custom {
        name: "rpp::non_empty_elements",
        text: "non-empty",
        check: non_empty_elements,
    },
    Custom {
        name: "rpp::stamped_for_lockstep",
        text: "not float64_multi_array with lockstep in simulated time (no stamp)",
        check: stamped_for_lockstep,
    },
];

/// The custom validator called `name`.
pub fn get(name: &str) -> Option<&'static Custom> {
    CUSTOM.iter().find(|c| c.name == name)
}

/// `rpp::finite`: a double, or every element of a double array, is finite.
fn finite(name: &str, v: &ParamValue, _: &ParamMap) -> Result<(), String> {
    match v {
        ParamValue::Double(x) if !x.is_finite() => Err(format!("{x} is not finite")),
        ParamValue::DoubleArray(x) => match x.iter().enumerate().find(|(_, e)| !e.is_finite()) {
            Some((i, e)) => Err(format!("{name}[{i}] = {e} is not finite")),
            None => Ok(()),
        },
        _ => Ok(()),
    }
}

/// `rpp::positive_elements`: every element of a double array is > 0 (generate_parameter_library's
/// `lower_element_bounds` is `>=`).
fn positive_elements(name: &str, v: &ParamValue, _: &ParamMap) -> Result<(), String> {
    match v {
        ParamValue::DoubleArray(x) => match x
            .iter()
            .enumerate()
            .find(|(_, e)| e.partial_cmp(&&0.0) != Some(std::cmp::Ordering::Greater))
        {
            Some((i, e)) => Err(format!("{name}[{i}] = {e} must be > 0")),
            None => Ok(()),
        },
        _ => Ok(()),
    }
}

/// `rpp::sub_period`: a duration within the loop's period (s): `-1` (the node picks it),
/// or in [0, T/2) for T = 1 / `rate_hz` (an invalid `rate_hz` is its own error).
fn sub_period(_: &str, v: &ParamValue, map: &ParamMap) -> Result<(), String> {
    let rate_hz = match map.get("rate_hz") {
        Some(ParamValue::Double(r)) => *r,
        Some(ParamValue::Integer(r)) => *r as f64,
        _ => return Ok(()),
    };
    let x = match v {
        ParamValue::Double(x) => *x,
        ParamValue::Integer(i) => *i as f64,
        _ => return Ok(()),
    };
    let half = 0.5 / rate_hz;
    if x == -1.0 || !(half.is_finite() && half > 0.0) || (x.is_finite() && x >= 0.0 && x < half) {
        Ok(())
    } else {
        Err(format!(
            "{x} s must be -1 (automatic) or in [0, half the period = {half} s)"
        ))
    }
}

/// `rpp::non_empty_elements`: no element of a string array is empty (or blank).
fn non_empty_elements(_: &str, v: &ParamValue, _: &ParamMap) -> Result<(), String> {
    match v {
        ParamValue::StringArray(x) if x.iter().any(|s| s.trim().is_empty()) => Err("names must not be empty".into()),
        _ => Ok(()),
    }
}

/// `rpp::stamped_for_lockstep` (on `command_interface`): lockstep (`use_sim_time` with
/// `lockstep`) needs stamped commands, which `float64_multi_array` does not carry.
fn stamped_for_lockstep(_: &str, v: &ParamValue, map: &ParamMap) -> Result<(), String> {
    let on = |k: &str| matches!(map.get(k), Some(ParamValue::Bool(true)));
    match v {
        ParamValue::String(s) if s == "float64_multi_array" && on("use_sim_time") && on("lockstep") => Err(
            "float64_multi_array commands carry no stamp, so lockstep (use_sim_time with lockstep) \
             cannot tell which state they answer: use joint_state, or lockstep:=false"
                .into(),
        ),
        _ => Ok(()),
    }
}
