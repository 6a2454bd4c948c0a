<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rpp_sim</name>
  <version>0.1.0</version>
  <description>Simulated RPP arm: a ROS 2 node (Rust, ros2-client) around rpp_control's plant model. Built with cargo from the repository's Cargo workspace.</description>
  <maintainer email="rpp_control@example.com">rpp_control maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>

  <!-- The Rust library rpp_control comes from the Cargo workspace (a path dependency),
       not from the ROS package rpp_control, so there is no ROS dependency on it (the
       ROS package rpp_control exec-depends on this one for its launch file). -->
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
