<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 access policy of the rpp_control nodes (sros2 policy format 0.2.0), for
     `ros2 security create_permission KEYSTORE ENCLAVE this-file` (launch_scripts/make_keystore.sh).
     Each enclave gets exactly its node's topics, services and actions (names relative to the
     node's namespace, `~/` = the node's own); every node also has the standard ones (rosout,
     parameter_events, the parameter services, Jazzy's get_type_description). sros2 adds
     ros_discovery_info by itself. /operator sends setpoints (topic and action) and sets
     parameters; /observer may only read. -->
<policy version="0.2.0" xmlns:xi="http://www.w3.org/2001/XInclude">
  <enclaves>
    <enclave path="/rpp_controller">
      <profiles>
        <profile ns="/" node="rpp_controller">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>joint_commands</topic>
            <topic>~/controller_state</topic>
            <topic>~/fuzzy_state</topic>
            <topic>~/adaptive_state</topic>
            <topic>~/transition_event</topic>
            <topic>/diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>joint_states</topic>
            <topic>~/joint_trajectory</topic>
            <topic>/clock</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
          <actions execute="ALLOW">
            <action>~/follow_joint_trajectory</action>
          </actions>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/rpp_sim">
      <profiles>
        <profile ns="/" node="rpp_sim">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>joint_states</topic>
            <topic>/clock</topic>
            <topic>/tf</topic>
            <topic>robot_description</topic>
            <topic>~/transition_event</topic>
            <topic>/diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>joint_commands</topic>
            <topic>/clock</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/rpp_record">
      <profiles>
        <profile ns="/" node="rpp_record">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>joint_states</topic>
            <topic>joint_commands</topic>
            <topic>rpp_controller/joint_trajectory</topic>
            <topic>rpp_controller/controller_state</topic>
            <topic>rpp_controller/fuzzy_state</topic>
            <topic>rpp_controller/adaptive_state</topic>
            <topic>/diagnostics</topic>
            <topic>/clock</topic>
            <topic>/tf</topic>
            <topic>robot_description</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/rpp_view">
      <profiles>
        <profile ns="/" node="rpp_view">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/tf</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>joint_states</topic>
            <topic>joint_commands</topic>
            <topic>rpp_controller/joint_trajectory</topic>
            <topic>rpp_controller/controller_state</topic>
            <topic>rpp_controller/fuzzy_state</topic>
            <topic>rpp_controller/adaptive_state</topic>
            <topic>/diagnostics</topic>
            <topic>/clock</topic>
            <topic>/tf</topic>
            <topic>robot_description</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/rpp_launch">
      <profiles>
        <!-- `ros2 launch launch_scripts/rpp.launch.py enclave_prefix:=/` itself (launch_ros's
             node watches and drives the LifecycleNodes): ROS_SECURITY_ENCLAVE_OVERRIDE=/rpp_launch -->
        <profile ns="/" node="*">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>rpp_sim/transition_event</topic>
            <topic>rpp_controller/transition_event</topic>
          </topics>
          <services request="ALLOW">
            <service>rpp_sim/change_state</service>
            <service>rpp_sim/get_state</service>
            <service>rpp_controller/change_state</service>
            <service>rpp_controller/get_state</service>
          </services>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/operator">
      <profiles>
        <!-- setpoint scripts (send_setpoint.py) and ros2 CLI calls under this enclave -->
        <profile ns="/" node="*">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>rpp_controller/joint_trajectory</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>joint_states</topic>
            <topic>rpp_controller/controller_state</topic>
            <topic>rpp_controller/fuzzy_state</topic>
            <topic>rpp_controller/adaptive_state</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services request="ALLOW">
            <service>rpp_controller/describe_parameters</service>
            <service>rpp_controller/get_parameter_types</service>
            <service>rpp_controller/get_parameters</service>
            <service>rpp_controller/list_parameters</service>
            <service>rpp_controller/set_parameters</service>
            <service>rpp_controller/set_parameters_atomically</service>
            <service>rpp_controller/change_state</service>
            <service>rpp_controller/get_state</service>
            <service>rpp_sim/get_parameters</service>
            <service>rpp_sim/list_parameters</service>
            <service>rpp_sim/get_state</service>
          </services>
          <actions call="ALLOW">
            <action>rpp_controller/follow_joint_trajectory</action>
          </actions>
          <services reply="ALLOW">
            <!-- the tool's own node (rclpy starts these by itself) -->
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/observer">
      <profiles>
        <!-- may only read: monitors, ros2 topic echo, dashboards -->
        <profile ns="/" node="*">
          <topics publish="ALLOW">
            <!-- every rclpy node publishes these two of its own -->
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>joint_states</topic>
            <topic>joint_commands</topic>
            <topic>rpp_controller/controller_state</topic>
            <topic>rpp_controller/fuzzy_state</topic>
            <topic>rpp_controller/adaptive_state</topic>
            <topic>/diagnostics</topic>
            <topic>/tf</topic>
            <topic>robot_description</topic>
          </topics>
          <services reply="ALLOW">
            <!-- Jazzy's type-description service of the tool's own node (rcl starts it);
                 read-only tools run without parameter services (ros2cli does so) -->
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
