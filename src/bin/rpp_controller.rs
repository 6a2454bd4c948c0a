//! `rpp_controller`: the fixed-rate inverse-dynamics fuzzy-PD controller node.
//! Usage: rpp_controller [--ros-args -p name:=value --params-file FILE -r __ns:=/arm -r __node:=NAME]

fn main() {
    rpp_control::node::init_logging();
    if let Err(e) = rpp_control::node::controller::main(std::env::args().collect()) {
        eprintln!("rpp_controller: error: {e:#}");
        std::process::exit(2);
    }
}
