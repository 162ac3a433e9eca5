<?xml version="1.0"?>
<package format="3">
  <name>robot_urdf</name>
  <version>0.1.0</version>
  <description>The UR5 of example-robot-data mounted as in Locosim's lab 8, with the control-point frames and the wrist force/torque sensor joint.</description>
  <maintainer email="maintainers@locosim-l8.invalid">Locosim L8 maintainers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
</package>
