<?xml version="1.0"?>
<!-- ur_robot_driver for a real UR5e in the namespace the lab expects (/ur5), with a controllers file that has
     joint_group_pos_controller. Needs ROS Noetic and ur_robot_driver (not available on Debian 12; not run by
     make test: the simulator's driver:=ur stands in for it there).
       roslaunch launch/ur5e_driver.launch robot_ip:=192.0.2.3 controller_config_file:=$PWD/my_ur5e_controllers.yaml -->
<launch>
  <arg name="robot_ip"/>
  <arg name="robot_name" default="ur5"/>
  <arg name="controller_config_file" doc="ur_robot_driver's ur5e_controllers.yaml plus joint_group_pos_controller"/>
  <arg name="kinematics_config" default="$(find ur_description)/config/ur5e/default_kinematics.yaml"/>
  <group ns="$(arg robot_name)">
    <include file="$(find ur_robot_driver)/launch/ur5e_bringup.launch">
      <arg name="robot_ip" value="$(arg robot_ip)"/>
      <arg name="controller_config_file" value="$(arg controller_config_file)"/>
      <arg name="kinematics_config" value="$(arg kinematics_config)"/>
    </include>
  </group>
</launch>
