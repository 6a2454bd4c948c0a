"""ROS 2 launch file: the simulated plant and the controller (ROS 2 Jazzy).

    ros2 launch launch_scripts/rpp.launch.py [namespace:=/arm] [use_sim_time:=false]
        [gains_file:=launch_scripts/config/tuned_fuzzy_pd.yaml] [bin_dir:=target/release]

Each node is started as `EXE --ros-args -r __node:=NAME -r __ns:=NS --params-file /tmp/launch_params_XXXX`.
"""
import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)


def generate_launch_description():
    ns = LaunchConfiguration("namespace")
    sim_time = LaunchConfiguration("use_sim_time")
    gains = LaunchConfiguration("gains_file")
    bin_dir = LaunchConfiguration("bin_dir")
    use_sim_time = PythonExpression(["'", sim_time, "' == 'true'"])
    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="/"),
        DeclareLaunchArgument("use_sim_time", default_value="false"),
        DeclareLaunchArgument("gains_file", default_value=os.path.join(HERE, "config", "tuned_fuzzy_pd.yaml")),
        DeclareLaunchArgument("bin_dir", default_value=os.path.join(REPO, "target", "release")),
        Node(
            executable=[bin_dir, "/rpp_sim"],
            name="rpp_sim",
            namespace=ns,
            output="screen",
            parameters=[{"use_sim_time": use_sim_time}],
        ),
        Node(
            executable=[bin_dir, "/rpp_controller"],
            name="rpp_controller",
            namespace=ns,
            output="screen",
            parameters=[{"use_sim_time": use_sim_time, "gains_file": gains}],
        ),
    ])
