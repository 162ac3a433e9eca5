<?xml version="1.0"?>
<!-- Live 3D view in the browser (meshcat) on 127.0.0.1 only; included by L8_admittance.launch and
     ros_impedance_controller_ur5.launch with viewer:=web. Not required: when it cannot start (port in
     use), it logs why and the lab runs on. From another machine: ssh -L 7000:127.0.0.1:7000 <host>. -->
<launch>
  <arg name="viewer" default="web" doc="web (the only kind)"/>
  <arg name="viewer_port" default="7000" doc="web port on 127.0.0.1, 0 = a free one (printed at start)"/>
  <arg name="world" default="tavolo" doc="world drawn: name or .yaml file, as the simulator's"/>
  <arg name="robot_name" default="ur5"/>
  <arg name="node_name" default="web_viewer"/>
  <arg name="plot" default="" doc="console fields (plot_topics' arguments, space-separated); empty: the exercise's preset"/>
  <arg name="exercise" default=""/>
  <node name="$(arg node_name)" pkg="robot_control" type="web_viewer_node.py" output="screen" required="false">
    <param name="mode" type="str" value="$(arg viewer)"/>
    <param name="viewer_port" type="str" value="$(arg viewer_port)"/>
    <param name="world" type="str" value="$(arg world)"/>
    <param name="robot_name" value="$(arg robot_name)"/>
    <param name="plot" type="str" value="$(arg plot)"/>
    <param name="exercise" type="str" value="$(arg exercise)"/>
  </node>
</launch>
