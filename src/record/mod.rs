//! rosbag2 (MCAP) recording; see `rpp_record`.
pub mod typehash;

pub mod cli {
    pub fn main() -> i32 {
        0
    }
}
