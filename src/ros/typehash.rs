//! ROS 2 type description hashes (`RIHS01_<sha256>`, REP-2011), as `rosidl` computes them.
//!
//! `rosidl_generator_type_description` hashes the JSON of the type's
//! `type_description_interfaces/TypeDescription`: the type's own `IndividualTypeDescription`
//! (`type_name`, and per field `name` and `type` = {`type_id`, `capacity`, `string_capacity`,
//! `nested_type_name`}) plus every type it refers to, directly or not, sorted by type name,
//! each once. Default values are dropped before hashing and constants are not part of the
//! description. The JSON is Python's `json.dumps(..., separators=(', ', ': '))`, keys in
//! the order above; the hash is SHA-256 of its UTF-8 bytes.
//!
//! Field type ids are those of `type_description_interfaces/msg/FieldType`: a base id
//! (nested 1, int8 2, uint8 3, …, string 17, bounded string 21) plus 48 for a fixed array,
//! 96 for a bounded sequence, 144 for an unbounded sequence. `.msg` `char` is `uint8` and
//! `byte` is `byte` (as `rosidl_adapter` maps them to IDL).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use sha2::{Digest, Sha256};

use crate::ros::msgs::{find_message, MessageInfo};

/// A field type as `type_description_interfaces/FieldType` describes it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldType {
    pub type_id: u8,
    pub capacity: u64,
    pub string_capacity: u64,
    /// `pkg/msg/Name` for nested types, else empty.
    pub nested_type_name: String,
}

/// Why a type has no hash here.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum TypeHashError {
    #[error("unknown message type `{0}`")]
    UnknownType(String),
    #[error("field `{field}` of `{ty}`: cannot parse type `{text}`")]
    BadField { ty: String, field: String, text: String },
}

const NESTED: u8 = 1;
const BOUNDED_STRING: u8 = 21;
const STRING: u8 = 17;
const ARRAY_OFFSET: u8 = 48;
const BOUNDED_SEQUENCE_OFFSET: u8 = 96;
const UNBOUNDED_SEQUENCE_OFFSET: u8 = 144;

fn primitive_id(name: &str) -> Option<u8> {
    Some(match name {
        "int8" => 2,
        "uint8" | "char" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        "byte" => 16,
        "string" => STRING,
        "wstring" => 18,
        _ => return None,
    })
}

/// Parse a `.msg` field type text (`float64[]`, `string<=8[3]`, `std_msgs/Header`, …;
/// nested types already package-qualified, as in [`MessageInfo::fields`]).
pub fn parse_field_type(text: &str) -> Option<FieldType> {
    let text = text.trim();
    // array suffix
    let (base, array) = match text.find('[') {
        Some(i) => {
            let suffix = text[i..].strip_prefix('[')?.strip_suffix(']')?;
            (&text[..i], Some(suffix))
        }
        None => (text, None),
    };
    let (offset, capacity) = match array {
        None => (0u8, 0u64),
        Some("") => (UNBOUNDED_SEQUENCE_OFFSET, 0),
        Some(s) => match s.strip_prefix("<=") {
            Some(n) => (BOUNDED_SEQUENCE_OFFSET, n.trim().parse().ok()?),
            None => (ARRAY_OFFSET, s.trim().parse().ok()?),
        },
    };
    let (base_id, string_capacity, nested) = if let Some(bound) = base.strip_prefix("string<=") {
        (BOUNDED_STRING, bound.trim().parse().ok()?, String::new())
    } else if let Some(bound) = base.strip_prefix("wstring<=") {
        (BOUNDED_STRING + 1, bound.trim().parse().ok()?, String::new())
    } else if let Some(id) = primitive_id(base) {
        (id, 0, String::new())
    } else {
        let (pkg, name) = base.split_once('/')?;
        if pkg.is_empty() || name.is_empty() || name.contains('/') {
            return None;
        }
        (NESTED, 0, format!("{pkg}/msg/{name}"))
    };
    Some(FieldType {
        type_id: base_id + offset,
        capacity,
        string_capacity,
        nested_type_name: nested,
    })
}

/// One field of a type description, as rosidl's JSON has it (REP-2011).
pub fn field_json(name: &str, ft: &FieldType, out: &mut String) {
    let _ = write!(
        out,
        "{{\"name\": \"{name}\", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": \"{}\"}}}}",
        ft.type_id, ft.capacity, ft.string_capacity, ft.nested_type_name
    );
}

fn individual_json(info: &MessageInfo, out: &mut String, deps: &mut Vec<String>) -> Result<(), TypeHashError> {
    let ty = info.ros_type();
    let _ = write!(out, "{{\"type_name\": \"{ty}\", \"fields\": [");
    for (i, (name, text)) in info.fields.iter().enumerate() {
        let ft = parse_field_type(text).ok_or_else(|| TypeHashError::BadField {
            ty: ty.clone(),
            field: name.to_string(),
            text: text.to_string(),
        })?;
        if i > 0 {
            out.push_str(", ");
        }
        field_json(name, &ft, out);
        if !ft.nested_type_name.is_empty() {
            deps.push(ft.nested_type_name);
        }
    }
    out.push_str("]}");
    Ok(())
}

/// The JSON `rosidl` hashes for `ros_type` (`pkg/msg/Name` or `pkg/Name`).
pub fn type_description_json(ros_type: &str) -> Result<String, TypeHashError> {
    let root = find_message(ros_type).ok_or_else(|| TypeHashError::UnknownType(ros_type.to_string()))?;
    let mut out = String::from("{\"type_description\": ");
    let mut pending = Vec::new();
    individual_json(root, &mut out, &mut pending)?;
    // every referenced type once, sorted by name
    let mut referenced: BTreeMap<String, String> = BTreeMap::new();
    while let Some(dep) = pending.pop() {
        if referenced.contains_key(&dep) {
            continue;
        }
        let info = find_message(&dep).ok_or_else(|| TypeHashError::UnknownType(dep.clone()))?;
        let mut json = String::new();
        individual_json(info, &mut json, &mut pending)?;
        referenced.insert(dep, json);
    }
    out.push_str(", \"referenced_type_descriptions\": [");
    for (i, json) in referenced.values().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str(json);
    }
    out.push_str("]}");
    Ok(out)
}

/// `RIHS01_<64 hex digits>` of `ros_type`.
pub fn type_hash(ros_type: &str) -> Result<String, TypeHashError> {
    Ok(rihs01(&type_description_json(ros_type)?))
}

/// `RIHS01_` and the SHA-256 of a type description's JSON, in lower-case hex.
pub fn rihs01(json: &str) -> String {
    let digest = Sha256::digest(json.as_bytes());
    let mut s = String::with_capacity(7 + 64);
    s.push_str("RIHS01_");
    for b in digest {
        let _ = write!(s, "{b:02x}");
    }
    s
}
