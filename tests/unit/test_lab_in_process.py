"""The lab node through the in-process transport (no ROS master): configuration and short runs.

The full exercise checks run over ROS (tests/ros/lab_*.test); these are the
fast ones: refusals of bad configuration, homing and the set-point limiter.
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from base_controllers.utils.parameters import ConfigError
from base_controllers.utils.set_point_limiter import SetPointLimiter, feasible_acceleration
from lab_exercises.L8_admittance import load_parameters, run_lab

Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])


def _load(values: dict) -> tuple[dict, dict]:
    return load_parameters(values.get, set(values))


@pytest.mark.parametrize(
    ("values", "named"),
    [
        ({"exercise": "4.2"}, "exercise"),
        ({"Kx": "-600"}, "Kx"),
        ({"Kx": "[1, 2]"}, "Kx"),
        ({"Dx": "nan"}, "Dx"),
        ({"ee_reference": "[0.1, 0.2]"}, "ee_reference"),
        ({"amplitude": "abc"}, "amplitude"),
        ({"poly_type": "septic"}, "poly_type"),
        ({"kp": "[1, 2, 3]"}, "kp"),
        ({"control_type": "velocity"}, "control_type"),
        ({"exercise": "3", "control_type": "position"}, "control_type"),
        ({"Kxx": "600"}, "Kxx"),
        ({"push_time": "-1"}, "push_time"),
    ],
)
def test_bad_configuration_is_refused_naming_the_value(values: dict, named: str) -> None:
    with pytest.raises(ConfigError, match=named):
        _load(values)


def test_scalar_gain_means_times_identity_and_lists_parse() -> None:
    lab, robot = _load({"Kx": "600", "ee_reference": "[0.1, 0.2, -0.4]", "kp": [1, 2, 3, 4, 5, 6]})
    np.testing.assert_array_equal(lab["Kx"], 600 * np.eye(3))
    np.testing.assert_array_equal(lab["ee_reference"], [0.1, 0.2, -0.4])
    np.testing.assert_array_equal(robot["kp"], [1, 2, 3, 4, 5, 6])


def test_check_config_command_exits_non_zero_with_the_reason() -> None:
    result = subprocess.run([sys.executable, "-m", "lab_exercises.L8_check_config", "exercise=2.3", "Kx=-1"],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 2
    assert "Kx" in result.stderr
    ok = subprocess.run([sys.executable, "-m", "lab_exercises.L8_check_config", "exercise=2.3", "Kx=", "Dx=200"],
                        capture_output=True, text=True, check=False)
    assert ok.returncode == 0, ok.stderr


def test_limiter_passes_feasible_references_and_bounds_jumps() -> None:
    dt = 0.001
    limiter = SetPointLimiter(np.full(2, 2.0), 10.0, dt)
    limiter.reset(np.zeros(2), np.array([0.1, 0.0]))
    t = np.arange(1, 200) * dt
    for ti in t:
        q, qd = limiter(np.array([0.1 * np.sin(ti), 0.0]), np.array([0.1 * np.cos(ti), 0.0]))
    np.testing.assert_allclose(q, [0.1 * np.sin(t[-1]), 0.0], atol=1e-15)
    limiter.reset(np.zeros(2))
    positions, speeds = [], []
    for _ in range(3000):
        q, qd = limiter(np.array([1.0, -0.5]), np.zeros(2))
        positions.append(q)
        speeds.append(qd)
    positions, speeds = np.array(positions), np.array(speeds)
    assert np.max(np.abs(speeds)) <= 2.0 + 1e-12
    assert np.max(np.abs(np.diff(speeds, axis=0))) <= 10.0 * dt + 1e-12
    assert np.max(positions[:, 0]) <= 1.0 + 1e-12 and np.min(positions[:, 1]) >= -0.5 - 1e-12
    np.testing.assert_allclose(positions[-1], [1.0, -0.5], atol=1e-12)
    # Rest to rest over 1 rad at 2 rad/s, 10 rad/s^2: 0.2 s accelerating, 0.3 s cruising, 0.2 s braking.
    arrival = np.argmax(np.abs(positions[:, 0] - 1.0) < 1e-9) * dt
    assert arrival == pytest.approx(0.7, abs=0.01)


def test_feasible_acceleration_leaves_the_effort_share_to_any_acceleration_within_it() -> None:
    """s a_nominal with sum_i |M_ji| s a_i + |b_j| = share tau_j on the tightest joint; the corners of the box fit."""
    mass = np.array([[3.0, -1.0], [-1.0, 0.5]])
    bias = np.array([40.0, -5.0])
    effort = np.array([150.0, 28.0])
    nominal = np.array([15.0, 15.0])
    bounds = feasible_acceleration(mass, bias, effort, nominal, share=0.6, floor=0.05)
    # Joint 0: (0.6 150 - 40) / (3 15 + 1 15) = 50 / 60; joint 1: (0.6 28 - 5) / (15 + 7.5) = 11.8 / 22.5.
    np.testing.assert_allclose(bounds, nominal * 11.8 / 22.5)
    corners = np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)]) * bounds
    assert np.all(np.abs(corners @ mass.T + bias) <= 0.6 * effort + 1e-12)
    np.testing.assert_allclose(feasible_acceleration(mass, np.zeros(2), effort, np.full(2, 0.1), 0.6, 0.05), 0.1)
    np.testing.assert_allclose(feasible_acceleration(mass, np.array([200.0, 0.0]), effort, nominal, 0.6, 0.05),
                               0.05 * nominal)


def test_homing_then_constant_q0(tmp_path) -> None:
    summary = run_lab({"exercise": "1.1", "duration": 1.0, "results_dir": str(tmp_path)})
    assert summary["final_joint_error"] < 1e-3
    assert summary["missed_ticks"] == 0
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["exercise"] == "1.1" and saved["ticks"] == summary["ticks"]
    assert (tmp_path / "joint_position.png").stat().st_size > 10_000


def _push_deflection(stiffness: float, tmp_path) -> np.ndarray:
    """Mean tool deflection (m, base frame) over the last second of a push, from the logged joint states."""
    import pinocchio as pin

    from lab_exercises.L8_admittance import LabAdmittanceController, SIMULATOR_START

    values = {"exercise": "2.3", "Kx": stiffness, "push_force": [12.0, -8.0, 20.0], "push_time": 0.5,
              "push_duration": 2.0, "duration": 2.6, "results_dir": str(tmp_path / f"K{stiffness:g}")}
    lab, robot = _load(values)
    controller = LabAdmittanceController(lab, robot, "in_process", {"q_init": SIMULATOR_START.copy()})
    controller.startSimulator("tavolo", use_torque_control=False)
    controller.loadModelAndPublishers()
    summary = controller.run()
    controller.deregister_node()
    log = controller.log
    t = log["time"] - summary["exercise_start"]
    window = (t >= 1.5) & (t < 2.5)
    model, data = controller.robot.model, controller.robot.data
    fid = model.getFrameId("tool0")
    positions = []
    for q in log["q"][window]:
        pin.framesForwardKinematics(model, data, q)
        positions.append(data.oMf[fid].translation.copy())
    pin.framesForwardKinematics(model, data, Q0)
    return np.mean(positions, axis=0) - data.oMf[fid].translation


def test_softer_stiffness_deflects_more_in_proportion(tmp_path) -> None:
    """2.3: for the same push, K = 600 deflects 1000/600 times as much as K = 1000 (steady state K^-1 F)."""
    stiff = _push_deflection(1000.0, tmp_path)
    soft = _push_deflection(600.0, tmp_path)
    force = np.array([12.0, -8.0, 20.0])
    np.testing.assert_allclose(stiff, force / 1000.0, rtol=0.05, atol=2e-4)
    ratio = np.linalg.norm(soft) / np.linalg.norm(stiff)
    assert ratio == pytest.approx(1000.0 / 600.0, rel=0.05)


def test_potential_fields_reach_another_goal(tmp_path) -> None:
    """3: a second reachable goal (tool0 at q_0 with the shoulder pan turned by +1 rad), no obstacle touched."""
    from base_controllers.utils.robot_model import getRobotModel

    robot = getRobotModel()
    q_goal = Q0 + np.array([1.0, 0, 0, 0, 0, 0])
    goal = np.array([0.5, 0.35, 1.75]) + robot.framePlacement(q_goal, robot.model.getFrameId("tool0")).translation
    summary = run_lab({"exercise": "3", "control_type": "torque", "des_ee_goal": goal.tolist(), "duration": 25.0,
                       "results_dir": str(tmp_path)})
    assert summary["goal_error"] < 0.02
    assert summary["min_obstacle_distance"] > 0.02


def test_command_check_tells_finite_from_non_finite_even_past_overflow() -> None:
    from base_controllers.base_controller_fixed import _valid_command

    ok = np.zeros(6)
    assert _valid_command((ok, ok, ok), 6)
    assert _valid_command((ok, ok, np.full(6, 1.7e308)), 6)  # the sum overflows, the values are finite
    assert _valid_command((np.full(6, 1e200), ok, np.full(6, -1e200)), 6)
    for bad in (np.inf, -np.inf, np.nan):
        vector = ok.copy()
        vector[3] = bad
        assert not _valid_command((ok, vector, ok), 6)
        assert not _valid_command((np.full(6, 1.7e308), ok, vector), 6)
    assert not _valid_command((ok, np.zeros(5), ok), 6)
    assert not _valid_command((ok, ok, np.zeros((6, 1))), 6)


def test_a_bad_command_is_replaced_by_the_last_valid_one() -> None:
    from base_controllers.base_controller_fixed import BaseControllerFixed

    controller = BaseControllerFixed("ur5", transport="in_process")
    controller.startSimulator("empty")
    controller.loadModelAndPublishers()
    try:
        controller.startupProcedure()
        target = controller.q + 1e-4
        controller.send_des_jstate(target, np.zeros(6), controller.g)
        controller.rate.sleep()
        valid = (controller.q_des.copy(), controller.qd_des.copy(), controller.tau_ffwd.copy())
        assert np.all(valid[0] > controller.q - 1e-3) and np.all(np.isfinite(valid[1]))  # the limiter's first step
        nan_speed = np.zeros(6)
        nan_speed[2] = np.nan
        for bad in ((target + 0.1, nan_speed, controller.g), (target[:5], np.zeros(5), controller.g[:5])):
            controller.send_des_jstate(*bad)
            controller.rate.sleep()
            for sent, kept in zip((controller.q_des, controller.qd_des, controller.tau_ffwd), valid):
                np.testing.assert_array_equal(sent, kept)
        assert np.all(np.isfinite(controller.q)) and np.max(np.abs(controller.q - target)) < 1e-3
    finally:
        controller.deregister_node()
