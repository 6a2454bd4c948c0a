//! RIHS01 type hashes announced in USER_DATA (issue 8): computed from the vendored
//! definitions, checked against the hashes `rosidl` wrote into ROS 2 Jazzy's
//! `share/<pkg>/{msg,srv}/<Type>.json` (copied here; an independent implementation), and,
//! where a Jazzy install is present, against every one of its JSON files we can hash.

use rpp_control::ros::type_hashes::{dds_type_hashes, ros_type_hash, user_data_for};

/// From ROS 2 Jazzy's `share/*/{msg,srv,action}/*.json`.
const JAZZY: &[(&str, &str)] = &[
    // the action of issue 19: share/control_msgs/action/FollowJointTrajectory.json and
    // share/action_msgs/{msg,srv}/*.json (every type_hashes entry)
    (
        "control_msgs/action/FollowJointTrajectory",
        "RIHS01_738ebcb7a2d7cfa42f9f1001cc99ce3a4383d1cfe508015d9be8485e4b1c66f6",
    ),
    (
        "control_msgs/action/FollowJointTrajectory_Feedback",
        "RIHS01_3fd0aaecf71725121ae1ff7f01098a5e0da581e672be18a6b2c286cb43d96b49",
    ),
    (
        "control_msgs/action/FollowJointTrajectory_FeedbackMessage",
        "RIHS01_80398fcb9674a79081a9906e2ccf0c804dd7cb15e22e362e606ee87186beab71",
    ),
    (
        "control_msgs/action/FollowJointTrajectory_GetResult",
        "RIHS01_e3ceb38e3e1867c8dc0f46014df26e90eb93422f27e9e97f936e07f94be4bc8b",
    ),
    (
        "control_msgs/action/FollowJointTrajectory_GetResult_Event",
        "RIHS01_43161a489e52daaa5bbc2fa74f73f1804d099574fcf8f819170807d75472662a",
    ),
    (
        "control_msgs/action/FollowJointTrajectory_GetResult_Request",
        "RIHS01_ecf7ea8463d3beec7084bca75216d0b01b87b6e1e4e09679bb26093041efcbe9",
    ),
    (
        "control_msgs/action/FollowJointTrajectory_GetResult_Response",
        "RIHS01_08eefbaa146ce02ba45898d5e99160afd6c4c54a30d159aee0f2ca6035b1580f",
    ),
    (
        "control_msgs/action/FollowJointTrajectory_Goal",
        "RIHS01_8a9060704b269608f5a340934cc26e66869dd14bdac29e2e7fd9ec8b9882d205",
    ),
    (
        "control_msgs/action/FollowJointTrajectory_Result",
        "RIHS01_8002e99ed2c14c6faa522f2a93c26d744c5982f254f9e98ff9c6f19789bdb220",
    ),
    (
        "control_msgs/action/FollowJointTrajectory_SendGoal",
        "RIHS01_b13789dddc325a7a962825c45e28c77d37237ec129dd0c34dc5994562938c57f",
    ),
    (
        "control_msgs/action/FollowJointTrajectory_SendGoal_Event",
        "RIHS01_906dd566308db02673c73c654f69bdd84738589629c1bc2841ddb49059ed1c6f",
    ),
    (
        "control_msgs/action/FollowJointTrajectory_SendGoal_Request",
        "RIHS01_179c93691f1f6d1d115881ff88c3917b7cc6eac2ba4bf56766cc7c4389e19ef1",
    ),
    (
        "control_msgs/action/FollowJointTrajectory_SendGoal_Response",
        "RIHS01_e6a48ba740ae254500129a877f0b071be8663a115da1a539b74599cc97921fbf",
    ),
    (
        "control_msgs/msg/JointComponentTolerance",
        "RIHS01_739ea7566931944d33830fa10f1bf5e7a7fbdc3172bce7a7eaac642bd6e3ffa4",
    ),
    (
        "control_msgs/msg/JointTolerance",
        "RIHS01_c254f9cece0f3b733017b6990fd46d1326e25242d6b8844398c97d9a88e7d648",
    ),
    (
        "trajectory_msgs/msg/MultiDOFJointTrajectory",
        "RIHS01_3a18fd095292a65cfde8833c72985a30af981f3ec44494655c6267262b443a4a",
    ),
    (
        "unique_identifier_msgs/msg/UUID",
        "RIHS01_1b8e8aca958cbea28fe6ef60bf6c19b683c97a9ef60bb34752067d0f2f7ab437",
    ),
    (
        "action_msgs/srv/CancelGoal",
        "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a",
    ),
    (
        "action_msgs/msg/GoalInfo",
        "RIHS01_6398fe763154554353930716b225947f93b672f0fb2e49fdd01bb7a7e37933e9",
    ),
    (
        "action_msgs/srv/CancelGoal_Event",
        "RIHS01_178f81615ce6be41ad328211d7a56b08b00e73f41f0b8aec256b2f3ff97a5e7e",
    ),
    (
        "action_msgs/srv/CancelGoal_Request",
        "RIHS01_3d3c84653c1f96918086887e1dcb236faec88b81a5b14fd4cf4840065bcdf8af",
    ),
    (
        "action_msgs/srv/CancelGoal_Response",
        "RIHS01_35e682cf3f510e83c70a82a4aac888496dedee56773bf9d8e5e0aa81f9e1c960",
    ),
    (
        "action_msgs/msg/GoalStatusArray",
        "RIHS01_6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e",
    ),
    (
        "action_msgs/msg/GoalStatus",
        "RIHS01_32f4cfd717735d17657e1178f24431c1ce996c878c515230f6c5b3476819dbb9",
    ),
    (
        "rcl_interfaces/srv/DescribeParameters",
        "RIHS01_845b484d71eb0673dae682f2e3ba3c4851a65a3dcfb97bddd82c5b57e91e4cff",
    ),
    (
        "rcl_interfaces/srv/GetParameterTypes",
        "RIHS01_da199c878688b3e530bdfe3ca8f74cb9fa0c303101e980a9e8f260e25e1c80ca",
    ),
    (
        "rcl_interfaces/srv/GetParameters",
        "RIHS01_bf9803d5c74cf989a5de3e0c2e99444599a627c7ff75f97b8c05b01003675cbc",
    ),
    (
        "rcl_interfaces/srv/ListParameters",
        "RIHS01_3e6062bfbb27bfb8730d4cef2558221f51a11646d78e7bb30a1e83afac3aad9d",
    ),
    (
        "rcl_interfaces/srv/SetParameters",
        "RIHS01_56eed9a67e169f9cb6c1f987bc88f868c14a8fc9f743a263bc734c154015d7e0",
    ),
    (
        "rcl_interfaces/srv/SetParametersAtomically",
        "RIHS01_0e192ef259c07fc3c07a13191d27002222e65e00ccec653ca05e856f79285fcd",
    ),
    (
        "rcl_interfaces/msg/ParameterEvent",
        "RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204",
    ),
    (
        "rcl_interfaces/msg/Log",
        "RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac",
    ),
    (
        "rmw_dds_common/msg/ParticipantEntitiesInfo",
        "RIHS01_91a0593bacdcc50ea9bdcf849a938b128412cc1ea821245c663bcd26f83c295e",
    ),
    (
        "sensor_msgs/msg/JointState",
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
    ),
    (
        "trajectory_msgs/msg/JointTrajectory",
        "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e",
    ),
    (
        "control_msgs/msg/JointTrajectoryControllerState",
        "RIHS01_51d8dd89cc624cbe9daaeeb4d80d6de9b86168ffdc3be41fefc0953e3c26e480",
    ),
    (
        "diagnostic_msgs/msg/DiagnosticArray",
        "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
    ),
    (
        "rosgraph_msgs/msg/Clock",
        "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
    ),
    (
        "builtin_interfaces/msg/Time",
        "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
    ),
];

/// The custom rpp_msgs types, hashed by Jazzy's own rosidl (`rosidl_adapter.msg.convert_msg_to_idl`
/// on `msgs/msg/<Type>.msg`, then `rosidl_generator_type_description.generate_type_hash` with
/// the bundle's `std_msgs`/`builtin_interfaces` JSON; the shared Jazzy bundle, 2026-12-16).
/// Comments do not enter the hash; a field change must update these.
const RPP_MSGS_ROSIDL: &[(&str, &str)] = &[
    (
        "rpp_msgs/msg/FuzzyPdState",
        "RIHS01_06d6b5ff189c1b32b9d17e4c61530b57b8072ad5b842250485c285d59ae521ba",
    ),
    (
        "rpp_msgs/msg/AdaptiveState",
        "RIHS01_59102a5474b395f53bc633808d122e5af1b2a6e8649cb181ebce7230c97e2497",
    ),
];

#[test]
fn rpp_msgs_hashes_equal_rosidl_ones() {
    for (ty, want) in RPP_MSGS_ROSIDL {
        assert_eq!(ros_type_hash(ty).unwrap(), *want, "{ty}");
    }
    let all = dds_type_hashes().unwrap();
    let got = all
        .iter()
        .find(|(d, _)| d == "rpp_msgs::msg::dds_::AdaptiveState_")
        .map(|(_, h)| h.as_str());
    assert_eq!(got, Some(RPP_MSGS_ROSIDL[1].1), "AdaptiveState's USER_DATA hash");
}

#[test]
fn hashes_equal_rosidl_ones() {
    for (ty, want) in JAZZY {
        assert_eq!(ros_type_hash(ty).unwrap(), *want, "{ty}");
    }
}

#[test]
fn service_endpoints_carry_the_request_and_response_hashes() {
    let all = dds_type_hashes().unwrap();
    let get = |dds: &str| all.iter().find(|(d, _)| d == dds).map(|(_, h)| h.clone()).unwrap();
    // what rclpy's own parameter servers announce on rq/…Request and rr/…Reply (Jazzy's
    // GetParameters.json; tests/ros2 compares with a live rclpy node under both RMWs)
    assert_eq!(
        get("rcl_interfaces::srv::dds_::GetParameters_Request_"),
        "RIHS01_135a9e1c3d7cebef792f6687d7ddf99949b21a0bd9a320d863a9110a3f5cf4d6"
    );
    assert_eq!(
        get("rcl_interfaces::srv::dds_::GetParameters_Response_"),
        "RIHS01_9fa773b46e39cc5d02db6224d8fd520bb9caeeffc2b27c96c1e59431baba9f2a"
    );
    // the service type itself hashes differently and is on neither topic
    assert_eq!(
        ros_type_hash("rcl_interfaces/srv/GetParameters").unwrap(),
        "RIHS01_bf9803d5c74cf989a5de3e0c2e99444599a627c7ff75f97b8c05b01003675cbc"
    );
    assert_eq!(
        get("sensor_msgs::msg::dds_::JointState_"),
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
    );
    // the action's endpoints (what rclpy's action server announces, seen on the wire)
    assert_eq!(
        get("control_msgs::action::dds_::FollowJointTrajectory_SendGoal_Request_"),
        "RIHS01_179c93691f1f6d1d115881ff88c3917b7cc6eac2ba4bf56766cc7c4389e19ef1"
    );
    assert_eq!(
        get("control_msgs::action::dds_::FollowJointTrajectory_FeedbackMessage_"),
        "RIHS01_80398fcb9674a79081a9906e2ccf0c804dd7cb15e22e362e606ee87186beab71"
    );
    assert_eq!(
        get("action_msgs::srv::dds_::CancelGoal_Response_"),
        "RIHS01_35e682cf3f510e83c70a82a4aac888496dedee56773bf9d8e5e0aa81f9e1c960"
    );
    assert_eq!(
        get("action_msgs::msg::dds_::GoalStatusArray_"),
        "RIHS01_6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e"
    );
    // every internal type of ros2-client has one
    for dds in [
        "rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_",
        "rcl_interfaces::msg::dds_::ParameterEvent_",
        "rcl_interfaces::msg::dds_::Log_",
        "builtin_interfaces::msg::dds_::Time_",
        "rpp_msgs::msg::dds_::FuzzyPdState_",
        "rpp_msgs::msg::dds_::AdaptiveState_",
    ] {
        assert!(get(dds).starts_with("RIHS01_"), "{dds}");
    }
}

#[test]
fn user_data_is_rmw_format() {
    let h = "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e";
    assert_eq!(user_data_for(h), format!("typehash={h};").into_bytes());
}

/// With a Jazzy install (`ROS2_JAZZY_ROOT` from env.sh, or `AMENT_PREFIX_PATH`), every
/// `share/<pkg>/{msg,srv,action}/<Type>.json` entry whose type we know must give the same hash.
#[test]
fn hashes_equal_installed_jazzy_json() {
    let roots: Vec<std::path::PathBuf> = std::env::var("AMENT_PREFIX_PATH")
        .unwrap_or_default()
        .split(':')
        .filter(|s| !s.is_empty())
        .map(|s| std::path::PathBuf::from(s).join("share"))
        .collect();
    let mut checked = 0;
    for root in roots {
        let Ok(pkgs) = std::fs::read_dir(&root) else { continue };
        for pkg in pkgs.flatten() {
            for kind in ["msg", "srv", "action"] {
                let Ok(files) = std::fs::read_dir(pkg.path().join(kind)) else {
                    continue;
                };
                for f in files.flatten() {
                    let p = f.path();
                    if p.extension().and_then(|e| e.to_str()) != Some("json") {
                        continue;
                    }
                    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
                    // every entry: the type and (for a service or action) its synthesised ones
                    for h in v["type_hashes"].as_array().into_iter().flatten() {
                        let ty = h["type_name"].as_str().unwrap();
                        if let Ok(ours) = ros_type_hash(ty) {
                            assert_eq!(ours, h["hash_string"].as_str().unwrap(), "{}: {ty}", p.display());
                            checked += 1;
                        }
                    }
                }
            }
        }
    }
    eprintln!("checked {checked} installed type descriptions");
}
