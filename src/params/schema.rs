//! A node's parameter schema, as `generate_parameter_library` describes one: every
//! parameter's name, type, default, read-only flag, description and validation rules.
//! The schemas themselves are generated at build time from `src/params/<node>.yaml`
//! (`build.rs`, into [`crate::params::generated`]); this module is what they are made of
//! and what is done with them, written once for every node:
//!
//! - the typed reads of the generated `Params::from_map` ([`ParamSpec::read_f64`], …): the
//!   value's type, then each validation rule in the order the file gives them;
//! - the checks of one run-time change that need no other parameter ([`Schema::check_change`]);
//! - the defaults ([`Schema::defaults`]), the `ros2 param describe` constraint text
//!   ([`ParamSpec::constraints`]) and numeric range ([`ParamSpec::range`]), and the README's
//!   tables ([`Schema::markdown_table`]).
//!
//! Pure: no I/O.

use crate::params::validators;
use crate::params::{ParamMap, ParamValue};

/// A parameter's ROS 2 type (generate_parameter_library's `bool`, `int`, `double`,
/// `string`, `bool_array`, `int_array`, `double_array`, `string_array`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamKind {
    Bool,
    Integer,
    Double,
    String,
    BoolArray,
    IntegerArray,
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
            ParamKind::BoolArray => "bool array",
            ParamKind::IntegerArray => "integer array",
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
                | (ParamKind::BoolArray, ParamValue::BoolArray(_))
                | (ParamKind::IntegerArray, ParamValue::IntegerArray(_))
                | (ParamKind::DoubleArray, ParamValue::DoubleArray(_))
                | (ParamKind::StringArray, ParamValue::StringArray(_))
        )
    }

    /// What an element of this type is called in the constraint text.
    fn element(self) -> &'static str {
        match self {
            ParamKind::BoolArray => "bools",
            ParamKind::IntegerArray => "integers",
            ParamKind::DoubleArray => "doubles",
            ParamKind::StringArray => "names",
            _ => "values",
        }
    }
}

/// One validation rule, as generate_parameter_library names them (`gt<>`, `gt_eq<>`, …),
/// or a named custom validator ([`validators`]) for what those cannot say.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Validation {
    /// `gt<>: [x]`: the value > x.
    Gt(f64),
    /// `gt_eq<>: [x]`: the value >= x.
    GtEq(f64),
    /// `lt<>: [x]`: the value < x.
    Lt(f64),
    /// `lt_eq<>: [x]`: the value <= x.
    LtEq(f64),
    /// `bounds<>: [lo, hi]`: lo <= the value <= hi.
    Bounds(f64, f64),
    /// `one_of<>: [[a, b, …]]`: a string among these.
    OneOf(&'static [&'static str]),
    /// `fixed_size<>: [n]`: an array of n elements.
    FixedSize(usize),
    /// `not_empty<>`: a string or array that is not empty.
    NotEmpty,
    /// `unique<>`: an array without repeated elements.
    Unique,
    /// `element_bounds<>: [lo, hi]`: every element in [lo, hi].
    ElementBounds(f64, f64),
    /// `lower_element_bounds<>: [lo]`: every element >= lo.
    LowerElementBounds(f64),
    /// `upper_element_bounds<>: [hi]`: every element <= hi.
    UpperElementBounds(f64),
    /// A custom validator of [`validators::CUSTOM`], by name (`rpp::finite`).
    Custom(&'static str),
}

/// A number as the messages and tables write it (`20000`, not `20000.0`).
pub(crate) fn num(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e15 {
        format!("{x:.0}")
    } else {
        format!("{x}")
    }
}

fn scalar(v: &ParamValue) -> Option<f64> {
    match v {
        ParamValue::Double(d) => Some(*d),
        ParamValue::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn elements(v: &ParamValue) -> Vec<f64> {
    match v {
        ParamValue::DoubleArray(x) => x.clone(),
        ParamValue::IntegerArray(x) => x.iter().map(|i| *i as f64).collect(),
        _ => Vec::new(),
    }
}

fn len(v: &ParamValue) -> Option<usize> {
    Some(match v {
        ParamValue::String(s) => s.len(),
        ParamValue::BoolArray(x) => x.len(),
        ParamValue::IntegerArray(x) => x.len(),
        ParamValue::DoubleArray(x) => x.len(),
        ParamValue::StringArray(x) => x.len(),
        _ => return None,
    })
}

/// The first repeated element of an array, as text.
fn repeated(v: &ParamValue) -> Option<String> {
    fn first<T: PartialEq + std::fmt::Display>(x: &[T]) -> Option<String> {
        x.iter()
            .enumerate()
            .find(|(i, a)| x[..*i].contains(a))
            .map(|(_, a)| a.to_string())
    }
    match v {
        ParamValue::IntegerArray(x) => first(x),
        ParamValue::DoubleArray(x) => first(x),
        ParamValue::StringArray(x) => first(x),
        ParamValue::BoolArray(x) => first(x),
        _ => None,
    }
}

fn element_check(name: &str, v: &ParamValue, ok: impl Fn(f64) -> bool, rule: &str) -> Result<(), String> {
    match elements(v).iter().enumerate().find(|(_, x)| !ok(**x)) {
        Some((i, x)) => Err(format!("{name}[{i}] = {x} must be {rule}")),
        None => Ok(()),
    }
}

impl Validation {
    /// Check `v`, the value of parameter `name` in the set `map`; the error says what is
    /// wrong with it (the parameter is named by the caller).
    pub fn check(&self, name: &str, v: &ParamValue, map: &ParamMap) -> Result<(), String> {
        let cmp = |ok: bool, rule: String| match (ok, scalar(v)) {
            (false, Some(x)) => Err(format!("{x} must be {rule}")),
            _ => Ok(()),
        };
        let x = scalar(v).unwrap_or(f64::NAN);
        match *self {
            Validation::Gt(b) => cmp(x > b, format!("> {}", num(b))),
            Validation::GtEq(b) => cmp(x >= b, format!(">= {}", num(b))),
            Validation::Lt(b) => cmp(x < b, format!("< {}", num(b))),
            Validation::LtEq(b) => cmp(x <= b, format!("<= {}", num(b))),
            Validation::Bounds(lo, hi) => cmp((lo..=hi).contains(&x), format!("in {}", self.text_of(v))),
            Validation::OneOf(options) => match v {
                ParamValue::String(s) if !options.contains(&s.as_str()) => Err(format!(
                    "unknown {} `{s}` (one of {})",
                    name.rsplit('.').next().unwrap_or(name),
                    options.join(", ")
                )),
                _ => Ok(()),
            },
            Validation::FixedSize(n) => match len(v) {
                Some(m) if m != n => Err(format!("needs {n} values, got {m}")),
                _ => Ok(()),
            },
            Validation::NotEmpty => match len(v) {
                Some(0) => Err("must not be empty".into()),
                _ => Ok(()),
            },
            Validation::Unique => match repeated(v) {
                Some(a) => Err(format!("`{a}` is listed twice")),
                None => Ok(()),
            },
            Validation::ElementBounds(lo, hi) => element_check(
                name,
                v,
                |e| (lo..=hi).contains(&e),
                &format!("in [{}, {}]", num(lo), num(hi)),
            ),
            Validation::LowerElementBounds(lo) => element_check(name, v, |e| e >= lo, &format!(">= {}", num(lo))),
            Validation::UpperElementBounds(hi) => element_check(name, v, |e| e <= hi, &format!("<= {}", num(hi))),
            Validation::Custom(id) => match validators::get(id) {
                Some(c) => (c.check)(name, v, map),
                None => Err(format!("internal error: no validator `{id}`")),
            },
        }
    }

    /// The rule as the tables and `ros2 param describe` write it.
    fn text(&self, kind: ParamKind) -> String {
        match *self {
            Validation::Gt(b) => format!("> {}", num(b)),
            Validation::GtEq(b) => format!(">= {}", num(b)),
            Validation::Lt(b) => format!("< {}", num(b)),
            Validation::LtEq(b) => format!("<= {}", num(b)),
            Validation::Bounds(lo, hi) if kind == ParamKind::Integer => format!("{}..={}", num(lo), num(hi)),
            Validation::Bounds(lo, hi) => format!("[{}, {}]", num(lo), num(hi)),
            Validation::OneOf(options) => match options.split_last() {
                Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
                _ => options.join(""),
            },
            Validation::FixedSize(n) => format!("{n} {}", kind.element()),
            Validation::NotEmpty => "not empty".into(),
            Validation::Unique => "distinct".into(),
            Validation::ElementBounds(lo, hi) => format!("each in [{}, {}]", num(lo), num(hi)),
            Validation::LowerElementBounds(lo) => format!(">= {}", num(lo)),
            Validation::UpperElementBounds(hi) => format!("<= {}", num(hi)),
            Validation::Custom(id) => validators::get(id).map_or(id, |c| c.text).to_string(),
        }
    }

    fn text_of(&self, v: &ParamValue) -> String {
        let kind = if matches!(v, ParamValue::Integer(_)) {
            ParamKind::Integer
        } else {
            ParamKind::Double
        };
        self.text(kind)
    }
}

/// Where a parameter's default comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamDefault {
    /// A constant: the file's `default_value`, written as a `-p` value ([`ParamValue::parse`]).
    Value(&'static str),
    /// Computed by the node (from the built-in gain files, around the model); the text
    /// says what it is in the tables (`default_computed:` in the file).
    Computed(&'static str),
    /// Not declared unless given at start-up; the text says what applies without it
    /// (`default_absent:` in the file).
    Absent(&'static str),
}

/// The numeric range `ros2 param describe` shows (rcl_interfaces' `integer_range` /
/// `floating_point_range`, both ends inclusive, step 0 = any value), from the bounding
/// rules (`gt`, `gt_eq`, `lt`, `lt_eq`, `bounds`): the open end of a one-sided bound is the
/// type's extreme. `gt` and `lt` are strict; the range, inclusive by definition, shows
/// their bound and the constraint text says which.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NumericRange {
    Integer { from: i64, to: i64 },
    FloatingPoint { from: f64, to: f64 },
}

/// Why a value was refused: the parameter and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("parameter `{param}`: {problem}")]
pub struct ParamError {
    pub param: String,
    pub problem: String,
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
    /// Rules the validations do not state (`additional_constraints` in the file).
    pub additional_constraints: &'static str,
    /// The rules a value must pass, in the file's order.
    pub validations: &'static [Validation],
}

/// The segment of a per-joint parameter's name that stands for a joint name.
pub const JOINT: &str = "<joint>";

impl ParamSpec {
    /// One parameter per joint (`__map_joint_names` in the file).
    pub fn per_joint(&self) -> bool {
        self.name.contains(JOINT)
    }

    /// This per-joint parameter's name for `joint`.
    pub fn for_joint(&self, joint: &str) -> String {
        self.name.replace(JOINT, joint)
    }

    /// Whether `name` is this parameter (for a per-joint one: with any joint segment).
    fn matches(&self, name: &str) -> bool {
        let (a, b): (Vec<&str>, Vec<&str>) = (self.name.split('.').collect(), name.split('.').collect());
        a.len() == b.len()
            && a.iter()
                .zip(&b)
                .all(|(x, y)| x == y || (*x == JOINT && !y.is_empty() && !y.contains('<')))
    }

    fn error(&self, problem: impl Into<String>) -> ParamError {
        ParamError {
            param: self.name.to_string(),
            problem: problem.into(),
        }
    }

    /// The default, if a constant (typed as declared: `[]` is an empty array of its kind).
    pub fn default_value(&self) -> Option<ParamValue> {
        let ParamDefault::Value(text) = self.default else {
            return None;
        };
        let empty = match self.kind {
            _ if text.trim() != "[]" => None,
            ParamKind::BoolArray => Some(ParamValue::BoolArray(Vec::new())),
            ParamKind::IntegerArray => Some(ParamValue::IntegerArray(Vec::new())),
            ParamKind::DoubleArray => Some(ParamValue::DoubleArray(Vec::new())),
            ParamKind::StringArray => Some(ParamValue::StringArray(Vec::new())),
            _ => None,
        };
        empty.or_else(|| ParamValue::parse(text).ok())
    }

    /// The values it takes, in words: its rules, then its additional constraints.
    pub fn constraints(&self) -> String {
        let mut parts: Vec<String> = self.validations.iter().map(|v| v.text(self.kind)).collect();
        if !self.additional_constraints.is_empty() {
            parts.push(self.additional_constraints.to_string());
        }
        parts.join(", ")
    }

    /// The numeric range of a scalar integer or double with bounding rules.
    pub fn range(&self) -> Option<NumericRange> {
        let (mut lo, mut hi, mut any) = (f64::NEG_INFINITY, f64::INFINITY, false);
        for v in self.validations {
            let (l, h) = match *v {
                Validation::Gt(b) | Validation::GtEq(b) => (b, f64::INFINITY),
                Validation::Lt(b) | Validation::LtEq(b) => (f64::NEG_INFINITY, b),
                Validation::Bounds(l, h) => (l, h),
                _ => continue,
            };
            (lo, hi, any) = (lo.max(l), hi.min(h), true);
        }
        match self.kind {
            _ if !any => None,
            ParamKind::Integer => Some(NumericRange::Integer {
                from: if lo.is_finite() { lo as i64 } else { i64::MIN },
                to: if hi.is_finite() { hi as i64 } else { i64::MAX },
            }),
            ParamKind::Double => Some(NumericRange::FloatingPoint {
                from: lo.max(f64::MIN),
                to: hi.min(f64::MAX),
            }),
            _ => None,
        }
    }

    /// Run every rule on `v` (already of the right type) in the set `map`.
    pub fn validate(&self, v: &ParamValue, map: &ParamMap) -> Result<(), ParamError> {
        for rule in self.validations {
            rule.check(self.name, v, map).map_err(|p| self.error(p))?;
        }
        Ok(())
    }

    fn value<'a>(&self, map: &'a ParamMap) -> Result<&'a ParamValue, ParamError> {
        map.get(self.name).ok_or_else(|| self.error("missing"))
    }

    fn wrong_type(&self, v: &ParamValue) -> ParamError {
        self.error(format!("must be a {}, got a {}", self.kind.name(), v.type_name()))
    }

    /// A per-joint `double` parameter of each of `joints`, validated (named as set:
    /// `constraints.d2.goal`).
    pub fn read_joint_f64s(&self, map: &ParamMap, joints: &[String; 3]) -> Result<[f64; 3], ParamError> {
        let mut out = [0.0; 3];
        for (i, j) in joints.iter().enumerate() {
            let name = self.for_joint(j);
            let err = |problem: String| ParamError {
                param: name.clone(),
                problem,
            };
            let v = map.get(&name).ok_or_else(|| err("missing".into()))?;
            let x = scalar(v).ok_or_else(|| err(format!("must be a {}, got a {}", self.kind.name(), v.type_name())))?;
            for rule in self.validations {
                rule.check(&name, v, map).map_err(err)?;
            }
            out[i] = x;
        }
        Ok(out)
    }

    /// The value of a `bool` parameter in `map`, validated.
    pub fn read_bool(&self, map: &ParamMap) -> Result<bool, ParamError> {
        match self.value(map)? {
            v @ ParamValue::Bool(b) => self.validate(v, map).map(|_| *b),
            o => Err(self.wrong_type(o)),
        }
    }

    /// The value of an `int` parameter in `map`, validated.
    pub fn read_i64(&self, map: &ParamMap) -> Result<i64, ParamError> {
        match self.value(map)? {
            v @ ParamValue::Integer(i) => self.validate(v, map).map(|_| *i),
            o => Err(self.wrong_type(o)),
        }
    }

    /// The value of a `double` parameter in `map` (an integer widened), validated.
    pub fn read_f64(&self, map: &ParamMap) -> Result<f64, ParamError> {
        match self.value(map)? {
            v @ (ParamValue::Double(_) | ParamValue::Integer(_)) => {
                self.validate(v, map).map(|_| scalar(v).unwrap_or(f64::NAN))
            }
            o => Err(self.wrong_type(o)),
        }
    }

    /// The value of a `string` parameter in `map`, validated.
    pub fn read_string(&self, map: &ParamMap) -> Result<String, ParamError> {
        match self.value(map)? {
            v @ ParamValue::String(s) => self.validate(v, map).map(|_| s.clone()),
            o => Err(self.wrong_type(o)),
        }
    }

    /// The value of an `int_array` parameter in `map`, validated.
    pub fn read_i64s(&self, map: &ParamMap) -> Result<Vec<i64>, ParamError> {
        match self.value(map)? {
            v @ ParamValue::IntegerArray(x) => self.validate(v, map).map(|_| x.clone()),
            o => Err(self.wrong_type(o)),
        }
    }

    /// The value of a `double_array` parameter in `map` (an integer array widened), validated.
    pub fn read_f64s(&self, map: &ParamMap) -> Result<Vec<f64>, ParamError> {
        match self.value(map)? {
            v @ (ParamValue::DoubleArray(_) | ParamValue::IntegerArray(_)) => {
                let x = elements(v);
                self.validate(&ParamValue::DoubleArray(x.clone()), map).map(|_| x)
            }
            o => Err(self.wrong_type(o)),
        }
    }

    /// The value of a `string_array` parameter in `map`, validated.
    pub fn read_strings(&self, map: &ParamMap) -> Result<Vec<String>, ParamError> {
        match self.value(map)? {
            v @ ParamValue::StringArray(s) => self.validate(v, map).map(|_| s.clone()),
            o => Err(self.wrong_type(o)),
        }
    }

    /// [`ParamSpec::read_strings`] of a parameter that may be absent (`default_absent`).
    pub fn read_opt_strings(&self, map: &ParamMap) -> Result<Option<Vec<String>>, ParamError> {
        match map.contains_key(self.name) {
            true => self.read_strings(map).map(Some),
            false => Ok(None),
        }
    }

    /// The default as the tables write it.
    fn default_text(&self) -> String {
        let value = match self.default {
            ParamDefault::Computed(t) | ParamDefault::Absent(t) => return t.to_string(),
            ParamDefault::Value(_) => self.default_value(),
        };
        match value {
            None => String::new(),
            Some(ParamValue::String(s)) if s.is_empty() => "`\"\"`".to_string(),
            Some(ParamValue::String(s)) => format!("`{s}`"),
            Some(ParamValue::StringArray(v)) if v.is_empty() => "`[]`".to_string(),
            Some(ParamValue::DoubleArray(v)) if v.len() > 1 && v.iter().all(|x| *x == v[0]) => {
                format!("[{}]×{}", num(v[0]), v.len())
            }
            Some(ParamValue::DoubleArray(v)) => {
                format!("[{}]", v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(", "))
            }
            Some(v) => v.to_string(),
        }
    }
}

/// A node's parameters.
#[derive(Debug)]
pub struct Schema {
    /// The node's default name.
    pub node: &'static str,
    /// The file it was generated from (for messages and the tables' caption).
    pub source: &'static str,
    pub params: &'static [ParamSpec],
}

impl Schema {
    /// The parameter called `name`: exactly, or a per-joint one (`constraints.<joint>.goal`
    /// is `constraints.theta1.goal` for every joint name; which names are joints is the
    /// node's to check).
    pub fn get(&self, name: &str) -> Option<&'static ParamSpec> {
        self.params
            .iter()
            .find(|p| p.name == name)
            .or_else(|| self.params.iter().find(|p| p.per_joint() && p.matches(name)))
    }

    /// The defaults: the constants, and the computed ones taken from `computed` (which
    /// must hold every [`ParamDefault::Computed`] parameter; others in it are ignored).
    /// Per-joint parameters are not among them: the node declares them for its joints
    /// ([`Schema::joint_defaults`]).
    pub fn defaults(&self, computed: &ParamMap) -> ParamMap {
        let mut m = ParamMap::new();
        for p in self.params {
            let v = match p.default {
                ParamDefault::Value(_) if p.per_joint() => None,
                ParamDefault::Value(_) => p.default_value(),
                ParamDefault::Computed(_) => computed.get(p.name).cloned(),
                ParamDefault::Absent(_) => None,
            };
            if let Some(v) = v {
                m.insert(p.name.to_string(), v);
            }
        }
        m
    }

    /// The per-joint parameters' defaults for `joints`.
    pub fn joint_defaults(&self, joints: &[String]) -> ParamMap {
        let mut m = ParamMap::new();
        for p in self.params.iter().filter(|p| p.per_joint()) {
            if let Some(v) = p.default_value() {
                for j in joints {
                    m.insert(p.for_joint(j), v.clone());
                }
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
            let mut meaning = p.description.to_string();
            let constraints = p.constraints();
            if !constraints.is_empty() {
                meaning.push_str(&format!("; {constraints}"));
            }
            if p.read_only {
                meaning.push_str(" (read-only)");
            }
            s.push_str(&format!(
                "| `{}` | {} | {} | {} |\n",
                p.name,
                p.kind.name(),
                p.default_text(),
                meaning.replace('|', "\\|")
            ));
        }
        s
    }
}
