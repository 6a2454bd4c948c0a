# MoveIt 2 (moveit_simple_controller_manager) driving rpp_controller through its
# `~/follow_joint_trajectory` action (control_msgs/action/FollowJointTrajectory): use this as
# the moveit_config's controllers file. MoveIt's action name is <controller>/<action_ns>,
# here /rpp_controller/follow_joint_trajectory (prefix the controller name with the
# namespace if the nodes run in one). tests/ros2/test_action.py checks it against the
# served action and the controller's joints.
moveit_controller_manager: moveit_simple_controller_manager/MoveItSimpleControllerManager
moveit_simple_controller_manager:
  controller_names:
    - rpp_controller
  rpp_controller:
    type: FollowJointTrajectory
    action_ns: follow_joint_trajectory
    default: true
    joints:
      - theta1
      - d2
      - d3
