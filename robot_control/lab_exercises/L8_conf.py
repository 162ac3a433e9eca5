"""Parameters of lab 8's exercises (Locosim's ``L8_conf.py``), with the lab text's values.

Frames: ``ee_reference`` is in the base frame (``base_link``, world-aligned,
0.5 m above the target's z in the lab: its z is negative); ``des_ee_goal`` is
in the world frame. Units: m, rad, s, Hz, N, N/m, N s/m, kg.

Every name below can be overridden by a launch argument / private parameter
of the same name (``roslaunch launch/L8_admittance.launch exercise:=2.3
Kx:=600``). ``CONSTRAINTS`` states what each may be; anything else is refused
at start-up with a message naming the value.
"""
from __future__ import annotations

import numpy as np

from base_controllers.utils.parameters import Constraint

#: Exercises of the lab text this node implements.
EXERCISES: tuple[str, ...] = ("1.1", "1.2", "1.3", "1.4", "1.5", "2.3", "2.4", "2.5", "3")

lab_params: dict = {
    # Which exercise runs ("1.1" ... "3").
    "exercise": "1.1",
    # Run length, s of simulated time (0: until Ctrl-C).
    "duration": 0.0,
    # --- 1.1 homing: joints driven to q_0 at this speed, rad/s, then held.
    "homing_velocity": 0.6,
    # --- 1.2 / 2.4 sinusoidal joint reference q_0 + A sin(2 pi f t) on every joint.
    "amplitude": 0.15,
    "frequency": 0.25,
    # --- 1.3-1.5 Cartesian reference of tool0, base frame, m.
    "ee_reference": np.array([-0.3, 0.5, -0.5]),
    # --- 1.4-1.5 orientation reference, roll-pitch-yaw (eul2Rot), rad.
    "ee_orient_reference": np.array([-1.9, -0.5, -0.1]),
    # --- 1.5 polynomial from FK(q_0) to the reference: 'cubic' or 'quintic', over poly_duration s.
    # The lab's straight line passes near the shoulder singularity (the base axis): 8 s keeps
    # every joint under its speed limit.
    "poly_type": "quintic",
    "poly_duration": 8.0,
    # 1.5 also interpolates the orientation (Euler angles, to ee_orient_reference) and solves the 6D IK.
    # The lab's orientation is 2 rad of roll away from FK(q_0): along that path the wrist needs
    # about a minute at the joint speed limits, hence off by default.
    "poly_orientation": False,
    # --- 2.x admittance: stiffness N/m and damping N s/m (scalar = times identity).
    "Kx": 1000.0 * np.eye(3),
    "Dx": 300.0 * np.eye(3),
    # Bound on the norm of the admittance shift, m.
    "max_displacement": 0.1,
    # Push on tool0 (world frame, N) at push_time s for push_duration s (applyForce()).
    "push_force": np.array([0.0, 0.0, 30.0]),
    "push_time": 5.0,
    "push_duration": 3.0,
    # --- 2.5 payload attached at the tool by the simulator, kg (the truth the estimate is plotted against).
    "payload_mass": 0.0,
    # Kalman filter of the payload mass: process and measurement noise variances, kg^2.
    "payload_process_noise": 1e-8,
    "payload_measurement_noise": 1e-2,
    # Payload estimation starts after this settling time, s.
    "payload_settle_time": 1.0,
    # --- 3 potential fields: goal of tool0 in the world frame, m.
    "des_ee_goal": np.array([0.7, 1.1, 1.2]),
    # Attractive gain k_a (N/m) and switch distance d (m); k_b = d k_a.
    "k_a": 8.0,
    "d_attr": 0.2,
    # Repulsive gain k_r and influence distance d_0 (m) (Locosim's values).
    "k_r": 0.1,
    "d_0": 0.3,
    # Joint damping B of the planner, N m s/rad.
    "planner_damping": np.array([2.0, 2.0, 2.0, 0.5, 0.5, 0.05]),
    # --- Output: results folder ('' = results/L8_<exercise>) and publishing decimation (ticks).
    "results_dir": "",
    "publish_decimation": 10,
}

CONSTRAINTS: dict[str, Constraint] = {
    "exercise": Constraint(choices=EXERCISES),
    "duration": Constraint(minimum=0.0),
    "homing_velocity": Constraint(minimum=0.0, strict_minimum=True, maximum=3.15),
    "amplitude": Constraint(minimum=0.0, maximum=1.0),
    "frequency": Constraint(minimum=0.0, maximum=5.0),
    "poly_type": Constraint(choices=("cubic", "quintic")),
    "poly_duration": Constraint(minimum=0.0, strict_minimum=True),
    "max_displacement": Constraint(minimum=0.0, strict_minimum=True),
    "push_time": Constraint(minimum=0.0),
    "push_duration": Constraint(minimum=0.0),
    "payload_mass": Constraint(minimum=0.0, maximum=5.0),
    "payload_process_noise": Constraint(minimum=0.0),
    "payload_measurement_noise": Constraint(minimum=0.0, strict_minimum=True),
    "payload_settle_time": Constraint(minimum=0.0),
    "k_a": Constraint(minimum=0.0),
    "d_attr": Constraint(minimum=0.0, strict_minimum=True),
    "k_r": Constraint(minimum=0.0),
    "d_0": Constraint(minimum=0.0, strict_minimum=True),
    "planner_damping": Constraint(minimum=0.0),
    "publish_decimation": Constraint(minimum=1.0),
}
