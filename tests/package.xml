<?xml version="1.0"?>
<package format="3">
  <name>l8_tests</name>
  <version>0.1.0</version>
  <description>Integration tests of the lab 8 workspace: rostest .test files and their test nodes (run by `make test`).</description>
  <maintainer email="maintainers@locosim-l8.invalid">Locosim L8 maintainers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rostest</exec_depend>
  <exec_depend>robot_control</exec_depend>
  <exec_depend>ros_impedance_controller</exec_depend>
</package>
