<?xml version="1.0"?>
<package format="3">
  <name>robot_control</name>
  <version>0.1.0</version>
  <description>Locosim's robot_control for lab 8 (admittance control and potential-field planning on a UR5): BaseControllerFixed, components and the lab node.</description>
  <maintainer email="maintainers@locosim-l8.invalid">Locosim L8 maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>roslaunch</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosbag</exec_depend>
  <exec_depend>ros_impedance_controller</exec_depend>
  <exec_depend>robot_urdf</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>rviz</exec_depend>
  <test_depend>rostest</test_depend>
</package>
