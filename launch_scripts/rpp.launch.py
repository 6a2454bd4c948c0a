"""ROS 2 launch file: the simulated plant and the controller (ROS 2 Jazzy).

Installed (colcon build; the file is share/rpp_control/launch/rpp.launch.py):

    ros2 launch rpp_control rpp.launch.py [namespace:=/arm] [use_sim_time:=false]
        [gains_file:=FILE] [publish_tf:=true] [rviz:=false] [autostart:=true] [bin_dir:=]
        [enclave_prefix:=]

runs the package executables rpp_sim/rpp_sim and rpp_control/rpp_controller.

From a checkout (no colcon needed, binaries from `cargo build --release`):

    ros2 launch launch_scripts/rpp.launch.py [namespace:=/arm] [use_sim_time:=false]
        [gains_file:=FILE] [publish_tf:=true] [rviz:=false] [autostart:=true]
        [bin_dir:=${CARGO_TARGET_DIR:-target}/release] [enclave_prefix:=]

Both nodes are managed (lifecycle) nodes, started as launch_ros `LifecycleNode`s (launch sees
their `transition_event`s and can send them `ChangeState` events). autostart:=true (default)
passes `lifecycle.autostart:=true`: each node configures and activates itself. With
autostart:=false they wait unconfigured for `ros2 lifecycle set /rpp_sim configure` (then
activate; the same for /rpp_controller) or a lifecycle manager.

publish_tf: rpp_sim's /tf and robot_description (the arm in RViz or Foxglove without
rpp_view). rviz:=true also starts `rviz2 -d config/rpp.rviz` (robot model, link frames,
fixed frame base_link) where rviz2 is installed, and says so where it is not.

enclave_prefix: SROS2 enclaves per node: a non-empty prefix P gives rpp_sim the enclave
P/rpp_sim and rpp_controller P/rpp_controller (`--ros-args --enclave`; `/` for the enclaves
launch_scripts/make_keystore.sh makes); empty (default): the root enclave `/`. Security
itself is ROS_SECURITY_ENABLE / ROS_SECURITY_STRATEGY / ROS_SECURITY_KEYSTORE in the
environment; `ros2 launch` needs an enclave of its own: secured, run it with
ROS_SECURITY_ENCLAVE_OVERRIDE=/rpp_launch (make_keystore.sh makes it), which the launch then
clears for the nodes when enclave_prefix is set (docs/security.md).

A non-empty bin_dir (the default in a checkout) runs BIN_DIR/rpp_sim and
BIN_DIR/rpp_controller by path; an empty one (the default when installed) the package
executables. Each node is started as
`EXE --ros-args -r __node:=NAME -r __ns:=NS --params-file /tmp/launch_params_XXXX`.
"""
import os
import shutil

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, LogInfo
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import EnvironmentVariable, LaunchConfiguration, PythonExpression
from launch_ros.actions import LifecycleNode

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
# A checkout has the Cargo workspace next to launch_scripts/; an installed copy lives in
# share/rpp_control/launch/ with its configuration in share/rpp_control/config/.
IN_CHECKOUT = os.path.isfile(os.path.join(REPO, "Cargo.toml")) and os.path.isdir(os.path.join(REPO, "sim_node"))


def _share_dir():
    try:
        from ament_index_python.packages import get_package_share_directory

        return get_package_share_directory("rpp_control")
    except Exception:  # not on the ament index (e.g. a copied file): beside this file
        return REPO


if IN_CHECKOUT:
    CONFIG = os.path.join(HERE, "config")
    BIN_DIR = os.path.join(os.environ.get("CARGO_TARGET_DIR") or os.path.join(REPO, "target"), "release")
else:
    CONFIG = os.path.join(_share_dir(), "config")
    BIN_DIR = ""


def generate_launch_description():
    ns = LaunchConfiguration("namespace")
    sim_time = LaunchConfiguration("use_sim_time")
    gains = LaunchConfiguration("gains_file")
    bin_dir = LaunchConfiguration("bin_dir")
    use_sim_time = PythonExpression(["'", sim_time, "' == 'true'"])
    by_path = PythonExpression(["'", bin_dir, "' != ''"])
    publish_tf = PythonExpression(["'", LaunchConfiguration("publish_tf"), "' == 'true'"])
    rviz = PythonExpression(["'", LaunchConfiguration("rviz"), "' == 'true'"])
    rviz2 = shutil.which("rviz2")
    rviz_config = os.path.join(CONFIG, "rpp.rviz")
    if rviz2:
        rviz_action = ExecuteProcess(cmd=[rviz2, "-d", rviz_config], output="screen", condition=IfCondition(rviz))
    else:
        rviz_action = LogInfo(msg="rviz:=true: rviz2 is not installed here (not on PATH); the nodes run without it. "
                              "Open " + rviz_config + " in RViz on a machine that has it, or watch with rpp_view "
                              "and Foxglove.", condition=IfCondition(rviz))
    autostart = PythonExpression(["'", LaunchConfiguration("autostart"), "' == 'true'"])
    prefix = LaunchConfiguration("enclave_prefix")

    def enclave(node):
        # P/node for a non-empty prefix P (one slash between), else the root enclave
        return ["--enclave", PythonExpression(["('", prefix, "'.rstrip('/') + '/", node, "') if '", prefix,
                                               "' else '/'"])]

    # `ros2 launch` is itself a node: secured, it runs with ROS_SECURITY_ENCLAVE_OVERRIDE=/rpp_launch,
    # which the nodes would inherit and which would win over their --enclave; with a prefix the
    # launch clears it for them (an empty override is no override)
    node_env = {"ROS_SECURITY_ENCLAVE_OVERRIDE": PythonExpression(
        ["'' if '", prefix, "' else '", EnvironmentVariable("ROS_SECURITY_ENCLAVE_OVERRIDE", default_value=""), "'"])}
    sim_params = [{"use_sim_time": use_sim_time, "publish_tf": publish_tf, "lifecycle.autostart": autostart}]
    ctl_params = [{"use_sim_time": use_sim_time, "gains_file": gains, "lifecycle.autostart": autostart}]
    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="/"),
        DeclareLaunchArgument("use_sim_time", default_value="false"),
        DeclareLaunchArgument("publish_tf", default_value="true",
                              description="rpp_sim publishes /tf and robot_description (transient local)"),
        DeclareLaunchArgument("autostart", default_value="true",
                              description="the nodes configure and activate themselves; false: they wait "
                              "unconfigured for `ros2 lifecycle set` or a lifecycle manager"),
        DeclareLaunchArgument("rviz", default_value="false",
                              description="also start rviz2 with config/rpp.rviz (where rviz2 is installed)"),
        rviz_action,
        # "" = the controller's built-in defaults, which are the shipped tuned_fuzzy_pd.yaml
        # (the file itself is keyed by node name, so it would not match under a namespace)
        DeclareLaunchArgument(
            "gains_file",
            default_value="",
            description="gain file (rpp_tune's format) for rpp_controller; default: the shipped tuned gains "
            + os.path.join(CONFIG, "tuned_fuzzy_pd.yaml") + ", built in",
        ),
        DeclareLaunchArgument(
            "enclave_prefix",
            default_value="",
            description="SROS2: a prefix P gives the nodes the enclaves P/rpp_sim and P/rpp_controller; "
            "empty: the root enclave /",
        ),
        DeclareLaunchArgument(
            "bin_dir",
            default_value=BIN_DIR,
            description="directory holding rpp_sim and rpp_controller; empty: the installed package executables",
        ),
        # installed package executables (lib/rpp_sim/rpp_sim, lib/rpp_control/rpp_controller)
        LifecycleNode(
            package="rpp_sim",
            executable="rpp_sim",
            name="rpp_sim",
            namespace=ns,
            output="screen",
            parameters=sim_params,
            ros_arguments=enclave("rpp_sim"),
            additional_env=node_env,
            condition=UnlessCondition(by_path),
        ),
        LifecycleNode(
            package="rpp_control",
            executable="rpp_controller",
            name="rpp_controller",
            namespace=ns,
            output="screen",
            parameters=ctl_params,
            ros_arguments=enclave("rpp_controller"),
            additional_env=node_env,
            condition=UnlessCondition(by_path),
        ),
        # executables by path (a checkout's cargo build, or an explicit bin_dir)
        LifecycleNode(
            executable=[bin_dir, "/rpp_sim"],
            name="rpp_sim",
            namespace=ns,
            output="screen",
            parameters=sim_params,
            ros_arguments=enclave("rpp_sim"),
            additional_env=node_env,
            condition=IfCondition(by_path),
        ),
        LifecycleNode(
            executable=[bin_dir, "/rpp_controller"],
            name="rpp_controller",
            namespace=ns,
            output="screen",
            parameters=ctl_params,
            ros_arguments=enclave("rpp_controller"),
            additional_env=node_env,
            condition=IfCondition(by_path),
        ),
    ])
