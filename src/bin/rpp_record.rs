fn main() {
    std::process::exit(rpp_control::record::cli::main());
}
