//! `rpp_sim`: the simulated RPP plant node (stands in for the hardware).
//! Usage: rpp_sim [--ros-args -p name:=value --params-file FILE -r __ns:=/arm]

fn main() {
    rpp_control::node::init_logging();
    if let Err(e) = rpp_control::node::sim::main(std::env::args().collect()) {
        eprintln!("rpp_sim: error: {e:#}");
        std::process::exit(2);
    }
}
