//! The one parameter value type of the crate ([`ParamValue`]), the flat map of a node's
//! parameters ([`ParamMap`]) and the typing of a `-p NAME:=VALUE` text as `rcl` types it
//! ([`ParamValue::parse`]). Pure: no I/O.

use std::collections::BTreeMap;
use std::fmt;

/// A ROS 2 parameter value (the types a parameter YAML can hold).
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

impl ParamValue {
    /// ROS's type name (for messages).
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "bool",
            ParamValue::Integer(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::String(_) => "string",
            ParamValue::BoolArray(_) => "bool array",
            ParamValue::IntegerArray(_) => "integer array",
            ParamValue::DoubleArray(_) => "double array",
            ParamValue::StringArray(_) => "string array",
        }
    }
}

/// Flat parameter map: dotted name → value.
pub type ParamMap = BTreeMap<String, ParamValue>;

#[derive(Debug, Clone, PartialEq)]
enum Scalar {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
}

impl Scalar {
    fn kind(&self) -> &'static str {
        match self {
            Scalar::Bool(_) => "bool",
            Scalar::Integer(_) => "integer",
            Scalar::Double(_) => "double",
            Scalar::String(_) => "string",
        }
    }
}

const TRUE_WORDS: &[&str] = &["Y", "y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"];
const FALSE_WORDS: &[&str] = &[
    "N", "n", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF",
];
const YAML_SPECIAL_FLOATS: &[(&str, f64)] = &[
    (".nan", f64::NAN),
    (".NaN", f64::NAN),
    (".NAN", f64::NAN),
    (".inf", f64::INFINITY),
    (".Inf", f64::INFINITY),
    (".INF", f64::INFINITY),
    ("+.inf", f64::INFINITY),
    ("+.Inf", f64::INFINITY),
    ("+.INF", f64::INFINITY),
    ("-.inf", f64::NEG_INFINITY),
    ("-.Inf", f64::NEG_INFINITY),
    ("-.INF", f64::NEG_INFINITY),
];

/// C `strtol(s, &end, 0)` consuming all of `s`: decimal, `0x` hex, leading-`0` octal;
/// `None` on overflow or trailing characters.
fn c_strtol_full(s: &str) -> Option<i64> {
    let (neg, body) = match s.as_bytes().first()? {
        b'-' => (true, &s[1..]),
        b'+' => (false, &s[1..]),
        _ => (false, s),
    };
    let (radix, digits) = if let Some(h) = body.strip_prefix("0x").or(body.strip_prefix("0X")) {
        (16, h)
    } else if body.len() > 1 && body.starts_with('0') {
        (8, &body[1..])
    } else {
        (10, body)
    };
    if digits.is_empty() || !digits.chars().all(|c| c.is_digit(radix)) {
        return None;
    }
    let magnitude = u128::from_str_radix(digits, radix).ok()?;
    let value = if neg { -(magnitude as i128) } else { magnitude as i128 };
    i64::try_from(value).ok()
}

/// C `strtod` consuming all of `s` (decimal forms, `inf`, `infinity`, `nan`), plus
/// YAML's `.inf` / `.nan` spellings, as `rcl` accepts them.
fn c_strtod_full(s: &str) -> Option<f64> {
    if let Some((_, v)) = YAML_SPECIAL_FLOATS.iter().find(|(k, _)| *k == s) {
        return Some(*v);
    }
    // Rust's float grammar is C's decimal grammar (no hex floats, no `nan(...)`).
    if !s
        .bytes()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, b'+' | b'-' | b'.'))
    {
        return None;
    }
    s.parse::<f64>().ok()
}

fn unquote(s: &str) -> Result<Option<String>, String> {
    let bytes = s.as_bytes();
    let Some(&q) = bytes.first() else {
        return Ok(None);
    };
    if q != b'"' && q != b'\'' {
        return Ok(None);
    }
    if s.len() < 2 || *bytes.last().unwrap() != q {
        return Err(format!("unterminated quoted string {s}"));
    }
    let inner = &s[1..s.len() - 1];
    let mut out = String::with_capacity(inner.len());
    let mut chars = inner.chars().peekable();
    while let Some(c) = chars.next() {
        if q == b'\'' {
            if c == '\'' {
                if chars.peek() == Some(&'\'') {
                    chars.next();
                    out.push('\'');
                } else {
                    return Err(format!("stray ' inside {s} (write '' for a quote)"));
                }
            } else {
                out.push(c);
            }
        } else if c == '\\' {
            let e = chars.next().ok_or_else(|| format!("dangling \\ in {s}"))?;
            out.push(match e {
                '\\' => '\\',
                '"' => '"',
                '/' => '/',
                'n' => '\n',
                't' => '\t',
                'r' => '\r',
                '0' => '\0',
                ' ' => ' ',
                other => return Err(format!("unsupported escape \\{other} in {s}")),
            });
        } else if c == '"' {
            return Err(format!("stray \" inside {s} (write \\\")"));
        } else {
            out.push(c);
        }
    }
    Ok(Some(out))
}

fn parse_scalar(raw: &str) -> Result<Scalar, String> {
    let s = raw.trim();
    if let Some(unquoted) = unquote(s)? {
        return Ok(Scalar::String(unquoted));
    }
    // A plain YAML scalar ends at ` #` (a comment).
    let s = match s.find(" #") {
        Some(i) => s[..i].trim_end(),
        None => s,
    };
    if s.is_empty() {
        return Err("empty value (write \"\" or '' for an empty string)".into());
    }
    if s.contains(": ") || s.ends_with(':') {
        return Err(format!("`{s}` reads as a YAML mapping; quote it to make it a string"));
    }
    if TRUE_WORDS.contains(&s) {
        return Ok(Scalar::Bool(true));
    }
    if FALSE_WORDS.contains(&s) {
        return Ok(Scalar::Bool(false));
    }
    if let Some(i) = c_strtol_full(s) {
        return Ok(Scalar::Integer(i));
    }
    if let Some(d) = c_strtod_full(s) {
        return Ok(Scalar::Double(d));
    }
    Ok(Scalar::String(s.to_string()))
}

/// Split a flow sequence body at commas outside quotes.
fn split_flow_items(body: &str) -> Result<Vec<&str>, String> {
    let mut items = Vec::new();
    let mut quote: Option<char> = None;
    let mut escaped = false;
    let mut start = 0;
    for (i, c) in body.char_indices() {
        if escaped {
            escaped = false;
            continue;
        }
        match (quote, c) {
            (Some('"'), '\\') => escaped = true,
            (Some(q), c) if c == q => quote = None,
            (None, '"') | (None, '\'') => quote = Some(c),
            (None, '[') | (None, ']') | (None, '{') | (None, '}') => {
                return Err("nested arrays or mappings are not parameter values".into())
            }
            (None, ',') => {
                items.push(&body[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    if quote.is_some() {
        return Err("unterminated quoted string in array".into());
    }
    items.push(&body[start..]);
    // YAML allows one trailing comma: `[1, 2,]`.
    if items.len() > 1 && items.last().is_some_and(|s| s.trim().is_empty()) {
        items.pop();
    }
    Ok(items)
}

impl ParamValue {
    /// Type a `-p` value as `rcl` does (`rcl_yaml_param_parser`): quoted → string;
    /// `true`/`false`/`yes`/`no`/`on`/`off`/`y`/`n` (and capitalised forms) → bool; a C
    /// integer (`42`, `-7`, `0x1F`, `010` = 8) → integer; a C double or YAML `.inf`/`.nan`
    /// → double; anything else → string. `[a, b, …]` → an array whose elements must all
    /// have one type (`[1, 2.5]` is refused, write `[1.0, 2.5]`); `[]` is refused (it has
    /// no element type).
    pub fn parse(value: &str) -> Result<ParamValue, String> {
        let v = value.trim();
        if v.starts_with('{') {
            return Err(format!("`{v}`: a mapping is not a parameter value"));
        }
        if let Some(rest) = v.strip_prefix('[') {
            let body = rest
                .strip_suffix(']')
                .ok_or_else(|| format!("`{v}`: array without closing `]`"))?;
            if body.trim().is_empty() {
                return Err(format!(
                    "`{v}`: an empty array has no element type; ROS 2 cannot type it"
                ));
            }
            let mut scalars = Vec::new();
            for item in split_flow_items(body).map_err(|e| format!("`{v}`: {e}"))? {
                if item.trim().is_empty() {
                    return Err(format!("`{v}`: empty array element"));
                }
                scalars.push(parse_scalar(item).map_err(|e| format!("`{v}`: {e}"))?);
            }
            let first = scalars[0].kind();
            if let Some(bad) = scalars.iter().find(|s| s.kind() != first) {
                return Err(format!(
                    "`{v}`: array elements must all have one type, found {first} and {} \
                     (write 1.0, not 1, in a double array)",
                    bad.kind()
                ));
            }
            let out = match scalars[0] {
                Scalar::Bool(_) => {
                    ParamValue::BoolArray(scalars.iter().map(|s| matches!(s, Scalar::Bool(true))).collect())
                }
                Scalar::Integer(_) => ParamValue::IntegerArray(
                    scalars
                        .iter()
                        .map(|s| match s {
                            Scalar::Integer(i) => *i,
                            _ => 0,
                        })
                        .collect(),
                ),
                Scalar::Double(_) => ParamValue::DoubleArray(
                    scalars
                        .iter()
                        .map(|s| match s {
                            Scalar::Double(d) => *d,
                            _ => 0.0,
                        })
                        .collect(),
                ),
                Scalar::String(_) => ParamValue::StringArray(
                    scalars
                        .into_iter()
                        .map(|s| match s {
                            Scalar::String(t) => t,
                            _ => String::new(),
                        })
                        .collect(),
                ),
            };
            return Ok(out);
        }
        Ok(match parse_scalar(v)? {
            Scalar::Bool(b) => ParamValue::Bool(b),
            Scalar::Integer(i) => ParamValue::Integer(i),
            Scalar::Double(d) => ParamValue::Double(d),
            Scalar::String(s) => ParamValue::String(s),
        })
    }

    pub fn as_bool(&self) -> Option<bool> {
        match self {
            ParamValue::Bool(b) => Some(*b),
            _ => None,
        }
    }

    pub fn as_i64(&self) -> Option<i64> {
        match self {
            ParamValue::Integer(i) => Some(*i),
            _ => None,
        }
    }

    /// A double, or an integer widened to one (`-p kp:=12` means 12.0 to a gain).
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            ParamValue::Double(d) => Some(*d),
            ParamValue::Integer(i) => Some(*i as f64),
            _ => None,
        }
    }

    pub fn as_str(&self) -> Option<&str> {
        match self {
            ParamValue::String(s) => Some(s),
            _ => None,
        }
    }

    /// A double array, or an integer array widened to one.
    pub fn as_f64_array(&self) -> Option<Vec<f64>> {
        match self {
            ParamValue::DoubleArray(v) => Some(v.clone()),
            ParamValue::IntegerArray(v) => Some(v.iter().map(|&i| i as f64).collect()),
            _ => None,
        }
    }

    pub fn as_string_array(&self) -> Option<&[String]> {
        match self {
            ParamValue::StringArray(v) => Some(v),
            _ => None,
        }
    }

    /// The value as YAML (for merging into a parameters file structure).
    pub fn to_yaml(&self) -> serde_yaml::Value {
        use serde_yaml::Value;
        let f = |d: f64| Value::Number(d.into());
        match self {
            ParamValue::Bool(b) => Value::Bool(*b),
            ParamValue::Integer(i) => Value::Number((*i).into()),
            ParamValue::Double(d) => f(*d),
            ParamValue::String(s) => Value::String(s.clone()),
            ParamValue::BoolArray(v) => Value::Sequence(v.iter().map(|b| Value::Bool(*b)).collect()),
            ParamValue::IntegerArray(v) => Value::Sequence(v.iter().map(|i| Value::Number((*i).into())).collect()),
            ParamValue::DoubleArray(v) => Value::Sequence(v.iter().map(|d| f(*d)).collect()),
            ParamValue::StringArray(v) => Value::Sequence(v.iter().map(|s| Value::String(s.clone())).collect()),
        }
    }
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn list<T: fmt::Debug>(f: &mut fmt::Formatter<'_>, v: &[T]) -> fmt::Result {
            write!(f, "{v:?}")
        }
        match self {
            ParamValue::Bool(b) => write!(f, "{b}"),
            ParamValue::Integer(i) => write!(f, "{i}"),
            ParamValue::Double(d) => write!(f, "{d:?}"),
            ParamValue::String(s) => write!(f, "{s:?}"),
            ParamValue::BoolArray(v) => list(f, v),
            ParamValue::IntegerArray(v) => list(f, v),
            ParamValue::DoubleArray(v) => list(f, v),
            ParamValue::StringArray(v) => list(f, v),
        }
    }
}
