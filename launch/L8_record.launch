<?xml version="1.0"?>
<!-- rosbag of every lab topic into the results folder (included by L8_admittance.launch record:=true). -->
<launch>
  <arg name="results_dir"/>
  <arg name="robot_name" default="ur5"/>
  <node name="L8_record" pkg="rosbag" type="record" output="log"
        launch-prefix="bash -c 'mkdir -p $(arg results_dir) &amp;&amp; exec &quot;$0&quot; &quot;$@&quot;'"
        args="-O $(arg results_dir)/L8.bag --lz4 /command /$(arg robot_name)/joint_states /$(arg robot_name)/wrench /$(arg robot_name)/ee_pose /$(arg robot_name)/ee_pose_des /$(arg robot_name)/contact_force /$(arg robot_name)/payload_estimate /vis"/>
</launch>
