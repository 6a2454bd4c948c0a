#[test]
fn scratch() {
    for t in [
        "rosgraph_msgs/msg/Clock",
        "diagnostic_msgs/msg/DiagnosticArray",
        "sensor_msgs/msg/JointState",
        "trajectory_msgs/msg/JointTrajectory",
    ] {
        println!("{t} {}", rpp_control::record::typehash::type_hash(t).unwrap());
        let s = rpp_control::ros::msgs::ros2msg_full_text(t).unwrap();
        std::fs::write(format!("/tmp/rt/{}.txt", t.replace('/', "__")), s).unwrap();
    }
}
