<?xml version="1.0"?>
<!-- The PyBullet simulator in place of Gazebo + Locosim's ros_impedance_controller:
     node /<robot_name>/ros_impedance_controller, /clock (use_sim_time), /command in,
     /<robot_name>/joint_states and /<robot_name>/wrench out, /set_pids and /pybullet/* services.
     Parameters: ros_impedance_controller/src/ros_impedance_controller/node_config.py. -->
<launch>
  <arg name="robot_name" default="ur5"/>
  <!-- torque: PID + feed-forward at the joints; position: stiff position servo (real UR5 style) -->
  <arg name="control_type" default="torque"/>
  <!-- tavolo, tavolo_obstacles, empty, none, or a world .yaml file -->
  <arg name="world" default="tavolo"/>
  <arg name="gui" default="false"/>
  <arg name="lockstep" default="true"/>
  <!-- s (wall) a step waits for its command when no controller is connected to /command; while one is, no limit -->
  <arg name="lockstep_timeout" default="0.25"/>
  <!-- no valid /command for this long (s of wall time): the arm is held where it is, gravity-compensated -->
  <arg name="command_timeout" default="0.1"/>
  <!-- empty: 1 with the GUI, 0 (no cap) without -->
  <arg name="max_rtf" default=""/>
  <!-- most /clock messages a second of wall time, 0: one every step; empty: 1000 when paced (max_rtf > 0: every
       step's time up to real time), 100 unpaced (headless, max_rtf 0: the nodes that read /clock, rosout and rosbag,
       are not woken thousands of times a second) -->
  <arg name="clock_max_rate" default=""/>
  <arg name="dt" default="0.001"/>
  <!-- physics sub-steps per dt: 1 is stable for Locosim's gains with the URDF's inertias -->
  <arg name="substeps" default="1"/>
  <arg name="payload_mass" default="0.0"/>
  <!-- initial joint positions (rad); the lab's homing (1.1) drives the arm from here to q0 -->
  <arg name="q_init" default="[0.0, -0.8, 1.0, -1.8, -1.57, 0.0]"/>
  <arg name="spawn_x" default="0.5"/>
  <arg name="spawn_y" default="0.35"/>
  <arg name="spawn_z" default="1.75"/>
  <arg name="urdf_path" default="$(find robot_urdf)/ur5.urdf"/>
  <arg name="gains_file" default="$(find ros_impedance_controller)/config/joint_gains_$(arg robot_name).yaml"/>
  <!-- web: live 3D view in the browser (meshcat, 127.0.0.1 only, launch/L8_viewer.launch) -->
  <arg name="viewer" default=""/>
  <arg name="viewer_port" default="7000" doc="0 = a free port (printed at start)"/>
  <arg name="plot" default="" doc="the viewer's console fields (L8_viewer.launch)"/>
  <arg name="exercise" default="" doc="the exercise whose console preset is plotted"/>
  <!-- video: animated GIF of the run into results_dir/video.gif (PyBullet's CPU renderer) -->
  <arg name="video" default="false"/>
  <arg name="video_fps" default="10" doc="frames per simulated second"/>
  <arg name="video_size" default="480x360" doc="pixels"/>
  <arg name="results_dir" default=""/>
  <!-- ur: ur_robot_driver's interface (node /<robot_name>/ur_hardware_interface, controller_manager services,
       joint_group_pos_controller, wrench in tool0_controller, robot_program_running) instead of /command -->
  <arg name="driver" default="impedance"/>
  <arg name="loop_hz" default="500" doc="ur: control loop rate, Hz (e-Series)"/>
  <arg name="ft_bias" default="[4.0, -3.0, 6.0, 0.2, -0.1, 0.15]" doc="ur: wrist sensor bias, N and N m, sensor axes"/>
  <arg name="ft_noise" default="[0.2, 0.005]" doc="ur: sensor noise standard deviation, N and N m"/>
  <arg name="ft_seed" default="0"/>
  <arg name="protective_stop_force" default="150" doc="ur: tool force of a protective stop, N"/>
  <!-- a CPU number: the node runs on that CPU only (taskset; L8_admittance.launch puts the lab node on the same one); not with gui.
       auto (L8_admittance.launch's default): the lab node places both; none or empty: the kernel places the node -->
  <arg name="cpu" default=""/>
  <arg name="_cpu_prefix" value="$(eval 'taskset -c ' + str(arg('cpu')).strip() if str(arg('cpu')).strip().isdigit() else '')"/>

  <param name="/use_sim_time" value="true"/>
  <!-- Checked before any node starts (the value a bad cpu would otherwise give taskset). -->
  <param if="$(eval arg('cpu') != '')" name="ros_impedance_controller/checked_cpu"
         command="python3 -m base_controllers.transports.cpu_placement 'cpu=$(arg cpu)' 'gui=$(arg gui)'"/>

  <group ns="$(arg robot_name)">
    <node name="$(eval 'ur_hardware_interface' if arg('driver') == 'ur' else 'ros_impedance_controller')" pkg="ros_impedance_controller" type="ros_impedance_controller_node.py"
          output="screen" required="true" launch-prefix="$(arg _cpu_prefix)">
      <rosparam command="load" file="$(arg gains_file)"/>
      <param name="robot_name" value="$(arg robot_name)"/>
      <param name="urdf_path" value="$(arg urdf_path)"/>
      <param name="control_type" value="$(arg control_type)"/>
      <param name="world" value="$(arg world)"/>
      <param name="gui" value="$(arg gui)"/>
      <param name="lockstep" value="$(arg lockstep)"/>
      <param name="lockstep_timeout" value="$(arg lockstep_timeout)"/>
      <param name="command_timeout" value="$(arg command_timeout)"/>
      <param if="$(eval arg('max_rtf') != '')" name="max_rtf" value="$(arg max_rtf)"/>
      <param if="$(eval arg('clock_max_rate') != '')" name="clock_max_rate" value="$(arg clock_max_rate)"/>
      <param name="dt" value="$(arg dt)"/>
      <param name="substeps" value="$(arg substeps)"/>
      <param name="payload_mass" value="$(arg payload_mass)"/>
      <param name="q_init" type="yaml" value="$(arg q_init)"/>
      <param name="spawn_x" value="$(arg spawn_x)"/>
      <param name="spawn_y" value="$(arg spawn_y)"/>
      <param name="spawn_z" value="$(arg spawn_z)"/>
      <param name="video" value="$(arg video)"/>
      <param name="video_fps" value="$(arg video_fps)"/>
      <param name="video_size" type="str" value="$(arg video_size)"/>
      <param name="results_dir" type="str" value="$(arg results_dir)"/>
      <param if="$(eval arg('driver') == 'ur')" name="driver" value="ur"/>
      <param if="$(eval arg('driver') == 'ur')" name="loop_hz" value="$(arg loop_hz)"/>
      <param if="$(eval arg('driver') == 'ur')" name="ft_bias" type="yaml" value="$(arg ft_bias)"/>
      <param if="$(eval arg('driver') == 'ur')" name="ft_noise" type="yaml" value="$(arg ft_noise)"/>
      <param if="$(eval arg('driver') == 'ur')" name="ft_seed" value="$(arg ft_seed)"/>
      <param if="$(eval arg('driver') == 'ur')" name="protective_stop_force" value="$(arg protective_stop_force)"/>
    </node>
  </group>

  <include if="$(eval arg('viewer') != '')" file="$(dirname)/L8_viewer.launch">
    <arg name="viewer" value="$(arg viewer)"/>
    <arg name="viewer_port" value="$(arg viewer_port)"/>
    <arg name="world" value="$(arg world)"/>
    <arg name="robot_name" value="$(arg robot_name)"/>
    <arg name="plot" value="$(arg plot)"/>
    <arg name="exercise" value="$(arg exercise)"/>
  </include>
</launch>
