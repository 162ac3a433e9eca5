<?xml version="1.0"?>
<!--
  rviz for lab 8 (included by L8_admittance.launch rviz:=true, or on its own next to a running lab):
  robot_state_publisher (robot_description = robot_urdf/ur5.urdf, joint states from /ROBOT/joint_states),
  the static world -> base_link transform at the spawn, and rviz with robot_control/rviz/L8.rviz
  (RobotModel, TF, the lab's MarkerArray /vis, fixed frame world).
    roslaunch launch/L8_rviz.launch            # with a lab running on the same master
  On a machine without a display rviz is not started (gui:=false): the TF tree is still published,
  so an rviz on another host can show it.
-->
<launch>
  <arg name="robot_name" default="ur5"/>
  <arg name="gui" default="$(eval optenv('DISPLAY', '') != '' or optenv('WAYLAND_DISPLAY', '') != '')"
       doc="start rviz (default: when a display exists)"/>
  <arg name="urdf_path" default="$(find robot_urdf)/ur5.urdf"/>
  <arg name="config" default="$(find robot_control)/rviz/L8.rviz"/>
  <!-- world position of base_link, m: as the simulator's spawn_* (params.py robot_params['ur5']) -->
  <arg name="spawn_x" default="0.5"/>
  <arg name="spawn_y" default="0.35"/>
  <arg name="spawn_z" default="1.75"/>

  <param name="robot_description" textfile="$(arg urdf_path)"/>
  <node name="robot_state_publisher" pkg="robot_state_publisher" type="robot_state_publisher">
    <remap from="joint_states" to="/$(arg robot_name)/joint_states"/>
    <param name="publish_frequency" value="50.0"/>
  </node>
  <!-- args: x y z yaw pitch roll parent child (base_link is world-aligned) -->
  <node name="world_to_base_link" pkg="tf2_ros" type="static_transform_publisher"
        args="$(arg spawn_x) $(arg spawn_y) $(arg spawn_z) 0 0 0 world base_link"/>
  <node if="$(arg gui)" name="rviz" pkg="rviz" type="rviz" args="-d $(arg config)" required="false"/>
</launch>
