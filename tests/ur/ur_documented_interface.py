"""ur_robot_driver's interface (ROS 1, e-Series) as its documentation and ros_control's Noetic definitions give it.

Written down here for the tests, independently of the product's constants:
the tests compare what runs against these values, from the outside (the
master's topic types, the services' types and md5 sums).
"""
from __future__ import annotations

ROBOT = "ur5"

#: topic -> type (ur_robot_driver: joint_state_controller, force_torque_sensor_controller,
#: the hardware interface's robot_program_running, Locosim's joint_group_pos_controller).
TOPICS = {
    "/ur5/joint_states": "sensor_msgs/JointState",
    "/ur5/wrench": "geometry_msgs/WrenchStamped",
    "/ur5/ur_hardware_interface/robot_program_running": "std_msgs/Bool",
}
COMMAND_TOPIC = "/ur5/joint_group_pos_controller/command"
COMMAND_TYPE = "std_msgs/Float64MultiArray"

#: service -> (type, md5): controller_manager_msgs of ROS Noetic (genmsg md5 of ros_control's definitions),
#: std_srvs/Trigger.
SERVICES = {
    "/ur5/controller_manager/switch_controller": ("controller_manager_msgs/SwitchController",
                                                  "b29a7abc673b2c54c14b54e50f8d06a5"),
    "/ur5/controller_manager/load_controller": ("controller_manager_msgs/LoadController",
                                                "647e5c54b8d6468952d8d31f1efe96c0"),
    "/ur5/controller_manager/unload_controller": ("controller_manager_msgs/UnloadController",
                                                  "647e5c54b8d6468952d8d31f1efe96c0"),
    "/ur5/controller_manager/list_controllers": ("controller_manager_msgs/ListControllers",
                                                 "1341feb2e63fa791f855565d0da950d8"),
    "/ur5/ur_hardware_interface/zero_ftsensor": ("std_srvs/Trigger", "937c9679a518e3a18d831e57125ea522"),
}

#: The wrist sensor's frame in the driver's wrench messages.
WRENCH_FRAME = "tool0_controller"
#: e-Series control loop, Hz (hardware_control_loop/loop_hz); joint states and wrench at this rate.
LOOP_HZ = 500.0
#: Controllers the driver starts running, and those it loads stopped.
RUNNING = ("joint_state_controller", "scaled_pos_joint_traj_controller", "speed_scaling_state_controller",
           "force_torque_sensor_controller")
STOPPED = ("pos_joint_traj_controller", "joint_group_vel_controller")
POSITION_CONTROLLER = "joint_group_pos_controller"
POSITION_CONTROLLER_TYPE = "position_controllers/JointGroupPositionController"
#: UR's default protective-stop force limit, N.
PROTECTIVE_STOP_FORCE = 150.0
#: Joint order of the position group controller (Locosim's controllers file).
JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
          "wrist_3_joint")
