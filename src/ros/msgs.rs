//! ROS 2 message types spoken on the bus (see `shared/design/bus.md`), as plain serde
//! structs.
//!
//! Field order is the order of the `.msg` definition: CDR is positional, so a serde CDR
//! serializer over these structs produces the bytes a ROS 2 peer expects. Every struct's
//! definition is the vendored text under `msgs/` (standard types in `msgs/ros2_std/`,
//! copied verbatim from ROS 2 Jazzy; the custom `rpp_msgs` in `msgs/msg/`), embedded
//! here with `include_str!` so it can go into a rosbag2 MCAP schema unchanged
//! ([`ros2msg_full_text`]). `tests/ros/msgs.rs` checks each struct, field by field,
//! against its `.msg` file.
//!
//! Type texts in [`RosMessage::FIELDS`] are the `.msg` type with nested types fully
//! qualified as `package/Type` (`JointTrajectoryPoint[]` inside trajectory_msgs becomes
//! `trajectory_msgs/JointTrajectoryPoint[]`), whitespace normalised, defaults dropped;
//! primitive types and array suffixes (`[]`, `[N]`, `[<=N]`) are kept as written.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::collections::HashSet;

/// Static description of one ROS 2 message type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MessageInfo {
    /// ROS package, e.g. `sensor_msgs`.
    pub package: &'static str,
    /// Type name, e.g. `JointState`.
    pub name: &'static str,
    /// `(field name, type text)` in definition (= wire) order.
    pub fields: &'static [(&'static str, &'static str)],
    /// `(type, name, value)` of the constants the definition declares.
    pub constants: &'static [(&'static str, &'static str, &'static str)],
    /// Path of the `.msg` file relative to the repository's `msgs/` folder.
    pub definition_path: &'static str,
    /// The full `.msg` text, comments included, byte for byte.
    pub definition: &'static str,
}

impl MessageInfo {
    /// `package/msg/Name`, the form `ros2 topic` and rosbag2 use.
    pub fn ros_type(&self) -> String {
        format!("{}/msg/{}", self.package, self.name)
    }

    /// `package::msg::dds_::Name_`, the DDS type name the ROS 2 RMWs register.
    pub fn dds_type_name(&self) -> String {
        format!("{}::msg::dds_::{}_", self.package, self.name)
    }

    /// `package/Name`, the form used inside `.msg` files and rosbag2 schema delimiters.
    pub fn short_type(&self) -> String {
        format!("{}/{}", self.package, self.name)
    }
}

/// A Rust struct that is a ROS 2 message.
pub trait RosMessage: Serialize + DeserializeOwned + Default + Clone + std::fmt::Debug {
    /// ROS package, e.g. `sensor_msgs`.
    const PACKAGE: &'static str;
    /// Type name, e.g. `JointState`.
    const NAME: &'static str;
    /// `(field name, .msg type text)` in definition (= wire) order; see the module docs
    /// for how type texts are normalised.
    const FIELDS: &'static [(&'static str, &'static str)];
    /// `(type, name, value)` of the constants the definition declares.
    const CONSTANTS: &'static [(&'static str, &'static str, &'static str)] = &[];
    /// Path of the `.msg` file relative to the repository's `msgs/` folder.
    const DEFINITION_PATH: &'static str;
    /// The full `.msg` text.
    const DEFINITION: &'static str;
    /// Everything above in one value.
    const TYPE_INFO: MessageInfo = MessageInfo {
        package: Self::PACKAGE,
        name: Self::NAME,
        fields: Self::FIELDS,
        constants: Self::CONSTANTS,
        definition_path: Self::DEFINITION_PATH,
        definition: Self::DEFINITION,
    };

    /// `sensor_msgs::msg::dds_::JointState_`.
    fn dds_type_name() -> String {
        Self::TYPE_INFO.dds_type_name()
    }

    /// `sensor_msgs/msg/JointState`.
    fn ros_type() -> String {
        Self::TYPE_INFO.ros_type()
    }

    /// Relative path of the `.msg` under `msgs/`, e.g.
    /// `ros2_std/sensor_msgs/msg/JointState.msg`.
    fn definition_path() -> &'static str {
        Self::DEFINITION_PATH
    }

    /// The `.msg` text.
    fn definition() -> &'static str {
        Self::DEFINITION
    }
}

macro_rules! ros_message {
    (
        $ty:ty, $pkg:literal, $name:literal, $path:literal,
        fields: [$(($fname:literal, $ftype:literal)),* $(,)?]
        $(, constants: [$(($ctype:literal, $cname:literal, $cvalue:literal)),* $(,)?])?
    ) => {
        impl RosMessage for $ty {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
            const FIELDS: &'static [(&'static str, &'static str)] = &[$(($fname, $ftype)),*];
            $(const CONSTANTS: &'static [(&'static str, &'static str, &'static str)] =
                &[$(($ctype, $cname, $cvalue)),*];)?
            const DEFINITION_PATH: &'static str = $path;
            const DEFINITION: &'static str = include_str!(concat!("../../msgs/", $path));
        }
    };
}

// ---------------------------------------------------------------------------------------
// builtin_interfaces
// ---------------------------------------------------------------------------------------

const NANOS_PER_SEC: i64 = 1_000_000_000;

/// `(sec, nanosec)` with `nanosec` in `[0, 1e9)` for a finite number of seconds;
/// saturates outside the i32 range, NaN → 0. Never panics.
fn split_secs_f64(secs: f64) -> (i32, u32) {
    if secs.is_nan() {
        return (0, 0);
    }
    // i32::MAX + 1 is exactly representable; anything at or above saturates.
    if secs >= (i32::MAX as f64) + 1.0 {
        return (i32::MAX, 999_999_999);
    }
    if secs < i32::MIN as f64 {
        return (i32::MIN, 0);
    }
    let whole = secs.floor();
    let mut sec = whole as i64;
    let mut nanos = ((secs - whole) * 1e9).round() as i64;
    if nanos >= NANOS_PER_SEC {
        sec += 1;
        nanos -= NANOS_PER_SEC;
    }
    if sec > i32::MAX as i64 {
        return (i32::MAX, 999_999_999);
    }
    (sec as i32, nanos.clamp(0, NANOS_PER_SEC - 1) as u32)
}

/// `(sec, nanosec)` from signed nanoseconds, floor division; saturates outside i32 seconds.
fn split_nanos(nanos: i64) -> (i32, u32) {
    let sec = nanos.div_euclid(NANOS_PER_SEC);
    let ns = nanos.rem_euclid(NANOS_PER_SEC);
    if sec > i32::MAX as i64 {
        (i32::MAX, 999_999_999)
    } else if sec < i32::MIN as i64 {
        (i32::MIN, 0)
    } else {
        (sec as i32, ns as u32)
    }
}

fn join_nanos(sec: i32, nanosec: u32) -> i64 {
    // |sec| ≤ 2^31, so sec·1e9 + nanosec (< 2^32) always fits in i64.
    sec as i64 * NANOS_PER_SEC + nanosec as i64
}

/// What `Time` and `Duration` share: both are seconds + nanoseconds, `nanosec < 1e9`.
macro_rules! sec_nanosec_impl {
    ($t:ident) => {
        impl $t {
            pub const ZERO: $t = $t { sec: 0, nanosec: 0 };

            /// From parts; `nanosec ≥ 1e9` carries into `sec` (saturating).
            pub fn new(sec: i32, nanosec: u32) -> Self {
                let (sec, nanosec) = split_nanos(join_nanos(sec, nanosec));
                Self { sec, nanosec }
            }

            /// From (fractional) seconds, rounded to the nearest nanosecond. Negative values
            /// floor (−1.7 → `{-2, 3e8}`); NaN → 0; ±∞ and values outside the i32 range saturate.
            pub fn from_secs_f64(secs: f64) -> Self {
                let (sec, nanosec) = split_secs_f64(secs);
                Self { sec, nanosec }
            }

            /// Seconds as f64 (exact to ~0.5 µs at today's epoch times).
            pub fn to_secs_f64(&self) -> f64 {
                self.sec as f64 + self.nanosec as f64 * 1e-9
            }

            /// From signed nanoseconds (saturating outside the i32 seconds range).
            pub fn from_nanos(nanos: i64) -> Self {
                let (sec, nanosec) = split_nanos(nanos);
                Self { sec, nanosec }
            }

            /// Signed nanoseconds (never overflows).
            pub fn to_nanos(&self) -> i64 {
                join_nanos(self.sec, self.nanosec)
            }
        }
    };
}

sec_nanosec_impl!(Time);
sec_nanosec_impl!(Duration);

/// `builtin_interfaces/Time`: ROS time as seconds + nanoseconds. The time −1.7 s is
/// `{sec: -2, nanosec: 300_000_000}`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// From a wall-clock instant (seconds since the Unix epoch; saturating).
    pub fn from_system_time(t: std::time::SystemTime) -> Self {
        match t.duration_since(std::time::UNIX_EPOCH) {
            Ok(d) => Self::from_nanos(i64::try_from(d.as_nanos()).unwrap_or(i64::MAX)),
            Err(e) => Self::from_nanos(-i64::try_from(e.duration().as_nanos()).unwrap_or(i64::MAX)),
        }
    }
}

ros_message! {
    Time, "builtin_interfaces", "Time", "ros2_std/builtin_interfaces/msg/Time.msg",
    fields: [("sec", "int32"), ("nanosec", "uint32")]
}

/// `builtin_interfaces/Duration`: a signed span as seconds + nanoseconds. −1.7 s is
/// `{sec: -2, nanosec: 300_000_000}`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}

impl Duration {
    /// From a `std::time::Duration` (saturating at `i32::MAX` seconds).
    pub fn from_std(d: std::time::Duration) -> Self {
        Self::from_nanos(i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
    }

    /// As a `std::time::Duration`; `None` if negative.
    pub fn to_std(&self) -> Option<std::time::Duration> {
        u64::try_from(self.to_nanos()).ok().map(std::time::Duration::from_nanos)
    }
}

ros_message! {
    Duration, "builtin_interfaces", "Duration",
    "ros2_std/builtin_interfaces/msg/Duration.msg",
    fields: [("sec", "int32"), ("nanosec", "uint32")]
}

// ---------------------------------------------------------------------------------------
// std_msgs, rosgraph_msgs, rcl_interfaces
// ---------------------------------------------------------------------------------------

/// `std_msgs/Header`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

ros_message! {
    Header, "std_msgs", "Header", "ros2_std/std_msgs/msg/Header.msg",
    fields: [("stamp", "builtin_interfaces/Time"), ("frame_id", "string")]
}

/// `rosgraph_msgs/Clock`, published on `/clock` in simulated-time mode.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Clock {
    pub clock: Time,
}

ros_message! {
    Clock, "rosgraph_msgs", "Clock", "ros2_std/rosgraph_msgs/msg/Clock.msg",
    fields: [("clock", "builtin_interfaces/Time")]
}

/// `rcl_interfaces/Log`, the `/rosout` record.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct Log {
    pub stamp: Time,
    /// One of [`Log::DEBUG`] … [`Log::FATAL`].
    pub level: u8,
    pub name: String,
    pub msg: String,
    pub file: String,
    pub function: String,
    pub line: u32,
}

impl Log {
    pub const DEBUG: u8 = 10;
    pub const INFO: u8 = 20;
    pub const WARN: u8 = 30;
    pub const ERROR: u8 = 40;
    pub const FATAL: u8 = 50;
}

ros_message! {
    Log, "rcl_interfaces", "Log", "ros2_std/rcl_interfaces/msg/Log.msg",
    fields: [
        ("stamp", "builtin_interfaces/Time"),
        ("level", "uint8"),
        ("name", "string"),
        ("msg", "string"),
        ("file", "string"),
        ("function", "string"),
        ("line", "uint32"),
    ],
    constants: [
        ("uint8", "DEBUG", "10"),
        ("uint8", "INFO", "20"),
        ("uint8", "WARN", "30"),
        ("uint8", "ERROR", "40"),
        ("uint8", "FATAL", "50"),
    ]
}

// ---------------------------------------------------------------------------------------
// sensor_msgs
// ---------------------------------------------------------------------------------------

/// `sensor_msgs/JointState`: `joint_states` (position, velocity, effort) and
/// `joint_commands` (effort only). Arrays are empty or as long as `name`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    /// rad (revolute) or m (prismatic).
    pub position: Vec<f64>,
    /// rad/s or m/s.
    pub velocity: Vec<f64>,
    /// N·m or N.
    pub effort: Vec<f64>,
}

ros_message! {
    JointState, "sensor_msgs", "JointState", "ros2_std/sensor_msgs/msg/JointState.msg",
    fields: [
        ("header", "std_msgs/Header"),
        ("name", "string[]"),
        ("position", "float64[]"),
        ("velocity", "float64[]"),
        ("effort", "float64[]"),
    ]
}

// ---------------------------------------------------------------------------------------
// geometry_msgs
// ---------------------------------------------------------------------------------------

/// `geometry_msgs/Vector3`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

ros_message! {
    Vector3, "geometry_msgs", "Vector3", "ros2_std/geometry_msgs/msg/Vector3.msg",
    fields: [("x", "float64"), ("y", "float64"), ("z", "float64")]
}

/// `geometry_msgs/Quaternion`. The definition gives defaults (`w 1`), so the default
/// value is the identity rotation, as in rclcpp/rclpy — not all zeros.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

ros_message! {
    Quaternion, "geometry_msgs", "Quaternion", "ros2_std/geometry_msgs/msg/Quaternion.msg",
    fields: [("x", "float64"), ("y", "float64"), ("z", "float64"), ("w", "float64")]
}

/// `geometry_msgs/Transform`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

ros_message! {
    Transform, "geometry_msgs", "Transform", "ros2_std/geometry_msgs/msg/Transform.msg",
    fields: [("translation", "geometry_msgs/Vector3"), ("rotation", "geometry_msgs/Quaternion")]
}

/// `geometry_msgs/Twist`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

ros_message! {
    Twist, "geometry_msgs", "Twist", "ros2_std/geometry_msgs/msg/Twist.msg",
    fields: [("linear", "geometry_msgs/Vector3"), ("angular", "geometry_msgs/Vector3")]
}

/// `geometry_msgs/TransformStamped`: the pose of `child_frame_id` in `header.frame_id`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

ros_message! {
    TransformStamped, "geometry_msgs", "TransformStamped", "ros2_std/geometry_msgs/msg/TransformStamped.msg",
    fields: [
        ("header", "std_msgs/Header"),
        ("child_frame_id", "string"),
        ("transform", "geometry_msgs/Transform"),
    ]
}

// ---------------------------------------------------------------------------------------
// tf2_msgs, std_msgs/String
// ---------------------------------------------------------------------------------------

/// `tf2_msgs/TFMessage`, the `/tf` and `/tf_static` record.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}

ros_message! {
    TfMessage, "tf2_msgs", "TFMessage", "ros2_std/tf2_msgs/msg/TFMessage.msg",
    fields: [("transforms", "geometry_msgs/TransformStamped[]")]
}

/// `std_msgs/String` (`robot_description` carries the URDF in it).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct StringMsg {
    pub data: String,
}

ros_message! {
    StringMsg, "std_msgs", "String", "ros2_std/std_msgs/msg/String.msg",
    fields: [("data", "string")]
}

/// `std_msgs/MultiArrayDimension`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct MultiArrayDimension {
    pub label: String,
    pub size: u32,
    pub stride: u32,
}

ros_message! {
    MultiArrayDimension, "std_msgs", "MultiArrayDimension", "ros2_std/std_msgs/msg/MultiArrayDimension.msg",
    fields: [("label", "string"), ("size", "uint32"), ("stride", "uint32")]
}

/// `std_msgs/MultiArrayLayout`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct MultiArrayLayout {
    pub dim: Vec<MultiArrayDimension>,
    pub data_offset: u32,
}

ros_message! {
    MultiArrayLayout, "std_msgs", "MultiArrayLayout", "ros2_std/std_msgs/msg/MultiArrayLayout.msg",
    fields: [("dim", "std_msgs/MultiArrayDimension[]"), ("data_offset", "uint32")]
}

/// `std_msgs/Float64MultiArray`: ros2_control's `JointGroupEffortController` command
/// (`data` in the order of its `joints`, N and N·m; the layout is left empty, as
/// ros2_control neither needs nor reads it).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct Float64MultiArray {
    pub layout: MultiArrayLayout,
    pub data: Vec<f64>,
}

ros_message! {
    Float64MultiArray, "std_msgs", "Float64MultiArray", "ros2_std/std_msgs/msg/Float64MultiArray.msg",
    fields: [("layout", "std_msgs/MultiArrayLayout"), ("data", "float64[]")]
}

// ---------------------------------------------------------------------------------------
// trajectory_msgs
// ---------------------------------------------------------------------------------------

/// `trajectory_msgs/JointTrajectoryPoint`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct JointTrajectoryPoint {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub accelerations: Vec<f64>,
    pub effort: Vec<f64>,
    pub time_from_start: Duration,
}

ros_message! {
    JointTrajectoryPoint, "trajectory_msgs", "JointTrajectoryPoint",
    "ros2_std/trajectory_msgs/msg/JointTrajectoryPoint.msg",
    fields: [
        ("positions", "float64[]"),
        ("velocities", "float64[]"),
        ("accelerations", "float64[]"),
        ("effort", "float64[]"),
        ("time_from_start", "builtin_interfaces/Duration"),
    ]
}

/// `trajectory_msgs/JointTrajectory`: setpoints on `rpp_controller/joint_trajectory`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct JointTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<JointTrajectoryPoint>,
}

ros_message! {
    JointTrajectory, "trajectory_msgs", "JointTrajectory",
    "ros2_std/trajectory_msgs/msg/JointTrajectory.msg",
    fields: [
        ("header", "std_msgs/Header"),
        ("joint_names", "string[]"),
        ("points", "trajectory_msgs/JointTrajectoryPoint[]"),
    ]
}

/// `trajectory_msgs/MultiDOFJointTrajectoryPoint` (always empty here; needed for the
/// layout of `JointTrajectoryControllerState`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct MultiDOFJointTrajectoryPoint {
    pub transforms: Vec<Transform>,
    pub velocities: Vec<Twist>,
    pub accelerations: Vec<Twist>,
    pub time_from_start: Duration,
}

ros_message! {
    MultiDOFJointTrajectoryPoint, "trajectory_msgs", "MultiDOFJointTrajectoryPoint",
    "ros2_std/trajectory_msgs/msg/MultiDOFJointTrajectoryPoint.msg",
    fields: [
        ("transforms", "geometry_msgs/Transform[]"),
        ("velocities", "geometry_msgs/Twist[]"),
        ("accelerations", "geometry_msgs/Twist[]"),
        ("time_from_start", "builtin_interfaces/Duration"),
    ]
}

/// `trajectory_msgs/MultiDOFJointTrajectory` (always empty here: the action goal's
/// `multi_dof_trajectory`, which an RPP arm has no use for).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct MultiDOFJointTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<MultiDOFJointTrajectoryPoint>,
}

ros_message! {
    MultiDOFJointTrajectory, "trajectory_msgs", "MultiDOFJointTrajectory",
    "ros2_std/trajectory_msgs/msg/MultiDOFJointTrajectory.msg",
    fields: [
        ("header", "std_msgs/Header"),
        ("joint_names", "string[]"),
        ("points", "trajectory_msgs/MultiDOFJointTrajectoryPoint[]"),
    ]
}

// ---------------------------------------------------------------------------------------
// unique_identifier_msgs, action_msgs
// ---------------------------------------------------------------------------------------

/// `unique_identifier_msgs/UUID`: 16 bytes (a fixed array: raw in CDR, no length).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Uuid {
    pub uuid: [u8; 16],
}

ros_message! {
    Uuid, "unique_identifier_msgs", "UUID",
    "ros2_std/unique_identifier_msgs/msg/UUID.msg",
    fields: [("uuid", "uint8[16]")]
}

/// `action_msgs/GoalInfo`: a goal's id and the time it was accepted.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
pub struct GoalInfo {
    pub goal_id: Uuid,
    pub stamp: Time,
}

ros_message! {
    GoalInfo, "action_msgs", "GoalInfo",
    "ros2_std/action_msgs/msg/GoalInfo.msg",
    fields: [("goal_id", "unique_identifier_msgs/UUID"), ("stamp", "builtin_interfaces/Time")]
}

/// `action_msgs/GoalStatus`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
pub struct GoalStatus {
    pub goal_info: GoalInfo,
    pub status: i8,
}

impl GoalStatus {
    pub const STATUS_UNKNOWN: i8 = 0;
    pub const STATUS_ACCEPTED: i8 = 1;
    pub const STATUS_EXECUTING: i8 = 2;
    pub const STATUS_CANCELING: i8 = 3;
    pub const STATUS_SUCCEEDED: i8 = 4;
    pub const STATUS_CANCELED: i8 = 5;
    pub const STATUS_ABORTED: i8 = 6;
}

ros_message! {
    GoalStatus, "action_msgs", "GoalStatus",
    "ros2_std/action_msgs/msg/GoalStatus.msg",
    fields: [("goal_info", "action_msgs/GoalInfo"), ("status", "int8")],
    constants: [
        ("int8", "STATUS_UNKNOWN", "0"),
        ("int8", "STATUS_ACCEPTED", "1"),
        ("int8", "STATUS_EXECUTING", "2"),
        ("int8", "STATUS_CANCELING", "3"),
        ("int8", "STATUS_SUCCEEDED", "4"),
        ("int8", "STATUS_CANCELED", "5"),
        ("int8", "STATUS_ABORTED", "6"),
    ]
}

/// `action_msgs/GoalStatusArray`: an action server's `_action/status`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct GoalStatusArray {
    pub status_list: Vec<GoalStatus>,
}

ros_message! {
    GoalStatusArray, "action_msgs", "GoalStatusArray",
    "ros2_std/action_msgs/msg/GoalStatusArray.msg",
    fields: [("status_list", "action_msgs/GoalStatus[]")]
}

// ---------------------------------------------------------------------------------------
// control_msgs
// ---------------------------------------------------------------------------------------

/// `control_msgs/JointTolerance`: a goal's path or goal tolerance of one joint (rad or m,
/// rad/s or m/s, rad/s² or m/s²; 0 = the default, -1 = none).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct JointTolerance {
    pub name: String,
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

ros_message! {
    JointTolerance, "control_msgs", "JointTolerance",
    "ros2_std/control_msgs/msg/JointTolerance.msg",
    fields: [
        ("name", "string"),
        ("position", "float64"),
        ("velocity", "float64"),
        ("acceleration", "float64"),
    ]
}

/// `control_msgs/JointComponentTolerance` (of multi-DOF joints; ignored, as JTC does).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct JointComponentTolerance {
    pub joint_name: String,
    pub component: u16,
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

ros_message! {
    JointComponentTolerance, "control_msgs", "JointComponentTolerance",
    "ros2_std/control_msgs/msg/JointComponentTolerance.msg",
    fields: [
        ("joint_name", "string"),
        ("component", "uint16"),
        ("position", "float64"),
        ("velocity", "float64"),
        ("acceleration", "float64"),
    ],
    constants: [
        ("uint16", "X_AXIS", "1"),
        ("uint16", "Y_AXIS", "2"),
        ("uint16", "Z_AXIS", "3"),
        ("uint16", "TRANSLATION", "4"),
        ("uint16", "ROTATION", "5"),
    ]
}

/// `control_msgs/JointTrajectoryControllerState`, Jazzy layout (control_msgs ≥ 5.3):
/// no deprecated `desired`/`actual` (those exist only in the Humble 4.x branch), and a
/// trailing `speed_scaling_factor` (added in 5.3.0; ros2_controllers publishes 1.0 when
/// not scaling). Published on `rpp_controller/controller_state`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct JointTrajectoryControllerState {
    pub header: Header,
    pub joint_names: Vec<String>,
    /// The set point (desired state).
    pub reference: JointTrajectoryPoint,
    /// The latest measurement.
    pub feedback: JointTrajectoryPoint,
    /// reference − feedback.
    pub error: JointTrajectoryPoint,
    /// The controller's output (here: `effort`).
    pub output: JointTrajectoryPoint,
    pub multi_dof_joint_names: Vec<String>,
    pub multi_dof_reference: MultiDOFJointTrajectoryPoint,
    pub multi_dof_feedback: MultiDOFJointTrajectoryPoint,
    pub multi_dof_error: MultiDOFJointTrajectoryPoint,
    pub multi_dof_output: MultiDOFJointTrajectoryPoint,
    pub speed_scaling_factor: f64,
}

ros_message! {
    JointTrajectoryControllerState, "control_msgs", "JointTrajectoryControllerState",
    "ros2_std/control_msgs/msg/JointTrajectoryControllerState.msg",
    fields: [
        ("header", "std_msgs/Header"),
        ("joint_names", "string[]"),
        ("reference", "trajectory_msgs/JointTrajectoryPoint"),
        ("feedback", "trajectory_msgs/JointTrajectoryPoint"),
        ("error", "trajectory_msgs/JointTrajectoryPoint"),
        ("output", "trajectory_msgs/JointTrajectoryPoint"),
        ("multi_dof_joint_names", "string[]"),
        ("multi_dof_reference", "trajectory_msgs/MultiDOFJointTrajectoryPoint"),
        ("multi_dof_feedback", "trajectory_msgs/MultiDOFJointTrajectoryPoint"),
        ("multi_dof_error", "trajectory_msgs/MultiDOFJointTrajectoryPoint"),
        ("multi_dof_output", "trajectory_msgs/MultiDOFJointTrajectoryPoint"),
        ("speed_scaling_factor", "float64"),
    ]
}

// ---------------------------------------------------------------------------------------
// diagnostic_msgs
// ---------------------------------------------------------------------------------------

/// `diagnostic_msgs/KeyValue`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, Default)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

impl KeyValue {
    pub fn new(key: impl Into<String>, value: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            value: value.into(),
        }
    }
}

ros_message! {
    KeyValue, "diagnostic_msgs", "KeyValue", "ros2_std/diagnostic_msgs/msg/KeyValue.msg",
    fields: [("key", "string"), ("value", "string")]
}

/// `diagnostic_msgs/DiagnosticStatus`. `level` is a `byte` (unsigned octet in ROS 2).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, Default)]
pub struct DiagnosticStatus {
    /// One of [`DiagnosticStatus::OK`], `WARN`, `ERROR`, `STALE`.
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    pub const OK: u8 = 0;
    pub const WARN: u8 = 1;
    pub const ERROR: u8 = 2;
    pub const STALE: u8 = 3;
}

ros_message! {
    DiagnosticStatus, "diagnostic_msgs", "DiagnosticStatus",
    "ros2_std/diagnostic_msgs/msg/DiagnosticStatus.msg",
    fields: [
        ("level", "byte"),
        ("name", "string"),
        ("message", "string"),
        ("hardware_id", "string"),
        ("values", "diagnostic_msgs/KeyValue[]"),
    ],
    constants: [
        ("byte", "OK", "0"),
        ("byte", "WARN", "1"),
        ("byte", "ERROR", "2"),
        ("byte", "STALE", "3"),
    ]
}

/// `diagnostic_msgs/DiagnosticArray`, published on `/diagnostics`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct DiagnosticArray {
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}

ros_message! {
    DiagnosticArray, "diagnostic_msgs", "DiagnosticArray",
    "ros2_std/diagnostic_msgs/msg/DiagnosticArray.msg",
    fields: [("header", "std_msgs/Header"), ("status", "diagnostic_msgs/DiagnosticStatus[]")]
}

// ---------------------------------------------------------------------------------------
// rpp_msgs (custom, msgs/msg/)
// ---------------------------------------------------------------------------------------

/// `rpp_msgs/FuzzyPdState`: the fuzzy-PD law's internals, per joint, on
/// `rpp_controller/fuzzy_state`. All arrays are as long as `joint_names`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct FuzzyPdState {
    /// `stamp` = the stamp of the joint state this step answered.
    pub header: Header,
    pub joint_names: Vec<String>,
    /// [`FuzzyPdState::MODE_PD`] or [`FuzzyPdState::MODE_FUZZY_PD`].
    pub mode: String,
    /// Scheduled K̂_P used this step (1/s²).
    pub kp: Vec<f64>,
    /// Scheduled K̂_D used this step (1/s).
    pub kd: Vec<f64>,
    /// Fuzzy output ΔW1 (dimensionless; 0 in `pd` mode).
    pub dw1: Vec<f64>,
    /// Fuzzy output ΔW2 (dimensionless; 0 in `pd` mode).
    pub dw2: Vec<f64>,
    /// Effort clamped to the actuator limit this step.
    pub saturated: Vec<bool>,
    /// The law's effort before clamping (N·m, N, N).
    pub effort_unsaturated: Vec<f64>,
}

impl FuzzyPdState {
    pub const MODE_PD: &'static str = "pd";
    pub const MODE_FUZZY_PD: &'static str = "fuzzy_pd";
}

ros_message! {
    FuzzyPdState, "rpp_msgs", "FuzzyPdState", "msg/FuzzyPdState.msg",
    fields: [
        ("header", "std_msgs/Header"),
        ("joint_names", "string[]"),
        ("mode", "string"),
        ("kp", "float64[]"),
        ("kd", "float64[]"),
        ("dw1", "float64[]"),
        ("dw2", "float64[]"),
        ("saturated", "bool[]"),
        ("effort_unsaturated", "float64[]"),
    ],
    constants: [("string", "MODE_PD", "\"pd\""), ("string", "MODE_FUZZY_PD", "\"fuzzy_pd\"")]
}

/// `rpp_msgs/AdaptiveState`: the adaptive mode's parameter estimates θ̂ with their
/// projection box, on `rpp_controller/adaptive_state` while `mode` is `adaptive`.
/// `names`, `estimates`, `lower`, `upper` and `initial` have one entry per parameter
/// (`control::THETA_NAMES`), `joint_names` and `sliding` one per joint.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct AdaptiveState {
    /// `stamp` = the stamp of the joint state this step answered.
    pub header: Header,
    /// Parameter names with their unit as suffix (`j_a_kg_m2`, …, `bias_d3_n`).
    pub names: Vec<String>,
    /// θ̂ after this step's update (what the next step uses).
    pub estimates: Vec<f64>,
    /// Projection box, lower bounds (`adaptive.theta_min`).
    pub lower: Vec<f64>,
    /// Projection box, upper bounds (`adaptive.theta_max`).
    pub upper: Vec<f64>,
    /// The controller model's θ (the initial estimates; biases 0).
    pub initial: Vec<f64>,
    pub joint_names: Vec<String>,
    /// s = ė + Λ e per joint (rad/s, m/s, m/s).
    pub sliding: Vec<f64>,
}

ros_message! {
    AdaptiveState, "rpp_msgs", "AdaptiveState", "msg/AdaptiveState.msg",
    fields: [
        ("header", "std_msgs/Header"),
        ("names", "string[]"),
        ("estimates", "float64[]"),
        ("lower", "float64[]"),
        ("upper", "float64[]"),
        ("initial", "float64[]"),
        ("joint_names", "string[]"),
        ("sliding", "float64[]"),
    ]
}

// ---------------------------------------------------------------------------------------
// lifecycle_msgs
// ---------------------------------------------------------------------------------------

/// `lifecycle_msgs/State`: a lifecycle state's id and label (see [`crate::ros::lifecycle`]).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, Default)]
pub struct LifecycleState {
    pub id: u8,
    pub label: String,
}

ros_message! {
    LifecycleState, "lifecycle_msgs", "State", "ros2_std/lifecycle_msgs/msg/State.msg",
    fields: [("id", "uint8"), ("label", "string")],
    constants: [
        ("uint8", "PRIMARY_STATE_UNKNOWN", "0"),
        ("uint8", "PRIMARY_STATE_UNCONFIGURED", "1"),
        ("uint8", "PRIMARY_STATE_INACTIVE", "2"),
        ("uint8", "PRIMARY_STATE_ACTIVE", "3"),
        ("uint8", "PRIMARY_STATE_FINALIZED", "4"),
        ("uint8", "TRANSITION_STATE_CONFIGURING", "10"),
        ("uint8", "TRANSITION_STATE_CLEANINGUP", "11"),
        ("uint8", "TRANSITION_STATE_SHUTTINGDOWN", "12"),
        ("uint8", "TRANSITION_STATE_ACTIVATING", "13"),
        ("uint8", "TRANSITION_STATE_DEACTIVATING", "14"),
        ("uint8", "TRANSITION_STATE_ERRORPROCESSING", "15"),
    ]
}

/// `lifecycle_msgs/Transition`: a lifecycle transition's id and label.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, Default)]
pub struct LifecycleTransition {
    pub id: u8,
    pub label: String,
}

ros_message! {
    LifecycleTransition, "lifecycle_msgs", "Transition", "ros2_std/lifecycle_msgs/msg/Transition.msg",
    fields: [("id", "uint8"), ("label", "string")],
    constants: [
        ("uint8", "TRANSITION_CREATE", "0"),
        ("uint8", "TRANSITION_CONFIGURE", "1"),
        ("uint8", "TRANSITION_CLEANUP", "2"),
        ("uint8", "TRANSITION_ACTIVATE", "3"),
        ("uint8", "TRANSITION_DEACTIVATE", "4"),
        ("uint8", "TRANSITION_UNCONFIGURED_SHUTDOWN", "5"),
        ("uint8", "TRANSITION_INACTIVE_SHUTDOWN", "6"),
        ("uint8", "TRANSITION_ACTIVE_SHUTDOWN", "7"),
        ("uint8", "TRANSITION_DESTROY", "8"),
        ("uint8", "TRANSITION_ON_CONFIGURE_SUCCESS", "10"),
        ("uint8", "TRANSITION_ON_CONFIGURE_FAILURE", "11"),
        ("uint8", "TRANSITION_ON_CONFIGURE_ERROR", "12"),
        ("uint8", "TRANSITION_ON_CLEANUP_SUCCESS", "20"),
        ("uint8", "TRANSITION_ON_CLEANUP_FAILURE", "21"),
        ("uint8", "TRANSITION_ON_CLEANUP_ERROR", "22"),
        ("uint8", "TRANSITION_ON_ACTIVATE_SUCCESS", "30"),
        ("uint8", "TRANSITION_ON_ACTIVATE_FAILURE", "31"),
        ("uint8", "TRANSITION_ON_ACTIVATE_ERROR", "32"),
        ("uint8", "TRANSITION_ON_DEACTIVATE_SUCCESS", "40"),
        ("uint8", "TRANSITION_ON_DEACTIVATE_FAILURE", "41"),
        ("uint8", "TRANSITION_ON_DEACTIVATE_ERROR", "42"),
        ("uint8", "TRANSITION_ON_SHUTDOWN_SUCCESS", "50"),
        ("uint8", "TRANSITION_ON_SHUTDOWN_FAILURE", "51"),
        ("uint8", "TRANSITION_ON_SHUTDOWN_ERROR", "52"),
        ("uint8", "TRANSITION_ON_ERROR_SUCCESS", "60"),
        ("uint8", "TRANSITION_ON_ERROR_FAILURE", "61"),
        ("uint8", "TRANSITION_ON_ERROR_ERROR", "62"),
        ("uint8", "TRANSITION_CALLBACK_SUCCESS", "97"),
        ("uint8", "TRANSITION_CALLBACK_FAILURE", "98"),
        ("uint8", "TRANSITION_CALLBACK_ERROR", "99"),
    ]
}

/// `lifecycle_msgs/TransitionDescription`: a transition with its start and goal states.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, Default)]
pub struct TransitionDescription {
    pub transition: LifecycleTransition,
    pub start_state: LifecycleState,
    pub goal_state: LifecycleState,
}

ros_message! {
    TransitionDescription, "lifecycle_msgs", "TransitionDescription",
    "ros2_std/lifecycle_msgs/msg/TransitionDescription.msg",
    fields: [
        ("transition", "lifecycle_msgs/Transition"),
        ("start_state", "lifecycle_msgs/State"),
        ("goal_state", "lifecycle_msgs/State"),
    ]
}

/// `lifecycle_msgs/TransitionEvent`, published on `~/transition_event` at each state
/// change; `timestamp` in ns.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, Default)]
pub struct TransitionEvent {
    pub timestamp: u64,
    pub transition: LifecycleTransition,
    pub start_state: LifecycleState,
    pub goal_state: LifecycleState,
}

ros_message! {
    TransitionEvent, "lifecycle_msgs", "TransitionEvent", "ros2_std/lifecycle_msgs/msg/TransitionEvent.msg",
    fields: [
        ("timestamp", "uint64"),
        ("transition", "lifecycle_msgs/Transition"),
        ("start_state", "lifecycle_msgs/State"),
        ("goal_state", "lifecycle_msgs/State"),
    ]
}

// ---------------------------------------------------------------------------------------
// Registry and rosbag2 schema text
// ---------------------------------------------------------------------------------------

/// Every message type defined here.
pub const ALL_MESSAGES: &[MessageInfo] = &[
    <Time as RosMessage>::TYPE_INFO,
    <Duration as RosMessage>::TYPE_INFO,
    <Header as RosMessage>::TYPE_INFO,
    <Clock as RosMessage>::TYPE_INFO,
    <Log as RosMessage>::TYPE_INFO,
    <JointState as RosMessage>::TYPE_INFO,
    <Vector3 as RosMessage>::TYPE_INFO,
    <Quaternion as RosMessage>::TYPE_INFO,
    <Transform as RosMessage>::TYPE_INFO,
    <Twist as RosMessage>::TYPE_INFO,
    <TransformStamped as RosMessage>::TYPE_INFO,
    <TfMessage as RosMessage>::TYPE_INFO,
    <StringMsg as RosMessage>::TYPE_INFO,
    <MultiArrayDimension as RosMessage>::TYPE_INFO,
    <MultiArrayLayout as RosMessage>::TYPE_INFO,
    <Float64MultiArray as RosMessage>::TYPE_INFO,
    <JointTrajectoryPoint as RosMessage>::TYPE_INFO,
    <JointTrajectory as RosMessage>::TYPE_INFO,
    <MultiDOFJointTrajectoryPoint as RosMessage>::TYPE_INFO,
    <MultiDOFJointTrajectory as RosMessage>::TYPE_INFO,
    <Uuid as RosMessage>::TYPE_INFO,
    <GoalInfo as RosMessage>::TYPE_INFO,
    <GoalStatus as RosMessage>::TYPE_INFO,
    <GoalStatusArray as RosMessage>::TYPE_INFO,
    <JointTolerance as RosMessage>::TYPE_INFO,
    <JointComponentTolerance as RosMessage>::TYPE_INFO,
    <JointTrajectoryControllerState as RosMessage>::TYPE_INFO,
    <KeyValue as RosMessage>::TYPE_INFO,
    <DiagnosticStatus as RosMessage>::TYPE_INFO,
    <DiagnosticArray as RosMessage>::TYPE_INFO,
    <FuzzyPdState as RosMessage>::TYPE_INFO,
    <AdaptiveState as RosMessage>::TYPE_INFO,
    <LifecycleState as RosMessage>::TYPE_INFO,
    <LifecycleTransition as RosMessage>::TYPE_INFO,
    <TransitionDescription as RosMessage>::TYPE_INFO,
    <TransitionEvent as RosMessage>::TYPE_INFO,
];

/// Look a type up by `pkg/msg/Name` or `pkg/Name`.
pub fn find_message(ros_type: &str) -> Option<&'static MessageInfo> {
    let (package, name) = split_type_name(ros_type)?;
    ALL_MESSAGES.iter().find(|m| m.package == package && m.name == name)
}

fn split_type_name(ros_type: &str) -> Option<(&str, &str)> {
    let parts: Vec<&str> = ros_type.split('/').collect();
    match parts.as_slice() {
        [p, n] => Some((p, n)),
        [p, "msg", n] => Some((p, n)),
        _ => None,
    }
}

/// A type the schema text needs but that has no vendored definition here.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no .msg definition for `{0}` (only the types in ALL_MESSAGES are known)")]
pub struct UnknownMessageType(pub String);

/// The `ros2msg` schema text rosbag2 (Jazzy, `LocalMessageDefinitionSource::get_full_text`)
/// stores for `ros_type`: the type's `.msg` text, then for each dependency not yet
/// written — depth first, each level's dependencies in sorted order — a newline, a line of
/// 80 `=`, `MSG: pkg/Name`, and that type's text. Dependencies are found the way rosbag2
/// finds them: the first word of each line (types without a package get the enclosing
/// package), primitives skipped.
pub fn ros2msg_full_text(ros_type: &str) -> Result<String, UnknownMessageType> {
    let root = find_message(ros_type).ok_or_else(|| UnknownMessageType(ros_type.to_string()))?;
    let mut seen = HashSet::new();
    append_recursive(root, &mut seen, 32)
}

fn append_recursive(info: &MessageInfo, seen: &mut HashSet<String>, depth: u32) -> Result<String, UnknownMessageType> {
    if depth == 0 {
        return Err(UnknownMessageType(format!(
            "{} (recursion too deep)",
            info.short_type()
        )));
    }
    let mut out = info.definition.to_string();
    for dep in msg_dependencies(info.definition, info.package) {
        if seen.insert(dep.clone()) {
            let dep_info = find_message(&dep).ok_or_else(|| UnknownMessageType(dep.clone()))?;
            out.push('\n');
            out.push_str(&"=".repeat(80));
            out.push_str("\nMSG: ");
            out.push_str(&dep);
            out.push('\n');
            out.push_str(&append_recursive(dep_info, seen, depth - 1)?);
        }
    }
    Ok(out)
}

const PRIMITIVE_TYPES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "string",
];

/// Non-primitive types a `.msg` text refers to, exactly as rosbag2 finds them: matches of
/// `(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+` (so comment lines never count), types
/// without `/` prefixed with `package/`, in sorted order.
pub fn msg_dependencies(text: &str, package: &str) -> BTreeSet<String> {
    let b = text.as_bytes();
    let is_word = |c: u8| c.is_ascii_alphanumeric() || c == b'_' || c == b'/';
    let is_space = |c: u8| matches!(c, b' ' | b'\t' | b'\n' | b'\r' | 0x0b | 0x0c);
    let mut deps = BTreeSet::new();
    let mut p = 0usize;
    while p <= b.len() {
        // (?:^|\n)
        let start = if p == 0 && (b.is_empty() || b[0] != b'\n') {
            Some(0)
        } else if p < b.len() && b[p] == b'\n' {
            Some(p + 1)
        } else {
            None
        };
        let Some(mut q) = start else {
            p += 1;
            continue;
        };
        while q < b.len() && is_space(b[q]) {
            q += 1;
        }
        let word_start = q;
        while q < b.len() && is_word(b[q]) {
            q += 1;
        }
        let word_end = q;
        let mut matched = None;
        if word_end > word_start {
            // optional [ ... ] group, then \s+
            let mut r = word_end;
            if r < b.len() && b[r] == b'[' {
                if let Some(close) = b[r..].iter().position(|&c| c == b']') {
                    let after = r + close + 1;
                    if after < b.len() && is_space(b[after]) {
                        r = after;
                    }
                }
            }
            if r < b.len() && is_space(b[r]) {
                while r < b.len() && is_space(b[r]) {
                    r += 1;
                }
                matched = Some(r);
            }
        }
        match matched {
            Some(end) => {
                let word = &text[word_start..word_end];
                if !PRIMITIVE_TYPES.contains(&word) {
                    if word.contains('/') {
                        deps.insert(word.to_string());
                    } else {
                        deps.insert(format!("{package}/{word}"));
                    }
                }
                p = end;
            }
            None => p += 1,
        }
    }
    deps
}

// ros2-client's marker trait for every message the nodes publish or subscribe.
impl ros2_client::Message for Time {}
impl ros2_client::Message for MultiArrayDimension {}
impl ros2_client::Message for MultiArrayLayout {}
impl ros2_client::Message for Float64MultiArray {}
impl ros2_client::Message for Duration {}
impl ros2_client::Message for Header {}
impl ros2_client::Message for Clock {}
impl ros2_client::Message for JointState {}
impl ros2_client::Message for JointTrajectoryPoint {}
impl ros2_client::Message for JointTrajectory {}
impl ros2_client::Message for JointTrajectoryControllerState {}
impl ros2_client::Message for KeyValue {}
impl ros2_client::Message for DiagnosticStatus {}
impl ros2_client::Message for DiagnosticArray {}
impl ros2_client::Message for FuzzyPdState {}
impl ros2_client::Message for AdaptiveState {}
impl ros2_client::Message for TransformStamped {}
impl ros2_client::Message for TfMessage {}
impl ros2_client::Message for StringMsg {}
impl ros2_client::Message for TransitionEvent {}

// ---- the CDR codec of a sample as it is on the wire and in a bag ----

/// Encapsulation header (CDR little endian, options 0) + CDR body of `value`.
pub fn encode_cdr<T: serde::Serialize>(value: &T) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    out.extend_from_slice(&ros2_client::dds::rustdds::RepresentationIdentifier::CDR_LE.to_bytes());
    out.extend_from_slice(&[0, 0]);
    ros2_client::dds::rustdds::serialization::to_writer_with_rep_id(
        &mut out,
        value,
        ros2_client::dds::rustdds::RepresentationIdentifier::CDR_LE,
    )
    .map_err(|e| format!("cannot encode: {e}"))?;
    Ok(out)
}

/// Decode a sample as it came off the wire (encapsulation header + CDR body).
pub fn decode_cdr<T: serde::de::DeserializeOwned>(raw: &[u8]) -> Result<T, String> {
    if raw.len() < 4 {
        return Err(format!("{} bytes: no encapsulation header", raw.len()));
    }
    let rep = ros2_client::dds::rustdds::RepresentationIdentifier::from_bytes(&raw[0..2]).map_err(|e| e.to_string())?;
    ros2_client::dds::rustdds::serialization::deserialize_from_cdr_with_rep_id::<T>(&raw[4..], rep)
        .map(|(v, _)| v)
        .map_err(|e| e.to_string())
}
