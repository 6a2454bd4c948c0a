//! `rpp_record` in one test binary: the rosbag2 fixture reproduced piece by piece, and the
//! bag writer (read back, split, repaired, reindexed). `cargo test --test record
//! <module>::`.

#[path = "../common/mod.rs"]
mod common;

mod fixture;
mod writer;
