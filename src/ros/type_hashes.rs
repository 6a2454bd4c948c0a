//! ROS 2 type hashes (RIHS01) for every DDS type the nodes put on the bus, and their
//! announcement in the endpoints' USER_DATA QoS.
//!
//! Jazzy endpoints carry `typehash=RIHS01_<64 hex>;` in USER_DATA (`rmw_dds_common`'s
//! `encode_type_hash_for_user_data_qos`); `rmw_cyclonedds_cpp` warns about every remote
//! endpoint without one, and `ros2 topic info -v` shows the hash. A topic endpoint carries
//! its message type's hash; a service's request topic carries the hash of
//! `pkg/srv/Name_Request`, its reply topic that of `pkg/srv/Name_Response` (what rclpy's own
//! service endpoints announce under both RMWs, seen through the rclpy graph API).
//!
//! The hashes come from the vendored definitions under `msgs/` (one source of truth):
//! messages known to [`crate::ros::msgs`] are hashed by [`super::typehash`]; the
//! types only ros2-client's internals and the parameter services use (`rcl_interfaces`
//! parameter types, `rmw_dds_common` discovery info, `service_msgs`) are parsed here from
//! their `.msg`/`.srv` text. A service's description is the one `rosidl` synthesises:
//! `Name_Request`, `Name_Response`, `Name_Event` (`info: service_msgs/ServiceEventInfo`,
//! `request: Name_Request[<=1]`, `response: Name_Response[<=1]`) and `Name` itself
//! (`request_message`, `response_message`, `event_message`).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::typehash::{field_json, parse_field_type, type_hash as message_type_hash, FieldType, TypeHashError};
use crate::ros::msgs::ALL_MESSAGES;

/// `(package, name, .msg text)` of the messages hashed from their text here.
const EXTRA_MESSAGES: &[(&str, &str, &str)] = &[
    (
        "rcl_interfaces",
        "FloatingPointRange",
        include_str!("../../msgs/ros2_std/rcl_interfaces/msg/FloatingPointRange.msg"),
    ),
    (
        "rcl_interfaces",
        "IntegerRange",
        include_str!("../../msgs/ros2_std/rcl_interfaces/msg/IntegerRange.msg"),
    ),
    (
        "rcl_interfaces",
        "ListParametersResult",
        include_str!("../../msgs/ros2_std/rcl_interfaces/msg/ListParametersResult.msg"),
    ),
    (
        "rcl_interfaces",
        "Parameter",
        include_str!("../../msgs/ros2_std/rcl_interfaces/msg/Parameter.msg"),
    ),
    (
        "rcl_interfaces",
        "ParameterDescriptor",
        include_str!("../../msgs/ros2_std/rcl_interfaces/msg/ParameterDescriptor.msg"),
    ),
    (
        "rcl_interfaces",
        "ParameterEvent",
        include_str!("../../msgs/ros2_std/rcl_interfaces/msg/ParameterEvent.msg"),
    ),
    (
        "rcl_interfaces",
        "ParameterType",
        include_str!("../../msgs/ros2_std/rcl_interfaces/msg/ParameterType.msg"),
    ),
    (
        "rcl_interfaces",
        "ParameterValue",
        include_str!("../../msgs/ros2_std/rcl_interfaces/msg/ParameterValue.msg"),
    ),
    (
        "rcl_interfaces",
        "SetParametersResult",
        include_str!("../../msgs/ros2_std/rcl_interfaces/msg/SetParametersResult.msg"),
    ),
    (
        "rmw_dds_common",
        "Gid",
        include_str!("../../msgs/ros2_std/rmw_dds_common/msg/Gid.msg"),
    ),
    (
        "rmw_dds_common",
        "NodeEntitiesInfo",
        include_str!("../../msgs/ros2_std/rmw_dds_common/msg/NodeEntitiesInfo.msg"),
    ),
    (
        "rmw_dds_common",
        "ParticipantEntitiesInfo",
        include_str!("../../msgs/ros2_std/rmw_dds_common/msg/ParticipantEntitiesInfo.msg"),
    ),
    (
        "service_msgs",
        "ServiceEventInfo",
        include_str!("../../msgs/ros2_std/service_msgs/msg/ServiceEventInfo.msg"),
    ),
];

/// `(package, name, .srv text)` of the services the nodes serve.
pub const SERVICES: &[(&str, &str, &str)] = &[
    (
        "rcl_interfaces",
        "DescribeParameters",
        include_str!("../../msgs/ros2_std/rcl_interfaces/srv/DescribeParameters.srv"),
    ),
    (
        "rcl_interfaces",
        "GetParameterTypes",
        include_str!("../../msgs/ros2_std/rcl_interfaces/srv/GetParameterTypes.srv"),
    ),
    (
        "rcl_interfaces",
        "GetParameters",
        include_str!("../../msgs/ros2_std/rcl_interfaces/srv/GetParameters.srv"),
    ),
    (
        "rcl_interfaces",
        "ListParameters",
        include_str!("../../msgs/ros2_std/rcl_interfaces/srv/ListParameters.srv"),
    ),
    (
        "rcl_interfaces",
        "SetParameters",
        include_str!("../../msgs/ros2_std/rcl_interfaces/srv/SetParameters.srv"),
    ),
    (
        "rcl_interfaces",
        "SetParametersAtomically",
        include_str!("../../msgs/ros2_std/rcl_interfaces/srv/SetParametersAtomically.srv"),
    ),
    (
        "lifecycle_msgs",
        "ChangeState",
        include_str!("../../msgs/ros2_std/lifecycle_msgs/srv/ChangeState.srv"),
    ),
    (
        "lifecycle_msgs",
        "GetAvailableStates",
        include_str!("../../msgs/ros2_std/lifecycle_msgs/srv/GetAvailableStates.srv"),
    ),
    (
        "lifecycle_msgs",
        "GetAvailableTransitions",
        include_str!("../../msgs/ros2_std/lifecycle_msgs/srv/GetAvailableTransitions.srv"),
    ),
    (
        "lifecycle_msgs",
        "GetState",
        include_str!("../../msgs/ros2_std/lifecycle_msgs/srv/GetState.srv"),
    ),
    (
        "action_msgs",
        "CancelGoal",
        include_str!("../../msgs/ros2_std/action_msgs/srv/CancelGoal.srv"),
    ),
];

/// `(package, name, .action text)` of the actions the nodes serve.
pub const ACTIONS: &[(&str, &str, &str)] = &[(
    "control_msgs",
    "FollowJointTrajectory",
    include_str!("../../msgs/ros2_std/control_msgs/action/FollowJointTrajectory.action"),
)];

/// The DDS types of an action's endpoints, as `(suffix of pkg/action/Name, DDS suffix)`:
/// the three services' requests and replies and the feedback topic (the status topic is
/// `action_msgs/GoalStatusArray`, the cancel service `action_msgs/srv/CancelGoal`).
pub const ACTION_ENDPOINT_TYPES: [&str; 5] = [
    "SendGoal_Request",
    "SendGoal_Response",
    "GetResult_Request",
    "GetResult_Response",
    "FeedbackMessage",
];

type Fields = Vec<(String, FieldType)>;

/// `msgs/`-relative paths of the `.msg` files hashed from their text here (they have no
/// Rust struct in [`crate::ros::msgs`]).
pub fn hashed_message_paths() -> Vec<String> {
    EXTRA_MESSAGES
        .iter()
        .map(|(pkg, name, _)| format!("ros2_std/{pkg}/msg/{name}.msg"))
        .collect()
}

/// The fields of a `.msg` text in package `pkg`: comments and constants dropped, nested
/// types qualified with their package (`Header` is `std_msgs/Header`); a type with no
/// fields gets rosidl's `uint8 structure_needs_at_least_one_member`.
fn parse_definition(ty: &str, pkg: &str, text: &str) -> Result<Fields, TypeHashError> {
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut tokens = line.split_whitespace();
        let (Some(type_text), Some(name)) = (tokens.next(), tokens.next()) else {
            return Err(TypeHashError::BadField {
                ty: ty.into(),
                field: String::new(),
                text: line.into(),
            });
        };
        // constants: `uint8 NAME=1` or `uint8 NAME = 1`
        if name.contains('=') || tokens.next().is_some_and(|t| t.starts_with('=')) {
            continue;
        }
        let base = type_text.split(['[', '<']).next().unwrap_or("");
        let is_primitive = parse_field_type(base).is_some_and(|f| f.nested_type_name.is_empty());
        let qualified = if is_primitive || base.contains('/') {
            type_text.to_string()
        } else if base == "Header" {
            format!("std_msgs/{type_text}")
        } else {
            format!("{pkg}/{type_text}")
        };
        let ft = parse_field_type(&qualified).ok_or_else(|| TypeHashError::BadField {
            ty: ty.into(),
            field: name.into(),
            text: type_text.into(),
        })?;
        out.push((name.to_string(), ft));
    }
    if out.is_empty() {
        // rosidl gives a type with no fields (constants only) this one member
        out.push((
            "structure_needs_at_least_one_member".to_string(),
            parse_field_type("uint8").expect("uint8 is a primitive"),
        ));
    }
    Ok(out)
}

/// The parts of a `.srv` (two) or `.action` (three) text, split at its `---` lines (an
/// empty part when the text starts with one).
fn sections<'a>(ty: &str, text: &'a str, n: usize) -> Result<Vec<&'a str>, TypeHashError> {
    let mut parts = Vec::new();
    let mut rest = text;
    loop {
        let cut = if rest.starts_with("---") {
            Some((0, 3))
        } else {
            rest.find("\n---").map(|i| (i, i + 4))
        };
        match cut {
            Some((a, b)) if parts.len() + 1 < n => {
                parts.push(&rest[..a]);
                rest = &rest[b..];
            }
            _ => break,
        }
    }
    parts.push(rest);
    if parts.len() != n {
        return Err(TypeHashError::BadField {
            ty: ty.into(),
            field: String::new(),
            text: format!("{} parts separated by `---`, expected {n}", parts.len()),
        });
    }
    Ok(parts)
}

/// A service's synthesised descriptions (rosidl): `T_Request`, `T_Response`, `T_Event` and
/// `T` from the two field lists.
fn insert_service(all: &mut BTreeMap<String, Fields>, ty: &str, req: Fields, resp: Fields) {
    let (rq, rs, ev) = (format!("{ty}_Request"), format!("{ty}_Response"), format!("{ty}_Event"));
    all.insert(rq.clone(), req);
    all.insert(rs.clone(), resp);
    all.insert(
        ev.clone(),
        vec![
            ("info".into(), nested("service_msgs/msg/ServiceEventInfo")),
            ("request".into(), bounded_one(&rq)),
            ("response".into(), bounded_one(&rs)),
        ],
    );
    all.insert(
        ty.to_string(),
        vec![
            ("request_message".into(), nested(&rq)),
            ("response_message".into(), nested(&rs)),
            ("event_message".into(), nested(&ev)),
        ],
    );
}

fn field(name: &str, text: &str) -> (String, FieldType) {
    (
        name.into(),
        parse_field_type(text).expect("a primitive or a pkg/Name type"),
    )
}

/// An action's synthesised descriptions, as rosidl makes them from `pkg/action/Name`:
/// `Name_Goal`, `_Result`, `_Feedback` (the three parts), the services `Name_SendGoal`
/// (`goal_id: UUID, goal` → `accepted: bool, stamp: Time`) and `Name_GetResult`
/// (`goal_id` → `status: int8, result`), `Name_FeedbackMessage` (`goal_id, feedback`) and
/// `Name` itself (`goal, result, feedback, send_goal_service, get_result_service,
/// feedback_message`).
fn insert_action(all: &mut BTreeMap<String, Fields>, pkg: &str, name: &str, text: &str) -> Result<(), TypeHashError> {
    let ty = format!("{pkg}/action/{name}");
    let parts = sections(&ty, text, 3)?;
    let (goal, result, feedback) = (format!("{ty}_Goal"), format!("{ty}_Result"), format!("{ty}_Feedback"));
    for (t, part) in [(&goal, parts[0]), (&result, parts[1]), (&feedback, parts[2])] {
        let fields = parse_definition(t, pkg, part)?;
        all.insert(t.clone(), fields);
    }
    let uuid = || field("goal_id", "unique_identifier_msgs/UUID");
    let (send, get, fb) = (
        format!("{ty}_SendGoal"),
        format!("{ty}_GetResult"),
        format!("{ty}_FeedbackMessage"),
    );
    insert_service(
        all,
        &send,
        vec![uuid(), ("goal".into(), nested(&goal))],
        vec![field("accepted", "bool"), field("stamp", "builtin_interfaces/Time")],
    );
    insert_service(
        all,
        &get,
        vec![uuid()],
        vec![field("status", "int8"), ("result".into(), nested(&result))],
    );
    all.insert(fb.clone(), vec![uuid(), ("feedback".into(), nested(&feedback))]);
    all.insert(
        ty,
        vec![
            ("goal".into(), nested(&goal)),
            ("result".into(), nested(&result)),
            ("feedback".into(), nested(&feedback)),
            ("send_goal_service".into(), nested(&send)),
            ("get_result_service".into(), nested(&get)),
            ("feedback_message".into(), nested(&fb)),
        ],
    );
    Ok(())
}

fn nested(name: &str) -> FieldType {
    FieldType {
        type_id: 1,
        capacity: 0,
        string_capacity: 0,
        nested_type_name: name.to_string(),
    }
}

fn bounded_one(name: &str) -> FieldType {
    FieldType {
        type_id: 1 + 96,
        capacity: 1,
        string_capacity: 0,
        nested_type_name: name.to_string(),
    }
}

/// Every individual type description known here, by `pkg/msg|srv/Name`.
fn descriptions() -> Result<BTreeMap<String, Fields>, TypeHashError> {
    let mut all = BTreeMap::new();
    for m in ALL_MESSAGES {
        let ty = m.ros_type();
        let fields = m
            .fields
            .iter()
            .map(|(n, t)| {
                parse_field_type(t)
                    .map(|ft| (n.to_string(), ft))
                    .ok_or_else(|| TypeHashError::BadField {
                        ty: ty.clone(),
                        field: n.to_string(),
                        text: t.to_string(),
                    })
            })
            .collect::<Result<Fields, _>>()?;
        all.insert(ty, fields);
    }
    for (pkg, name, text) in EXTRA_MESSAGES {
        let ty = format!("{pkg}/msg/{name}");
        let fields = parse_definition(&ty, pkg, text)?;
        all.insert(ty, fields);
    }
    for (pkg, name, text) in SERVICES {
        let ty = format!("{pkg}/srv/{name}");
        let parts = sections(&ty, text, 2)?;
        let req = parse_definition(&format!("{ty}_Request"), pkg, parts[0])?;
        let resp = parse_definition(&format!("{ty}_Response"), pkg, parts[1])?;
        insert_service(&mut all, &ty, req, resp);
    }
    for (pkg, name, text) in ACTIONS {
        insert_action(&mut all, pkg, name, text)?;
    }
    Ok(all)
}

fn individual_json(ty: &str, fields: &Fields, out: &mut String) {
    let _ = write!(out, "{{\"type_name\": \"{ty}\", \"fields\": [");
    for (i, (name, ft)) in fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        field_json(name, ft, out);
    }
    out.push_str("]}");
}

/// `RIHS01_<hex>` of any type known here: `pkg/msg/Name`, `pkg/srv/Name` (the service),
/// the synthesised `pkg/srv/Name_Request|_Response|_Event`, `pkg/action/Name` and its
/// synthesised types (`_Goal`, `_SendGoal_Request`, `_FeedbackMessage`, …).
pub fn ros_type_hash(ros_type: &str) -> Result<String, TypeHashError> {
    let all = descriptions()?;
    hash_in(&all, ros_type)
}

fn hash_in(all: &BTreeMap<String, Fields>, ros_type: &str) -> Result<String, TypeHashError> {
    let root = all
        .get(ros_type)
        .ok_or_else(|| TypeHashError::UnknownType(ros_type.to_string()))?;
    let mut json = String::from("{\"type_description\": ");
    individual_json(ros_type, root, &mut json);
    let mut referenced: BTreeMap<&str, &Fields> = BTreeMap::new();
    let mut pending: Vec<&str> = root
        .iter()
        .filter(|(_, f)| !f.nested_type_name.is_empty())
        .map(|(_, f)| f.nested_type_name.as_str())
        .collect();
    while let Some(dep) = pending.pop() {
        if referenced.contains_key(dep) {
            continue;
        }
        let (key, fields) = all
            .get_key_value(dep)
            .ok_or_else(|| TypeHashError::UnknownType(dep.to_string()))?;
        referenced.insert(key.as_str(), fields);
        pending.extend(
            fields
                .iter()
                .filter(|(_, f)| !f.nested_type_name.is_empty())
                .map(|(_, f)| f.nested_type_name.as_str()),
        );
    }
    json.push_str(", \"referenced_type_descriptions\": [");
    for (i, (ty, fields)) in referenced.iter().enumerate() {
        if i > 0 {
            json.push_str(", ");
        }
        individual_json(ty, fields, &mut json);
    }
    json.push_str("]}");
    Ok(super::typehash::rihs01(&json))
}

/// `(DDS type name, RIHS01 hash)` of every type the nodes and the recorder may create an
/// endpoint for: each message as `pkg::msg::dds_::Name_`, each service's request and
/// reply types `pkg::srv::dds_::Name_Request_` / `_Response_` with the hashes of
/// `pkg/srv/Name_Request` / `pkg/srv/Name_Response`.
pub fn dds_type_hashes() -> Result<Vec<(String, String)>, TypeHashError> {
    let all = descriptions()?;
    let mut out = Vec::new();
    for ty in all.keys() {
        let Some((pkg, rest)) = ty.split_once("/msg/") else {
            continue;
        };
        out.push((format!("{pkg}::msg::dds_::{rest}_"), hash_in(&all, ty)?));
    }
    for (pkg, name, _) in SERVICES {
        for part in ["Request", "Response"] {
            let h = hash_in(&all, &format!("{pkg}/srv/{name}_{part}"))?;
            out.push((format!("{pkg}::srv::dds_::{name}_{part}_"), h));
        }
    }
    for (pkg, name, _) in ACTIONS {
        for part in ACTION_ENDPOINT_TYPES {
            let h = hash_in(&all, &format!("{pkg}/action/{name}_{part}"))?;
            out.push((format!("{pkg}::action::dds_::{name}_{part}_"), h));
        }
    }
    debug_assert!(ALL_MESSAGES.iter().all(|m| message_type_hash(&m.ros_type()).is_ok()));
    Ok(out)
}

/// The USER_DATA bytes ROS 2 puts on an endpoint of a type with hash `hash`.
pub fn user_data_for(hash: &str) -> Vec<u8> {
    format!("typehash={hash};").into_bytes()
}

/// Register every type's hash with RustDDS, so each reader and writer created afterwards
/// in this process (ours and ros2-client's) announces it. Call before creating the node.
pub fn announce_type_hashes() -> Result<usize, TypeHashError> {
    let all = dds_type_hashes()?;
    for (dds, hash) in &all {
        ros2_client::dds::rustdds::set_type_user_data(dds, user_data_for(hash));
    }
    Ok(all.len())
}
