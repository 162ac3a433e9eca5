"""Robot and simulation parameters (Locosim's ``params.py``), for the UR5 of lab 8.

``robot_params[robot_name]`` holds Locosim's keys. Units: ``dt`` in s, ``kp``
in N m/rad, ``kd`` in N m s/rad, ``ki`` in N m/(rad s), ``q_0`` in rad,
``spawn_*`` in m (position of ``base_link`` in the world frame; ``base_link``
is world-aligned and the arm hangs below it, rotated by pi about x).

Every value can be overridden at start-up by a ROS private parameter or
launch argument of the same name (see ``lab_exercises/L8_conf.py``).
"""
from __future__ import annotations

import numpy as np

#: Joint order of the UR5 everywhere in this project (commands, states, gains).
UR5_JOINT_NAMES: list[str] = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]

robot_params: dict[str, dict] = {}

robot_params["ur5"] = {
    # Control period, s (1 kHz).
    "dt": 0.001,
    # Joint PD gains of the torque-mode loop (Locosim's values).
    "kp": np.array([300.0, 300.0, 300.0, 30.0, 30.0, 1.0]),
    "kd": np.array([20.0, 20.0, 20.0, 5.0, 5.0, 0.5]),
    "ki": np.zeros(6),
    # Initial / homing configuration of lab 8, rad.
    "q_0": np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0]),
    "joint_names": list(UR5_JOINT_NAMES),
    "ee_frame": "tool0",
    # 'point' (set-points) or 'trajectory'.
    "control_mode": "point",
    # True: drive a real UR5e through ur_robot_driver (position set-points, wrist F/T sensor; no simulator).
    "real_robot": False,
    # Real robot: how long to wait for the driver at start-up, s (wall).
    "driver_timeout": 10.0,
    # Real robot: zero the wrist F/T sensor (ur_hardware_interface/zero_ftsensor) at start-up.
    "zero_ftsensor": True,
    # Real robot: joint speed cap of the set-point limiter, rad/s (below the simulator's 80 % of the URDF limits).
    "real_robot_max_joint_speed": 1.0,
    # Real robot: joint speed of the homing to q_0 at most, rad/s.
    "real_robot_homing_velocity": 0.3,
    # 'position' (stiff internal position loop, industrial-arm style) or 'torque'.
    "control_type": "position",
    "gripper_sim": False,
    # Position of base_link in the world frame, m.
    "spawn_x": 0.5,
    "spawn_y": 0.35,
    "spawn_z": 1.75,
    # Number of samples kept for the plots (30 s at 1 kHz).
    "buffer_size": 30000,
}

#: Standard gravity, m/s^2.
GRAVITY: float = 9.81


def base_offset(robot_name: str = "ur5") -> np.ndarray:
    """World position of ``base_link`` (m): a base-frame point p is the world point ``base_offset() + p``."""
    params = robot_params[robot_name]
    return np.array([params["spawn_x"], params["spawn_y"], params["spawn_z"]])


def robot_constraints():
    """What each ``robot_params`` value may be (checked at start-up)."""
    from base_controllers.utils.parameters import Constraint

    return {
        "dt": Constraint(minimum=0.0, strict_minimum=True, maximum=0.1),
        "kp": Constraint(minimum=0.0),
        "kd": Constraint(minimum=0.0),
        "ki": Constraint(minimum=0.0),
        "q_0": Constraint(minimum=-6.283185307179586, maximum=6.283185307179586),
        "control_mode": Constraint(choices=("point", "trajectory")),
        "control_type": Constraint(choices=("position", "torque")),
        "buffer_size": Constraint(minimum=1.0),
        "driver_timeout": Constraint(minimum=0.0, strict_minimum=True),
        "real_robot_max_joint_speed": Constraint(minimum=0.0, strict_minimum=True, maximum=3.15),
        "real_robot_homing_velocity": Constraint(minimum=0.0, strict_minimum=True, maximum=3.15),
    }
