"""Closed loop without ROS or the simulator: the planner's torques drive the arm's rigid-body dynamics.

The dynamics are Pinocchio's ABA (qdd = M^-1 (tau - h(q, qd))), integrated at
dt = 1 ms by semi-implicit Euler (qd += dt qdd, then q += dt qd). The planner
runs once per step, as the lab node does at 1 kHz. World obstacles as in
ERRATA: cube side 0.25 m centred (0.125, 0.75, 0.975), cylinder radius 0.125 m,
height 0.3 m, centred (0.6, 0.25, 1.0).

With the default damping (2, 2, 2, 0.5, 0.5, 0.05) N m s/rad the explicit
1 ms damping update is far from its stability limit on this model: the
largest eigenvalue of dt M^-1 B is below 0.01 along the runs (the limit is 2);
``test_explicit_damping_is_stable_at_1ms`` checks it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest

from base_controllers.components.obstacle_avoidance.obstacle_avoidance import ObstacleAvoidance
from base_controllers.utils.robot_model import getRobotModel

Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
LAB_GOAL = np.array([0.7, 1.1, 1.2])
DT = 1e-3


@dataclass
class Run:
    goal_error: float
    initial_goal_error: float
    min_distance: float
    max_speed: float
    max_damping_eigenvalue: float
    q: np.ndarray


@pytest.fixture(scope="module")
def robot() -> pin.RobotWrapper:
    return getRobotModel("ur5")


def lab_planner(robot: pin.RobotWrapper) -> ObstacleAvoidance:
    planner = ObstacleAvoidance(robot)
    planner.setCubeParameters(0.25, [0.125, 0.75, 0.975])
    planner.setCylinderParameters(0.125, 0.3, [0.6, 0.25, 1.0])
    return planner


def simulate(
    robot: pin.RobotWrapper, planner: ObstacleAvoidance, goal: np.ndarray, duration: float, q0: np.ndarray = Q0
) -> Run:
    """Integrate the closed loop for ``duration`` simulated seconds from rest at q0."""
    model, data = robot.model, robot.model.createData()
    q, qd = q0.copy(), np.zeros(model.nv)
    min_distance, max_speed, max_eigenvalue = np.inf, 0.0, 0.0
    initial_error = None
    for step in range(int(round(duration / DT))):
        tau = planner.computeTorques(None, goal, q=q, qd=qd)
        evaluation = planner.last_evaluation
        if initial_error is None:
            initial_error = evaluation.goal_error
        min_distance = min(min_distance, evaluation.min_distance)
        if step % 1000 == 0:
            inertia = pin.crba(model, data, q)
            inertia = np.triu(inertia) + np.triu(inertia, 1).T
            eigenvalues = np.linalg.eigvals(DT * np.linalg.solve(inertia, np.diag(planner.damping)))
            max_eigenvalue = max(max_eigenvalue, float(np.max(eigenvalues.real)))
        qd = qd + DT * pin.aba(model, data, q, qd, tau)
        q = q + DT * qd
        max_speed = max(max_speed, float(np.max(np.abs(qd))))
        assert np.all(np.isfinite(q)), f"diverged at t = {step * DT:.3f} s"
    final = planner.evaluatePotentials(goal, q=q, qd=qd)
    min_distance = min(min_distance, final.min_distance)
    return Run(final.goal_error, float(initial_error), min_distance, max_speed, max_eigenvalue, q)


@pytest.fixture(scope="module")
def lab_run(robot: pin.RobotWrapper) -> Run:
    return simulate(robot, lab_planner(robot), LAB_GOAL, duration=20.0)


def test_reaches_the_lab_goal_without_touching_the_obstacles(lab_run: Run) -> None:
    assert lab_run.initial_goal_error > 1.0
    assert lab_run.goal_error < 0.02
    assert lab_run.min_distance > 0.02


def test_explicit_damping_is_stable_at_1ms(lab_run: Run) -> None:
    assert lab_run.max_damping_eigenvalue < 0.05
    assert lab_run.max_speed < 3.15  # the UR5's joint speed limit, rad/s


def test_reaches_a_second_goal_swinging_the_arm_round(robot: pin.RobotWrapper) -> None:
    """The goal is tool0's world position at q0 with the shoulder pan turned by +1 rad.

    Reachable by construction (it is the end-effector of a configuration), with
    every control point of that configuration more than 15 cm from both
    obstacles; from q0 the arm swings 1 rad about the base past the cylinder.
    """
    planner = lab_planner(robot)
    q_goal = Q0 + np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    at_goal = planner.evaluatePotentials([0.0, 0.0, 0.0], q=q_goal)
    assert at_goal.min_distance > 0.15
    goal = at_goal.ee_position.copy()
    run = simulate(robot, planner, goal, duration=25.0)
    assert run.initial_goal_error > 0.6
    assert run.goal_error < 0.02
    assert run.min_distance > 0.02


def test_repulsion_pushes_a_close_control_point_away(robot: pin.RobotWrapper) -> None:
    """With the goal at the starting end-effector, the only net field is the repulsion: clearance grows."""
    planner = lab_planner(robot)
    q_start = Q0 + np.array([0.0, -0.3, 0.0, 0.0, 0.0, 0.0])
    start = planner.evaluatePotentials([0.0, 0.0, 0.0], q=q_start)
    assert start.min_distance < 0.08
    run = simulate(robot, planner, start.ee_position.copy(), duration=3.0, q0=q_start)
    end = planner.evaluatePotentials(start.ee_position, q=run.q)
    assert end.min_distance > start.min_distance + 0.03
