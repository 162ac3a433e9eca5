<?xml version="1.0"?>
<package format="3">
  <name>ros_impedance_controller</name>
  <version>0.1.0</version>
  <description>Locosim's ros_impedance_controller on PyBullet: joint PD + feed-forward (or a stiff position loop) on a simulated UR5, with Locosim's /set_pids and Gazebo-like services.</description>
  <maintainer email="maintainers@locosim-l8.invalid">Locosim L8 maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>message_runtime</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>robot_urdf</exec_depend>
  <test_depend>rostest</test_depend>
</package>
