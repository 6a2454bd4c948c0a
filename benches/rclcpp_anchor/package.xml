<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rpp_anchor</name>
  <version>0.1.0</version>
  <description>Benchmark anchor for benches/bus_bench.py: a bare rclcpp node that answers each
    joint_states with one joint_commands (the CPU a minimal ROS 2 node pays for the topics)</description>
  <maintainer email="rpp_control@example.com">rpp_control</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <depend>rclcpp</depend>
  <depend>sensor_msgs</depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
