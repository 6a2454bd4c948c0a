//! A small YAML tree and an emitter that writes block YAML the way yaml-cpp's
//! `YAML::Emitter` does for rosbag2's metadata: two-space indentation, sequences indented
//! under their key (`key:\n  - item`), a map inside a sequence item starting on the dash
//! line, empty sequences as `[]` on the line after the key, empty strings as `""`, null
//! as `~`, and no newline after the last line.

/// A YAML value; scalars are kept as the text to emit.
#[derive(Clone, Debug, PartialEq)]
pub enum Yaml {
    Scalar(String),
    Map(Vec<(String, Yaml)>),
    Seq(Vec<Yaml>),
}

impl Yaml {
    /// A string scalar, quoted when a plain scalar would not read back as the same string.
    pub fn str(s: &str) -> Yaml {
        Yaml::Scalar(quote_if_needed(s))
    }

    pub fn int<T: std::fmt::Display>(v: T) -> Yaml {
        Yaml::Scalar(v.to_string())
    }

    pub fn bool(v: bool) -> Yaml {
        Yaml::Scalar(if v { "true" } else { "false" }.to_string())
    }

    pub fn null() -> Yaml {
        Yaml::Scalar("~".to_string())
    }

    /// A map from `(key, value)` pairs, order kept.
    pub fn map<I: IntoIterator<Item = (&'static str, Yaml)>>(entries: I) -> Yaml {
        Yaml::Map(entries.into_iter().map(|(k, v)| (k.to_string(), v)).collect())
    }

    /// From a parsed `serde_yaml` value (mapping order kept).
    pub fn from_value(v: &serde_yaml::Value) -> Yaml {
        use serde_yaml::Value as V;
        match v {
            V::Null => Yaml::null(),
            V::Bool(b) => Yaml::bool(*b),
            V::Number(n) => Yaml::Scalar(n.to_string()),
            V::String(s) => Yaml::str(s),
            V::Sequence(items) => Yaml::Seq(items.iter().map(Yaml::from_value).collect()),
            V::Mapping(m) => Yaml::Map(
                m.iter()
                    .map(|(k, v)| {
                        let key = match k {
                            V::String(s) => s.clone(),
                            other => serde_yaml::to_string(other).unwrap_or_default().trim().to_string(),
                        };
                        (key, Yaml::from_value(v))
                    })
                    .collect(),
            ),
            V::Tagged(t) => Yaml::from_value(&t.value),
        }
    }

    /// The emitted text (no trailing newline).
    pub fn emit(&self) -> String {
        let mut lines = Vec::new();
        match self {
            Yaml::Scalar(s) => lines.push(s.clone()),
            Yaml::Map(m) if m.is_empty() => lines.push("{}".into()),
            Yaml::Seq(s) if s.is_empty() => lines.push("[]".into()),
            Yaml::Map(m) => emit_map(m, 0, &mut lines),
            Yaml::Seq(s) => emit_seq(s, 0, &mut lines),
        }
        lines.join("\n")
    }
}

fn pad(n: usize) -> String {
    " ".repeat(n)
}

fn emit_map(entries: &[(String, Yaml)], indent: usize, lines: &mut Vec<String>) {
    for (k, v) in entries {
        let key = quote_if_needed(k);
        match v {
            Yaml::Scalar(s) => lines.push(format!("{}{key}: {s}", pad(indent))),
            Yaml::Map(m) if m.is_empty() => {
                lines.push(format!("{}{key}:", pad(indent)));
                lines.push(format!("{}{{}}", pad(indent + 2)));
            }
            Yaml::Seq(s) if s.is_empty() => {
                lines.push(format!("{}{key}:", pad(indent)));
                lines.push(format!("{}[]", pad(indent + 2)));
            }
            Yaml::Map(m) => {
                lines.push(format!("{}{key}:", pad(indent)));
                emit_map(m, indent + 2, lines);
            }
            Yaml::Seq(s) => {
                lines.push(format!("{}{key}:", pad(indent)));
                emit_seq(s, indent + 2, lines);
            }
        }
    }
}

fn emit_seq(items: &[Yaml], indent: usize, lines: &mut Vec<String>) {
    for item in items {
        match item {
            Yaml::Scalar(s) => lines.push(format!("{}- {s}", pad(indent))),
            Yaml::Map(m) if m.is_empty() => lines.push(format!("{}- {{}}", pad(indent))),
            Yaml::Seq(s) if s.is_empty() => lines.push(format!("{}- []", pad(indent))),
            Yaml::Map(m) => {
                let start = lines.len();
                emit_map(m, indent + 2, lines);
                lines[start] = format!("{}- {}", pad(indent), &lines[start][indent + 2..]);
            }
            Yaml::Seq(s) => {
                let start = lines.len();
                emit_seq(s, indent + 2, lines);
                lines[start] = format!("{}- {}", pad(indent), &lines[start][indent + 2..]);
            }
        }
    }
}

/// `s` as a plain scalar if that reads back as the string `s`, else double-quoted.
pub fn quote_if_needed(s: &str) -> String {
    let plain_ok = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '/' | '.' | '-' | '~' | '+' | '='))
        && !s.starts_with(['-', '.', '~', '+', '='])
        && !looks_special(s);
    if plain_ok {
        return s.to_string();
    }
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\x{:02x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// Words and numbers YAML would not read as a string.
fn looks_special(s: &str) -> bool {
    let l = s.to_ascii_lowercase();
    matches!(
        l.as_str(),
        "null" | "true" | "false" | "yes" | "no" | "on" | "off" | "y" | "n" | ".nan" | ".inf"
    ) || s.parse::<f64>().is_ok()
        || s.starts_with("0x")
        || s.starts_with("0o")
}
