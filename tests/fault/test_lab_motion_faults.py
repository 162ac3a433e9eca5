"""Faults in what the lab is asked to do: unreachable targets, a 500 N push in torque mode, a singular wrist.

In process (the lab's code on the simulator core, no master): the measured
joint states are the simulator's, the same values the ROS node publishes on
/ur5/joint_states. Every figure is computed here from them with the model
(Pinocchio), not taken from the lab's summary: joint speeds (measured and by
finite differences of q), torques against the URDF's effort limits, tool
positions by forward kinematics.
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from lab_tools import Q0, SPEED_LIMIT, finite_numbers
from lab_exercises.L8_admittance import LabAdmittanceController, load_parameters

BASE = np.array([0.5, 0.35, 1.75])
CUBE_CENTER = np.array([0.125, 0.75, 0.975])
#: 2 m from the base (the UR5 reaches about 0.85 m), base frame, m.
FAR_REFERENCE = [1.6, 1.2, -0.5]
#: q_0 with wrist_2 = 0: wrist_1 and wrist_3 axes aligned (a wrist singularity), rad.
WRIST_SINGULAR = [0.5, -1.0, 1.0, -1.7, 0.0, 0.0]
SIGNALS = ("q", "qd", "tau", "q_des", "qd_des", "tau_ffwd")


def run(tmp_path: Path, values: dict, torque: bool = False) -> tuple[LabAdmittanceController, dict]:
    """One in-process run starting at the lab's q_0 (no homing to do); the controller (its log) and summary.json."""
    values = {"results_dir": str(tmp_path), **values}
    lab, robot = load_parameters(values.get, set(values))
    world = "tavolo_obstacles" if lab["exercise"] == "3" else "tavolo"
    controller = LabAdmittanceController(lab, robot, "in_process", {"q_init": np.array(robot["q_0"], dtype=float)})
    controller.startSimulator(world, use_torque_control=torque)
    controller.loadModelAndPublishers()
    try:
        controller.run()
    finally:
        controller.deregister_node()
    return controller, json.loads((tmp_path / "summary.json").read_text())


def assert_finite_and_slow(controller: LabAdmittanceController) -> float:
    """Every logged signal finite; measured joint speeds and command steps under the limit. The peak speed."""
    log = controller.log
    for name in SIGNALS:
        assert np.all(np.isfinite(log[name])), f"non-finite {name}"
    measured = float(np.max(np.abs(log["qd"])))
    differenced = float(np.max(np.abs(np.diff(log["q"], axis=0)))) / controller.dt
    commanded = float(np.max(np.abs(np.diff(log["q_des"], axis=0)))) / controller.dt
    assert measured <= SPEED_LIMIT, f"a joint moved at {measured:.2f} rad/s (measured)"
    assert differenced <= SPEED_LIMIT, f"a joint moved at {differenced:.2f} rad/s (from q)"
    assert commanded <= SPEED_LIMIT, f"a set-point stepped at {commanded:.2f} rad/s"
    return measured


def tool_positions(controller: LabAdmittanceController, q: np.ndarray) -> np.ndarray:
    """tool0 positions (base frame, m) at the joint positions ``q`` (rows)."""
    model, data = controller.robot.model, controller.robot.data
    fid = model.getFrameId("tool0")
    positions = []
    for qi in q:
        pin.framesForwardKinematics(model, data, qi)
        positions.append(data.oMf[fid].translation.copy())
    return np.array(positions)


# ---------------------------------------------------------------------- unreachable targets
@pytest.mark.parametrize(
    ("exercise", "extra"),
    [("1.3", {}), ("1.4", {}), ("1.5", {"poly_duration": 1.0})],
)
def test_reference_2_m_away(tmp_path: Path, caplog, exercise: str, extra: dict) -> None:
    """IK fails: finite commands, joints under 3.15 rad/s, a warning, ik_success false in summary.json."""
    with caplog.at_level(logging.WARNING, logger="L8_admittance"):
        controller, summary = run(tmp_path, {"exercise": exercise, "ee_reference": FAR_REFERENCE, "duration": 1.5,
                                             **extra})
    peak = assert_finite_and_slow(controller)
    assert any("IK did not reach" in r.getMessage() for r in caplog.records), "no warning"
    assert summary["ik_success"] is False and summary["ik_failures"] >= 1 and summary["out_of_workspace"] is True
    final = tool_positions(controller, controller.log["q"][-1:])[0]
    reach = np.linalg.norm(final - np.array(FAR_REFERENCE))
    assert summary["final_position_error"] == pytest.approx(reach, abs=1e-3)
    assert reach > 1.0
    print(f"{exercise}: {summary['ik_failures']} IK failures, peak joint speed {peak:.3f} rad/s, "
          f"tool {reach:.3f} m short")


def test_goal_inside_an_obstacle(tmp_path: Path, caplog) -> None:
    """Exercise 3, goal at the cube's centre: a warning, finite torques, slow joints, goal_error reported."""
    with caplog.at_level(logging.WARNING, logger="L8_admittance"):
        controller, summary = run(tmp_path, {"exercise": "3", "control_type": "torque",
                                             "des_ee_goal": CUBE_CENTER.tolist(), "duration": 3.0}, torque=True)
    peak = assert_finite_and_slow(controller)
    assert any("inside obstacle cube" in r.getMessage() for r in caplog.records), "no warning"
    assert not finite_numbers({k: v for k, v in summary.items() if k != "error"}), finite_numbers(summary)
    assert summary["goal_clearance"] == 0.0
    assert summary["min_obstacle_distance"] >= 0.0
    final = BASE + tool_positions(controller, controller.log["q"][-1:])[0]
    # The summary is computed at the last measured state, one tick after the last logged one.
    assert summary["goal_error"] == pytest.approx(np.linalg.norm(final - CUBE_CENTER), abs=1e-3)
    assert summary["goal_error"] > 0.125, "tool0 inside the cube"
    print(f"3: goal inside the cube, goal error {summary['goal_error']:.3f} m, "
          f"closest control point {summary['min_obstacle_distance']:.3f} m, peak joint speed {peak:.3f} rad/s")


# ---------------------------------------------------------------------- 500 N in torque mode
def test_500_N_push_in_torque_mode(tmp_path: Path) -> None:
    """2.3, torque mode, |F| = 500 N: shift saturated at max_displacement, |tau| within the URDF limits, return.

    The push throws the tool about 55 cm away (the joints at their speed clamp); 3 s after it the tool is
    back (0.05 mm measured; 2 s after it, 2.7 mm: the drives bring the arm back along limited set-points).
    """
    force = [300.0, -200.0, 346.0]
    controller, summary = run(tmp_path, {"exercise": "2.3", "control_type": "torque", "push_force": force,
                                         "push_time": 0.3, "push_duration": 1.0, "duration": 4.3}, torque=True)
    log = controller.log
    for name in SIGNALS + ("p_reference", "contact_force"):
        assert np.all(np.isfinite(log[name])), f"non-finite {name}"
    limit = float(controller.lab["max_displacement"])
    shift = np.linalg.norm(log["p_reference"] - log["p_nominal"], axis=1)
    t = log["time"] - summary["exercise_start"]
    pushed = (t >= 0.8) & (t < 1.3)
    assert np.max(shift) <= limit + 1e-9, f"admittance shift {np.max(shift):.4f} m > {limit} m"
    assert np.min(shift[pushed]) > 0.99 * limit, f"shift not saturated: {np.min(shift[pushed]):.4f} m"
    effort = np.asarray(controller.model.effortLimit)
    torque = np.max(np.abs(log["tau"]), axis=0)
    assert np.all(torque <= effort + 1e-6), f"measured |tau| {torque} over the limits {effort}"
    assert np.any(torque >= effort - 1e-3), "the efforts never saturated: not a huge push"
    home = tool_positions(controller, Q0[None, :])[0]
    final = tool_positions(controller, log["q"][-1:])[0]
    assert np.linalg.norm(final - home) < 0.002, f"tool {np.linalg.norm(final - home) * 1000:.2f} mm from home"
    peak = float(np.max(np.abs(log["qd"])))
    print(f"500 N, torque mode: shift {np.max(shift):.4f} m (limit {limit}), |tau| max {torque.round(1)}, "
          f"return {np.linalg.norm(final - home) * 1000:.3f} mm, peak joint speed {peak:.2f} rad/s")


# ---------------------------------------------------------------------- singular wrist
@pytest.mark.parametrize(
    ("exercise", "extra"),
    [("1.3", {}), ("1.5", {"poly_duration": 1.5}), ("2.3", {"push_time": 0.2, "push_duration": 0.5})],
)
def test_wrist_singular_start(tmp_path: Path, exercise: str, extra: dict) -> None:
    """q_0 with wrist_2 = 0 (wrist_1 and wrist_3 aligned): the Cartesian exercises keep joint speeds bounded."""
    controller, summary = run(tmp_path, {"exercise": exercise, "q_0": WRIST_SINGULAR, "duration": 1.5, **extra})
    model, data = controller.robot.model, controller.robot.data
    jacobian = pin.computeFrameJacobian(model, data, np.array(WRIST_SINGULAR), model.getFrameId("tool0"),
                                        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    assert np.linalg.svd(jacobian, compute_uv=False)[-1] < 1e-9, "q_0 is not singular"
    peak = assert_finite_and_slow(controller)
    assert summary["error"] is None
    print(f"{exercise} from a wrist singularity: peak joint speed {peak:.3f} rad/s")
