<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rpp_control</name>
  <version>0.1.0</version>
  <description>Inverse-dynamics fuzzy-PD control of an RPP (cylindrical) arm, PSO-tuned, on ROS 2 (Rust, ros2-client): the rpp_controller node, rpp_tune, rpp_model, rpp_record, rpp_view (Foxglove live view), the launch file and the parameter files. Built with cargo from the repository root.</description>
  <maintainer email="rpp_control@example.com">rpp_control maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>

  <!-- The nodes speak DDS themselves (ros2-client/RustDDS) and link no ROS library;
       the message packages are needed at run time by the ROS 2 tools talking to them
       (ros2 topic echo, ros2 bag, rclpy scripts). -->
  <exec_depend>rpp_msgs</exec_depend>
  <exec_depend>rpp_sim</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
