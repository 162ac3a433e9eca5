"""The ur_robot_driver emulation's logic (no master) and the lab's real-robot refusals."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lab_exercises.L8_admittance import load_parameters
from base_controllers.utils.parameters import ConfigError
from ros_impedance_controller.sim_config import ControlType, SimConfig
from ros_impedance_controller.ur_driver_emulation import (
    BEST_EFFORT,
    POSITION_CONTROLLER,
    STRICT,
    TORQUE_CONSTANTS,
    ControllerManager,
    DriverParameterError,
    WristSensor,
    driver_sim_config,
    motor_currents,
    physics_substeps,
    pop_driver_options,
    tool_force_exceeds,
)

JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
          "wrist_3_joint")


def test_driver_options_defaults_and_the_rest_untouched() -> None:
    options, rest = pop_driver_options({"driver": "ur", "dt": 0.001, "world": "tavolo"})
    assert options.enabled and options.loop_hz == 500.0 and options.period == pytest.approx(0.002)
    assert options.protective_stop_force == 150.0
    assert rest == {"dt": 0.001, "world": "tavolo"}
    options, rest = pop_driver_options({"world": "tavolo"})
    assert not options.enabled and rest == {"world": "tavolo"}


@pytest.mark.parametrize("params, words", [
    ({"driver": "fanuc"}, ("driver", "fanuc")),
    ({"driver": "ur", "loop_hz": 0}, ("loop_hz",)),
    ({"driver": "ur", "ft_bias": "[1, 2]"}, ("ft_bias", "6 numbers")),
    ({"driver": "ur", "ft_noise": "[-1, 0]"}, ("ft_noise",)),
    ({"driver": "ur", "protective_stop_force": -5}, ("protective_stop_force",)),
    ({"loop_hz": 125}, ("loop_hz", "driver:=ur")),
])
def test_bad_driver_options_are_refused_naming_them(params: dict, words: tuple[str, ...]) -> None:
    with pytest.raises(DriverParameterError) as error:
        pop_driver_options(params)
    for word in words:
        assert word in str(error.value)


def test_sim_config_one_step_per_period_with_1_ms_physics(tmp_path) -> None:
    urdf = tmp_path / "x.urdf"
    urdf.write_text("<robot/>")
    options, _ = pop_driver_options({"driver": "ur"})
    config = driver_sim_config(SimConfig(urdf_path=urdf, control_type="torque"), options)
    assert config.dt == pytest.approx(0.002) and config.substeps == 2 and config.sub_dt == pytest.approx(0.001)
    assert config.control_type is ControlType.POSITION
    assert physics_substeps(1.0 / 125.0) == 8


def test_controller_manager_starts_as_the_driver_and_refuses_a_conflict() -> None:
    manager = ControllerManager.ur_default(JOINTS)
    assert manager.running("scaled_pos_joint_traj_controller") and manager.running("joint_state_controller")
    assert manager.loaded["pos_joint_traj_controller"].state == "initialized"
    assert POSITION_CONTROLLER not in manager.loaded
    assert manager.load(POSITION_CONTROLLER) and not manager.load(POSITION_CONTROLLER)
    before = {n: c.state for n, c in manager.loaded.items()}
    assert manager.switch([POSITION_CONTROLLER], [], STRICT) == (False, [])
    assert {n: c.state for n, c in manager.loaded.items()} == before
    assert manager.switch([POSITION_CONTROLLER], ["nonexistent"], STRICT) == (False, [])
    ok, started = manager.switch([POSITION_CONTROLLER], ["scaled_pos_joint_traj_controller", "nonexistent"],
                                 BEST_EFFORT)
    assert ok and started == [POSITION_CONTROLLER]
    assert manager.running(POSITION_CONTROLLER)
    assert manager.loaded["scaled_pos_joint_traj_controller"].state == "stopped"
    assert not manager.unload(POSITION_CONTROLLER)
    assert manager.resources(POSITION_CONTROLLER) == list(JOINTS) and manager.resources("joint_state_controller") == []


def test_wrist_sensor_bias_in_sensor_axes_noise_seeded_and_zeroing() -> None:
    R = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    force = np.array([0.0, 0.0, 30.0, 0.0, 0.0, 0.0])
    bias = np.array([4.0, -3.0, 6.0, 0.2, -0.1, 0.15])
    a, b = WristSensor(bias, (0.2, 0.005), seed=3), WristSensor(bias, (0.2, 0.005), seed=3)
    readings = np.array([a.read(force, R) for _ in range(2000)])
    np.testing.assert_array_equal(readings[0], b.read(force, R))
    np.testing.assert_allclose(readings.mean(axis=0)[:3], R.T @ force[:3] + bias[:3], atol=0.03)
    np.testing.assert_allclose(readings.std(axis=0)[:3], 0.2, rtol=0.1)
    a.zero()
    after = np.array([a.read(force, R) for _ in range(2000)])
    np.testing.assert_allclose(after.mean(axis=0), np.zeros(6), atol=0.1)  # offset: the mean of 50 readings
    push = np.array([a.read(force * 2.0, R) for _ in range(2000)]).mean(axis=0)
    np.testing.assert_allclose(R @ push[:3], [0.0, 0.0, 30.0], atol=0.15)


def test_currents_and_the_stop_threshold() -> None:
    tau = np.array([26.0, -13.0, 9.0, 4.5, 0.0, -9.0])
    np.testing.assert_allclose(motor_currents(tau), tau / np.array(TORQUE_CONSTANTS))
    assert tool_force_exceeds(np.array([0.0, 0.0, 150.1, 0.0, 0.0, 0.0]), 150.0)
    assert not tool_force_exceeds(np.array([100.0, 100.0, 0.0, 50.0, 0.0, 0.0]), 150.0)


@pytest.mark.parametrize("given, words", [
    ({"exercise": "2.3", "control_type": "torque"}, ("'control_type'", "torque is refused with real_robot true")),
    ({"exercise": "3", "control_type": "torque"}, ("'exercise'", "exercise 3", "refused with real_robot true")),
])
def test_the_lab_refuses_what_the_real_robot_cannot_do(given: dict, words: tuple[str, ...]) -> None:
    values = {**given, "real_robot": "true"}
    with pytest.raises(ConfigError) as error:
        load_parameters(values.get, set(values))
    for word in words:
        assert word in str(error.value)


def test_the_lab_accepts_position_control_on_the_real_robot() -> None:
    values = {"exercise": "2.3", "real_robot": "true", "real_robot_max_joint_speed": "0.5"}
    _, robot = load_parameters(values.get, set(values))
    assert robot["real_robot"] is True and robot["real_robot_max_joint_speed"] == 0.5
    values = {"exercise": "2.3", "real_robot": "true", "real_robot_max_joint_speed": "0"}
    with pytest.raises(ConfigError, match="real_robot_max_joint_speed"):
        load_parameters(values.get, set(values))
