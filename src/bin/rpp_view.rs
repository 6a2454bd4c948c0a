//! `rpp_view`: a Foxglove WebSocket server relaying the rpp_control topics live, plus
//! `robot_description` and `/tf`.
//! Usage: rpp_view [TOPIC...] [-a] [--address A] [--port P] [--ns NS] [--tf-period S]
//!        [--model SPEC] [--ros-args -r __ns:=/arm]

fn main() {
    std::process::exit(rpp_control::view::cli::main());
}
