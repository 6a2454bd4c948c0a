//! Offered QoS profiles in rosbag2's YAML form (`offered_qos_profiles`).
//!
//! rosbag2 stores, per topic, the QoS of the publishers it discovered
//! (`rmw_get_publishers_info_by_topic`). DDS discovery does not carry the history, so
//! those profiles read `history: unknown, depth: 0`; durations are `{sec, nsec}` with the
//! infinite duration as `RMW_DURATION_INFINITE` = 9223372036 s 854775807 ns. Policies a
//! publisher did not send take their DDS defaults for writers (reliable, volatile, no
//! deadline, no lifespan, automatic liveliness with an infinite lease).

use ros2_client::dds::rustdds::{policy, Duration as DdsDuration, QosPolicies};

use super::yaml::Yaml;

/// `RMW_DURATION_INFINITE` as `(sec, nsec)`.
pub const INFINITE: (i64, i64) = (9_223_372_036, 854_775_807);

/// One entry of `offered_qos_profiles`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct QosProfileYaml {
    pub history: &'static str,
    pub depth: u64,
    pub reliability: &'static str,
    pub durability: &'static str,
    pub deadline: (i64, i64),
    pub lifespan: (i64, i64),
    pub liveliness: &'static str,
    pub liveliness_lease_duration: (i64, i64),
    pub avoid_ros_namespace_conventions: bool,
}

impl Default for QosProfileYaml {
    /// What rosbag2 reports for an rclpy/rclcpp publisher with default QoS.
    fn default() -> Self {
        Self {
            history: "unknown",
            depth: 0,
            reliability: "reliable",
            durability: "volatile",
            deadline: INFINITE,
            lifespan: INFINITE,
            liveliness: "automatic",
            liveliness_lease_duration: INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }
}

/// `(sec, nsec)` of a DDS duration, infinite as [`INFINITE`].
pub fn duration_parts(d: DdsDuration) -> (i64, i64) {
    if d == DdsDuration::INFINITE {
        return INFINITE;
    }
    // RTPS durations are in 2^-32 s; undo the truncation of a whole number of µs.
    let mut ns = d.to_nanoseconds();
    if (ns + 1) % 1000 == 0 {
        ns += 1;
    }
    (ns.div_euclid(1_000_000_000), ns.rem_euclid(1_000_000_000))
}

impl QosProfileYaml {
    /// The profile rosbag2 would report for a discovered publisher with these QoS.
    pub fn from_discovered(q: &QosPolicies) -> Self {
        let mut p = Self::default();
        if let Some(h) = q.history() {
            match h {
                policy::History::KeepLast { depth } => {
                    p.history = "keep_last";
                    p.depth = depth.max(0) as u64;
                }
                policy::History::KeepAll => p.history = "keep_all",
            }
        }
        if let Some(r) = q.reliability() {
            p.reliability = match r {
                policy::Reliability::BestEffort => "best_effort",
                policy::Reliability::Reliable { .. } => "reliable",
            };
        }
        if let Some(d) = q.durability() {
            p.durability = match d {
                policy::Durability::Volatile => "volatile",
                policy::Durability::TransientLocal => "transient_local",
                // ROS 2 has no transient/persistent: rmw reports them as unknown
                policy::Durability::Transient | policy::Durability::Persistent => "unknown",
            };
        }
        if let Some(policy::Deadline(d)) = q.deadline() {
            p.deadline = duration_parts(d);
        }
        if let Some(l) = q.lifespan() {
            p.lifespan = duration_parts(l.duration);
        }
        if let Some(l) = q.liveliness() {
            let (kind, lease) = match l {
                policy::Liveliness::Automatic { lease_duration } => ("automatic", lease_duration),
                policy::Liveliness::ManualByTopic { lease_duration } => ("manual_by_topic", lease_duration),
                policy::Liveliness::ManualByParticipant { lease_duration } => ("unknown", lease_duration),
            };
            p.liveliness = kind;
            p.liveliness_lease_duration = duration_parts(lease);
        }
        p
    }

    pub fn to_yaml(&self) -> Yaml {
        let dur = |(sec, nsec): (i64, i64)| Yaml::map([("sec", Yaml::int(sec)), ("nsec", Yaml::int(nsec))]);
        Yaml::map([
            ("history", Yaml::str(self.history)),
            ("depth", Yaml::int(self.depth)),
            ("reliability", Yaml::str(self.reliability)),
            ("durability", Yaml::str(self.durability)),
            ("deadline", dur(self.deadline)),
            ("lifespan", dur(self.lifespan)),
            ("liveliness", Yaml::str(self.liveliness)),
            ("liveliness_lease_duration", dur(self.liveliness_lease_duration)),
            (
                "avoid_ros_namespace_conventions",
                Yaml::bool(self.avoid_ros_namespace_conventions),
            ),
        ])
    }
}

/// The list as a YAML sequence.
pub fn profiles_yaml(profiles: &[QosProfileYaml]) -> Yaml {
    Yaml::Seq(profiles.iter().map(QosProfileYaml::to_yaml).collect())
}
