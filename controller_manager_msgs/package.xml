<?xml version="1.0"?>
<package format="3">
  <name>controller_manager_msgs</name>
  <version>0.19.6</version>
  <description>Stand-in for ros_control's controller_manager_msgs where the system has none (Debian 12): the same
    message and service definitions as ROS Noetic's, so the same md5 sums. `make setup` builds this package only
    when the system lacks controller_manager_msgs (a CATKIN_IGNORE file here otherwise): on Noetic the system
    package is used.</description>
  <maintainer email="maintainers@locosim-l8.invalid">Locosim L8 maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <depend>std_msgs</depend>
  <exec_depend>message_runtime</exec_depend>
</package>
