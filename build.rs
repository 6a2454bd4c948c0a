//! Generates each node's parameter code from its declaration, as generate_parameter_library
//! does for a ros2_control controller: `src/params/<node>.yaml` → `$OUT_DIR/params_<node>.rs`
//! with the node's `SCHEMA` (`crate::params::Schema`: per parameter its type, default,
//! read-only flag, description, additional constraints and validation rules) and its typed
//! `Params` struct whose `from_map` reads and validates every parameter of a set.
//! A malformed declaration fails the build with the parameter named.

use std::fmt::Write as _;
use std::path::Path;

use serde_yaml::{Mapping, Value};

const NODES: [&str; 2] = ["rpp_controller", "rpp_sim"];

/// The keys a parameter may have (generate_parameter_library's, and ours).
const KEYS: [&str; 8] = [
    "type",
    "default_value",
    "description",
    "read_only",
    "validation",
    "additional_constraints",
    "default_computed",
    "default_absent",
];

struct Param {
    name: String,
    kind: &'static str,
    rust_type: &'static str,
    read: &'static str,
    default: String,
    read_only: bool,
    description: String,
    additional: String,
    validations: Vec<String>,
}

fn fail(msg: String) -> ! {
    panic!("parameter declaration: {msg}");
}

fn rust_str(s: &str) -> String {
    format!("{s:?}")
}

fn key<'a>(m: &'a Mapping, k: &str) -> Option<&'a Value> {
    m.get(Value::String(k.to_string()))
}

/// A YAML default as a `-p` value text (what `ParamValue::parse` reads back).
fn default_text(name: &str, kind: &str, v: &Value) -> String {
    let scalar = |v: &Value| -> String {
        match (kind.trim_end_matches("_array"), v) {
            ("bool", Value::Bool(b)) => b.to_string(),
            ("int", Value::Number(n)) if n.is_i64() => n.to_string(),
            ("double", Value::Number(n)) => format!("{:?}", n.as_f64().unwrap_or(f64::NAN)),
            ("string", Value::String(s)) => format!("'{}'", s.replace('\'', "''")),
            _ => fail(format!("`{name}`: default {v:?} is not a {kind}")),
        }
    };
    match v {
        Value::Sequence(items) if kind.ends_with("_array") => {
            format!("[{}]", items.iter().map(scalar).collect::<Vec<_>>().join(", "))
        }
        _ if kind.ends_with("_array") => fail(format!("`{name}`: default of a {kind} must be a list")),
        _ => scalar(v),
    }
}

fn numbers(name: &str, rule: &str, args: &Value, n: usize) -> Vec<f64> {
    let v: Vec<f64> = match args {
        Value::Sequence(s) => s.iter().filter_map(Value::as_f64).collect(),
        _ => Vec::new(),
    };
    if v.len() != n {
        fail(format!("`{name}`: `{rule}` takes {n} number(s), got {args:?}"));
    }
    v
}

fn float(x: f64) -> String {
    format!("{x:?}")
}

/// One rule of `validation:` as a `Validation` expression.
fn validation(name: &str, rule: &str, args: &Value) -> String {
    let bare = rule.trim_end_matches("<>");
    let one = || float(numbers(name, rule, args, 1)[0]);
    match bare {
        "gt" => format!("Validation::Gt({})", one()),
        "gt_eq" => format!("Validation::GtEq({})", one()),
        "lt" => format!("Validation::Lt({})", one()),
        "lt_eq" => format!("Validation::LtEq({})", one()),
        "bounds" => {
            let b = numbers(name, rule, args, 2);
            format!("Validation::Bounds({}, {})", float(b[0]), float(b[1]))
        }
        "element_bounds" => {
            let b = numbers(name, rule, args, 2);
            format!("Validation::ElementBounds({}, {})", float(b[0]), float(b[1]))
        }
        "lower_element_bounds" => format!("Validation::LowerElementBounds({})", one()),
        "upper_element_bounds" => format!("Validation::UpperElementBounds({})", one()),
        "fixed_size" => format!("Validation::FixedSize({})", numbers(name, rule, args, 1)[0] as usize),
        "not_empty" => "Validation::NotEmpty".into(),
        "unique" => "Validation::Unique".into(),
        "one_of" => {
            let options: Vec<String> = match args {
                Value::Sequence(s) => match s.first() {
                    Some(Value::Sequence(o)) => o
                        .iter()
                        .map(|x| {
                            rust_str(
                                x.as_str()
                                    .unwrap_or_else(|| fail(format!("`{name}`: one_of of strings"))),
                            )
                        })
                        .collect(),
                    _ => fail(format!("`{name}`: one_of<> takes [[a, b, …]]")),
                },
                _ => fail(format!("`{name}`: one_of<> takes [[a, b, …]]")),
            };
            format!("Validation::OneOf(&[{}])", options.join(", "))
        }
        custom if custom.contains("::") => {
            if !matches!(args, Value::Null) {
                fail(format!("`{name}`: custom validator `{rule}` takes no arguments (null)"));
            }
            format!("Validation::Custom({})", rust_str(custom))
        }
        other => fail(format!("`{name}`: unknown validation `{other}`")),
    }
}

fn param(name: &str, m: &Mapping) -> Param {
    for k in m.keys() {
        let k = k.as_str().unwrap_or_default();
        if !KEYS.contains(&k) {
            fail(format!("`{name}`: unknown key `{k}`"));
        }
    }
    let kind_text = key(m, "type").and_then(Value::as_str).unwrap_or_default();
    let (kind, rust_type, read) = match kind_text {
        "bool" => ("Bool", "bool", "read_bool"),
        "int" => ("Integer", "i64", "read_i64"),
        "double" => ("Double", "f64", "read_f64"),
        "string" => ("String", "String", "read_string"),
        "int_array" => ("IntegerArray", "Vec<i64>", "read_i64s"),
        "double_array" => ("DoubleArray", "Vec<f64>", "read_f64s"),
        "string_array" => ("StringArray", "Vec<String>", "read_strings"),
        other => fail(format!("`{name}`: unsupported type `{other}`")),
    };
    let text = |k: &str| key(m, k).and_then(Value::as_str).map(str::to_string);
    let (default, rust_type, read) = match (
        key(m, "default_value"),
        text("default_computed"),
        text("default_absent"),
    ) {
        (Some(v), None, None) => (
            format!("ParamDefault::Value({})", rust_str(&default_text(name, kind_text, v))),
            rust_type,
            read,
        ),
        (None, Some(t), None) => (format!("ParamDefault::Computed({})", rust_str(&t)), rust_type, read),
        (None, None, Some(t)) if kind_text == "string_array" => (
            format!("ParamDefault::Absent({})", rust_str(&t)),
            "Option<Vec<String>>",
            "read_opt_strings",
        ),
        (None, None, Some(_)) => fail(format!("`{name}`: default_absent is for string arrays only")),
        _ => fail(format!(
            "`{name}`: exactly one of default_value, default_computed, default_absent"
        )),
    };
    let validations = match key(m, "validation") {
        None => Vec::new(),
        Some(Value::Mapping(v)) => v
            .iter()
            .map(|(r, args)| validation(name, r.as_str().unwrap_or_default(), args))
            .collect(),
        Some(_) => fail(format!("`{name}`: validation must be a mapping")),
    };
    Param {
        name: name.to_string(),
        kind,
        rust_type,
        read,
        default,
        read_only: key(m, "read_only").and_then(Value::as_bool).unwrap_or(false),
        description: text("description").unwrap_or_else(|| fail(format!("`{name}`: no description"))),
        additional: text("additional_constraints").unwrap_or_default(),
        validations,
    }
}

/// Parameters in file order; a mapping with `type` is a parameter, any other a namespace.
fn flatten(prefix: &str, m: &Mapping, out: &mut Vec<Param>) {
    for (k, v) in m {
        let k = k
            .as_str()
            .unwrap_or_else(|| fail(format!("non-string key under `{prefix}`")));
        // generate_parameter_library's `__map_<names>`: one parameter per name of the
        // string array <names>; the schema writes the segment as `<joint>`
        let segment = match k.strip_prefix("__map_") {
            Some("joint_names") => "<joint>",
            Some(other) => fail(format!(
                "`{prefix}`: __map_{other}: only __map_joint_names is supported"
            )),
            None => k,
        };
        let name = if prefix.is_empty() {
            segment.to_string()
        } else {
            format!("{prefix}.{segment}")
        };
        match v {
            Value::Mapping(inner) if key(inner, "type").is_some() => out.push(param(&name, inner)),
            Value::Mapping(inner) => flatten(&name, inner, out),
            _ => fail(format!("`{name}`: neither a parameter nor a namespace")),
        }
    }
}

fn generate(node: &str, source: &str, params: &[Param]) -> String {
    let mut s = format!("// Generated by build.rs from {source}: do not edit.\n\n");
    let _ = writeln!(s, "/// `{node}`'s parameters, from `{source}`.");
    let _ = writeln!(s, "pub static SCHEMA: Schema = Schema {{");
    let _ = writeln!(
        s,
        "    node: {},\n    source: {},\n    params: &[",
        rust_str(node),
        rust_str(source)
    );
    for p in params {
        let _ = writeln!(
            s,
            "        ParamSpec {{\n            name: {},\n            kind: ParamKind::{},\n            default: {},\n            read_only: {},\n            description: {},\n            additional_constraints: {},\n            validations: &[{}],\n        }},",
            rust_str(&p.name),
            p.kind,
            p.default,
            p.read_only,
            rust_str(&p.description),
            rust_str(&p.additional),
            p.validations.join(", ")
        );
    }
    let _ = writeln!(s, "    ],\n}};\n");
    let _ = writeln!(
        s,
        "/// `{node}`'s parameters, typed and validated one by one (the rules of `{source}`)."
    );
    let _ = writeln!(s, "#[derive(Clone, Debug, PartialEq)]\npub struct Params {{");
    // one field per parameter; the per-joint ones (`<joint>`) are read by the node, which
    // knows the joint names
    let fields: Vec<(usize, &Param)> = params
        .iter()
        .enumerate()
        .filter(|(_, p)| !p.name.contains('<'))
        .collect();
    for (_, p) in &fields {
        let _ = writeln!(s, "    /// `{}`: {}", p.name, p.description.replace('\n', " "));
        let _ = writeln!(s, "    pub {}: {},", p.name.replace('.', "_"), p.rust_type);
    }
    let _ = writeln!(s, "}}\n");
    let _ = writeln!(s, "impl Params {{");
    let _ = writeln!(
        s,
        "    /// Read every parameter from `map`, in the file's order: type, then each rule; the\n    /// first value refused is the error."
    );
    let _ = writeln!(s, "    pub fn from_map(map: &ParamMap) -> Result<Self, ParamError> {{");
    let _ = writeln!(s, "        let p = SCHEMA.params;\n        Ok(Self {{");
    for (i, p) in &fields {
        let _ = writeln!(s, "            {}: p[{i}].{}(map)?,", p.name.replace('.', "_"), p.read);
    }
    let _ = writeln!(s, "        }})\n    }}\n}}");
    s
}

fn main() {
    let out = std::env::var("OUT_DIR").expect("OUT_DIR");
    for node in NODES {
        let source = format!("src/params/{node}.yaml");
        println!("cargo:rerun-if-changed={source}");
        let text = std::fs::read_to_string(&source).unwrap_or_else(|e| fail(format!("{source}: {e}")));
        let mut doc: Value = serde_yaml::from_str(&text).unwrap_or_else(|e| fail(format!("{source}: {e}")));
        doc.apply_merge().unwrap_or_else(|e| fail(format!("{source}: {e}")));
        apply_merge_deep(&mut doc);
        let root = match &doc {
            Value::Mapping(m) => match key(m, node) {
                Some(Value::Mapping(r)) => r.clone(),
                _ => fail(format!("{source}: no top-level `{node}:`")),
            },
            _ => fail(format!("{source}: not a mapping")),
        };
        let mut params = Vec::new();
        flatten("", &root, &mut params);
        let code = generate(node, &source, &params);
        std::fs::write(Path::new(&out).join(format!("params_{node}.rs")), code)
            .unwrap_or_else(|e| fail(format!("writing {node}: {e}")));
    }
    println!("cargo:rerun-if-changed=build.rs");
}

/// `<<:` merge keys at every depth (serde_yaml's `apply_merge` does one level).
fn apply_merge_deep(v: &mut Value) {
    if let Value::Mapping(m) = v {
        for (_, inner) in m.iter_mut() {
            let _ = inner.apply_merge();
            apply_merge_deep(inner);
        }
    }
}
