<?xml version="1.0"?>
<!--
  Lab 8 of Locosim on PyBullet: the simulator (unless sim:=false) and the lab node.
    roslaunch launch/L8_admittance.launch exercise:=2.3 Kx:=600 duration:=15
  Every L8_conf.py / params.py value can be given under its own name; an empty
  value keeps the default. Lists as "[a,b,c]"; a scalar gain means that value
  times identity. The lab node is required: the launch ends when it ends. At a
  normal end it asks this roslaunch to shut down (as Ctrl-C does), so that the
  launch ends quietly, exit status 0; when it fails, roslaunch's "REQUIRED
  process has died" banner gives its exit code after the reason it logged.
-->
<launch>
  <arg name="exercise" default="1.1" doc="1.1, 1.2, 1.3, 1.4, 1.5, 2.3, 2.4, 2.5 or 3"/>
  <arg name="control_type" default="" doc="position or torque (default: torque for exercise 3, else position)"/>
  <arg name="gui" default="false" doc="PyBullet window"/>
  <arg name="world" default="" doc="empty, tavolo or tavolo_obstacles (default: tavolo_obstacles for 3, else tavolo)"/>
  <arg name="sim" default="true" doc="false: use an already running simulator"/>
  <arg name="lockstep" default="true"/>
  <arg name="lockstep_timeout" default="1.0" doc="s (wall) a step waits when no controller is connected to /command (while one is: as long as it takes)"/>
  <arg name="max_rtf" default="$(eval 1.0 if arg('gui') else 0.0)" doc="pace cap against the wall clock (0: as fast as possible)"/>
  <arg name="lab_launch_prefix" default="" doc="command the lab node runs under, as roslaunch's launch-prefix (e.g. a profiler); after cpu's taskset"/>
  <arg name="clock_max_rate" default="" doc="most /clock messages a second of wall time (0: every step); empty: 1000 when paced (every step's time up to real time), 100 with max_rtf 0"/>
  <arg name="payload_mass" default="" doc="kg attached at the tool (default: 1.5 for exercise 2.5, else 0)"/>
  <arg name="results_dir" default="" doc="default: results/L8_EXERCISE in the repository"/>
  <arg name="record" default="false" doc="rosbag of every lab topic into the results folder"/>
  <arg name="rviz" default="false"/>
  <arg name="viewer" default="" doc="web: live 3D view in the browser (meshcat, 127.0.0.1)"/>
  <arg name="viewer_port" default="7000" doc="web viewer port on 127.0.0.1, 0 = a free one"/>
  <arg name="plot" default="" doc="console fields, plot_topics' arguments separated by spaces (default: the exercise's)"/>
  <arg name="video" default="false" doc="animated GIF of the run in the results folder"/>
  <arg name="video_fps" default="10" doc="GIF frames per simulated second"/>
  <arg name="video_size" default="480x360" doc="GIF size, pixels"/>
  <arg name="robot_name" default="ur5"/>
  <arg name="required" default="true" doc="the launch ends when the lab node ends (at a normal end, quietly)"/>
  <arg name="fast_path" default="true" doc="false: the lab's messages through genpy and rospy's threads (the reference path)"/>
  <arg name="cpu" default="auto" doc="CPU of the lockstep pair (simulator and lab node, Linux): auto = the least busy CPU no other launch holds, left when other work comes (not with gui); none = the kernel places them; N = that CPU (taskset, not with gui)"/>
  <arg name="duration" default=""/>
  <arg name="homing_velocity" default=""/>
  <arg name="amplitude" default=""/>
  <arg name="frequency" default=""/>
  <arg name="ee_reference" default=""/>
  <arg name="ee_orient_reference" default=""/>
  <arg name="poly_type" default=""/>
  <arg name="poly_duration" default=""/>
  <arg name="poly_orientation" default=""/>
  <arg name="Kx" default=""/>
  <arg name="Dx" default=""/>
  <arg name="max_displacement" default=""/>
  <arg name="push_force" default=""/>
  <arg name="push_time" default=""/>
  <arg name="push_duration" default=""/>
  <arg name="payload_process_noise" default=""/>
  <arg name="payload_measurement_noise" default=""/>
  <arg name="payload_settle_time" default=""/>
  <arg name="des_ee_goal" default=""/>
  <arg name="k_a" default=""/>
  <arg name="d_attr" default=""/>
  <arg name="k_r" default=""/>
  <arg name="d_0" default=""/>
  <arg name="planner_damping" default=""/>
  <arg name="publish_decimation" default=""/>
  <arg name="dt" default=""/>
  <arg name="kp" default=""/>
  <arg name="kd" default=""/>
  <arg name="ki" default=""/>
  <arg name="q_0" default=""/>
  <arg name="real_robot" default="" doc="true: a real UR5e through ur_robot_driver at /robot_name (no simulator)"/>
  <arg name="sim_driver" default="" doc="ur (with real_robot:=true): start the simulator as ur_robot_driver instead of a real arm"/>
  <arg name="driver_timeout" default=""/>
  <arg name="zero_ftsensor" default=""/>
  <arg name="real_robot_max_joint_speed" default=""/>
  <arg name="real_robot_homing_velocity" default=""/>
  <arg name="protective_stop_force" default="150" doc="sim_driver:=ur: tool force of a protective stop, N"/>
  <arg name="ft_bias" default="[4.0, -3.0, 6.0, 0.2, -0.1, 0.15]" doc="sim_driver:=ur: wrist sensor bias, N and N m"/>
  <arg name="buffer_size" default=""/>

  <arg name="_control_type" value="$(eval arg('control_type') or ('torque' if str(arg('exercise')) == '3' else 'position'))"/>
  <arg name="_world" value="$(eval arg('world') or ('tavolo_obstacles' if str(arg('exercise')) == '3' else 'tavolo'))"/>
  <arg name="_cpu_prefix" value="$(eval 'taskset -c ' + str(arg('cpu')).strip() if str(arg('cpu')).strip().isdigit() else '')"/>
  <arg name="_payload_mass" value="$(eval arg('payload_mass') or ('1.5' if str(arg('exercise')) == '2.5' else '0.0'))"/>
  <arg name="_default_results" value="$(eval dirname().rsplit('/', 1)[0] + '/results/L8_' + str(arg('exercise')))"/>
  <!-- Nodes run in ROS_HOME: a relative results_dir is taken from where roslaunch was started. -->
  <arg name="_results_dir" value="$(eval (arg('results_dir') if arg('results_dir').startswith('/') else env('PWD') + '/' + arg('results_dir')) if arg('results_dir') else arg('_default_results'))"/>

  <!-- Checked before any node starts: a bad value makes roslaunch exit non-zero with the reason. -->
  <param name="L8_admittance/checked_config" command="python3 -m lab_exercises.L8_check_config 'exercise=$(arg exercise)' 'control_type=$(arg _control_type)' 'payload_mass=$(arg _payload_mass)' 'duration=$(arg duration)' 'homing_velocity=$(arg homing_velocity)' 'amplitude=$(arg amplitude)' 'frequency=$(arg frequency)' 'ee_reference=$(arg ee_reference)' 'ee_orient_reference=$(arg ee_orient_reference)' 'poly_type=$(arg poly_type)' 'poly_duration=$(arg poly_duration)' 'poly_orientation=$(arg poly_orientation)' 'Kx=$(arg Kx)' 'Dx=$(arg Dx)' 'max_displacement=$(arg max_displacement)' 'push_force=$(arg push_force)' 'push_time=$(arg push_time)' 'push_duration=$(arg push_duration)' 'payload_process_noise=$(arg payload_process_noise)' 'payload_measurement_noise=$(arg payload_measurement_noise)' 'payload_settle_time=$(arg payload_settle_time)' 'des_ee_goal=$(arg des_ee_goal)' 'k_a=$(arg k_a)' 'd_attr=$(arg d_attr)' 'k_r=$(arg k_r)' 'd_0=$(arg d_0)' 'planner_damping=$(arg planner_damping)' 'publish_decimation=$(arg publish_decimation)' 'dt=$(arg dt)' 'kp=$(arg kp)' 'kd=$(arg kd)' 'ki=$(arg ki)' 'q_0=$(arg q_0)' 'real_robot=$(arg real_robot)' 'buffer_size=$(arg buffer_size)' 'driver_timeout=$(arg driver_timeout)' 'zero_ftsensor=$(arg zero_ftsensor)' 'real_robot_max_joint_speed=$(arg real_robot_max_joint_speed)' 'real_robot_homing_velocity=$(arg real_robot_homing_velocity)' 'cpu=$(arg cpu)' 'gui=$(arg gui)'"/>

  <!-- real_robot: a real arm's driver stamps with the wall clock; the emulated one (sim_driver:=ur) publishes /clock -->
  <arg name="_real" value="$(eval arg('real_robot') in (True, 1, 'true', 'True'))"/>
  <arg name="_emulated_driver" value="$(eval arg('_real') and arg('sim_driver') == 'ur')"/>
  <param name="/use_sim_time" value="$(eval not arg('_real') or arg('_emulated_driver'))"/>
  <param name="/ros_transport/fast_path" value="$(arg fast_path)"/>
  <!-- cpu:=auto: the lab node's transport places the pair (not with the PyBullet window) -->
  <param name="/ros_transport/cpu" type="str" value="$(eval 'auto' if str(arg('cpu')).strip() == 'auto' and not arg('gui') else 'none')"/>

  <include if="$(eval arg('sim') and not arg('_real'))" file="$(dirname)/ros_impedance_controller_ur5.launch">
    <arg name="control_type" value="$(arg _control_type)"/>
    <arg name="gui" value="$(arg gui)"/>
    <arg name="world" value="$(arg _world)"/>
    <arg name="lockstep" value="$(arg lockstep)"/>
    <arg name="lockstep_timeout" value="$(arg lockstep_timeout)"/>
    <arg name="max_rtf" value="$(arg max_rtf)"/>
    <arg name="clock_max_rate" value="$(arg clock_max_rate)"/>
    <arg name="payload_mass" value="$(arg _payload_mass)"/>
    <arg name="robot_name" value="$(arg robot_name)"/>
    <arg name="viewer" value="$(arg viewer)"/>
    <arg name="viewer_port" value="$(arg viewer_port)"/>
    <arg name="plot" value="$(arg plot)"/>
    <arg name="exercise" value="$(arg exercise)"/>
    <arg name="video" value="$(arg video)"/>
    <arg name="video_fps" value="$(arg video_fps)"/>
    <arg name="video_size" value="$(arg video_size)"/>
    <arg name="results_dir" value="$(arg _results_dir)"/>
    <arg name="cpu" value="$(arg cpu)"/>
  </include>
  <include if="$(arg _emulated_driver)" file="$(dirname)/ros_impedance_controller_ur5.launch">
    <arg name="driver" value="ur"/>
    <arg name="control_type" value="position"/>
    <arg name="gui" value="$(arg gui)"/>
    <arg name="world" value="$(arg _world)"/>
    <arg name="lockstep" value="$(arg lockstep)"/>
    <arg name="payload_mass" value="$(arg _payload_mass)"/>
    <arg name="robot_name" value="$(arg robot_name)"/>
    <arg name="protective_stop_force" value="$(arg protective_stop_force)"/>
    <arg name="ft_bias" value="$(arg ft_bias)"/>
    <arg name="cpu" value="$(arg cpu)"/>
  </include>
  <include if="$(eval arg('viewer') != '' and not arg('sim'))" file="$(dirname)/L8_viewer.launch">
    <arg name="viewer" value="$(arg viewer)"/>
    <arg name="viewer_port" value="$(arg viewer_port)"/>
    <arg name="world" value="$(arg _world)"/>
    <arg name="robot_name" value="$(arg robot_name)"/>
    <arg name="plot" value="$(arg plot)"/>
    <arg name="exercise" value="$(arg exercise)"/>
  </include>

  <node name="L8_admittance" pkg="robot_control" type="L8_admittance.py" output="screen" required="$(arg required)"
        clear_params="true" launch-prefix="$(eval (arg('_cpu_prefix') + ' ' + arg('lab_launch_prefix')).strip())">
    <param name="start_simulator" value="false"/>
    <param name="end_launch" value="$(arg required)"/>
    <param name="exercise" type="str" value="$(arg exercise)"/>
    <param name="control_type" value="$(arg _control_type)"/>
    <param name="payload_mass" value="$(arg _payload_mass)"/>
    <param name="world" value="$(arg _world)"/>
    <param name="results_dir" value="$(arg _results_dir)"/>
    <param if="$(eval arg('duration') != '')" name="duration" value="$(arg duration)"/>
    <param if="$(eval arg('homing_velocity') != '')" name="homing_velocity" value="$(arg homing_velocity)"/>
    <param if="$(eval arg('amplitude') != '')" name="amplitude" value="$(arg amplitude)"/>
    <param if="$(eval arg('frequency') != '')" name="frequency" value="$(arg frequency)"/>
    <param if="$(eval arg('ee_reference') != '')" name="ee_reference" value="$(arg ee_reference)"/>
    <param if="$(eval arg('ee_orient_reference') != '')" name="ee_orient_reference" value="$(arg ee_orient_reference)"/>
    <param if="$(eval arg('poly_type') != '')" name="poly_type" value="$(arg poly_type)"/>
    <param if="$(eval arg('poly_duration') != '')" name="poly_duration" value="$(arg poly_duration)"/>
    <param if="$(eval arg('poly_orientation') != '')" name="poly_orientation" value="$(arg poly_orientation)"/>
    <param if="$(eval arg('Kx') != '')" name="Kx" value="$(arg Kx)"/>
    <param if="$(eval arg('Dx') != '')" name="Dx" value="$(arg Dx)"/>
    <param if="$(eval arg('max_displacement') != '')" name="max_displacement" value="$(arg max_displacement)"/>
    <param if="$(eval arg('push_force') != '')" name="push_force" value="$(arg push_force)"/>
    <param if="$(eval arg('push_time') != '')" name="push_time" value="$(arg push_time)"/>
    <param if="$(eval arg('push_duration') != '')" name="push_duration" value="$(arg push_duration)"/>
    <param if="$(eval arg('payload_process_noise') != '')" name="payload_process_noise" value="$(arg payload_process_noise)"/>
    <param if="$(eval arg('payload_measurement_noise') != '')" name="payload_measurement_noise" value="$(arg payload_measurement_noise)"/>
    <param if="$(eval arg('payload_settle_time') != '')" name="payload_settle_time" value="$(arg payload_settle_time)"/>
    <param if="$(eval arg('des_ee_goal') != '')" name="des_ee_goal" value="$(arg des_ee_goal)"/>
    <param if="$(eval arg('k_a') != '')" name="k_a" value="$(arg k_a)"/>
    <param if="$(eval arg('d_attr') != '')" name="d_attr" value="$(arg d_attr)"/>
    <param if="$(eval arg('k_r') != '')" name="k_r" value="$(arg k_r)"/>
    <param if="$(eval arg('d_0') != '')" name="d_0" value="$(arg d_0)"/>
    <param if="$(eval arg('planner_damping') != '')" name="planner_damping" value="$(arg planner_damping)"/>
    <param if="$(eval arg('publish_decimation') != '')" name="publish_decimation" value="$(arg publish_decimation)"/>
    <param if="$(eval arg('dt') != '')" name="dt" value="$(arg dt)"/>
    <param if="$(eval arg('kp') != '')" name="kp" value="$(arg kp)"/>
    <param if="$(eval arg('kd') != '')" name="kd" value="$(arg kd)"/>
    <param if="$(eval arg('ki') != '')" name="ki" value="$(arg ki)"/>
    <param if="$(eval arg('q_0') != '')" name="q_0" value="$(arg q_0)"/>
    <param if="$(eval arg('real_robot') != '')" name="real_robot" value="$(arg real_robot)"/>
    <param if="$(eval arg('driver_timeout') != '')" name="driver_timeout" value="$(arg driver_timeout)"/>
    <param if="$(eval arg('zero_ftsensor') != '')" name="zero_ftsensor" value="$(arg zero_ftsensor)"/>
    <param if="$(eval arg('real_robot_max_joint_speed') != '')" name="real_robot_max_joint_speed" value="$(arg real_robot_max_joint_speed)"/>
    <param if="$(eval arg('real_robot_homing_velocity') != '')" name="real_robot_homing_velocity" value="$(arg real_robot_homing_velocity)"/>
    <param if="$(eval arg('buffer_size') != '')" name="buffer_size" value="$(arg buffer_size)"/>
  </node>

  <include if="$(arg record)" file="$(dirname)/L8_record.launch">
    <arg name="results_dir" value="$(arg _results_dir)"/>
    <arg name="robot_name" value="$(arg robot_name)"/>
  </include>
  <include if="$(arg rviz)" file="$(dirname)/L8_rviz.launch">
    <arg name="robot_name" value="$(arg robot_name)"/>
  </include>
</launch>
