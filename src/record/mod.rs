//! Recording topics to a rosbag2 directory (MCAP storage) as ROS 2 Jazzy writes it, for
//! the `rpp_record` node (`src/bin/rpp_record.rs`).
//!
//! * [`typehash`]: RIHS01 type description hashes (REP-2011, rosidl's algorithm).
//! * [`schema`]: the `ros2msg` schema text per type (full definition with dependencies).
//! * [`qos`], [`yaml`], [`metadata`]: `metadata.yaml` / the `rosbag2` metadata record in
//!   rosbag2's YAML form.
//! * [`writer`]: the bag writer (MCAP files via the `mcap` crate, splitting, flushing).
//! * [`mcap_scan`], [`reindex`]: reading cut-off MCAP files and repairing them.
//! * [`recorder`]: the DDS side (raw readers, discovery, the queue to the writer thread).
//! * [`cli`]: the command line.
//!
//! Checked against a bag written by the real ROS 2 Jazzy rosbag2 0.26.5
//! (`shared/fixtures/rosbag2-jazzy-mcap`, `tests/record/fixture.rs`).

pub mod bag_read;
pub mod cli;
pub mod mcap_scan;
pub mod metadata;
pub mod qos;
pub mod recorder;
pub mod reindex;
pub mod schema;
/// (The RIHS01 type hashes live in the ROS edge, where the nodes announce them.)
pub use crate::ros::typehash;
pub mod writer;
pub mod yaml;
