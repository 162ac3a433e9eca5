"""Foundation: the mounted UR5 model, the lab's parameters and Locosim's service definition."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import least_squares

import base_controllers.params as conf
from base_controllers.utils.robot_model import CONTROL_POINT_FRAMES, getRobotModel, repository_root

# Standard Denavit-Hartenberg parameters of the UR5 (Universal Robots' data sheet):
# a_i, alpha_i, d_i (m, rad). An independent route to tool0 from the URDF's.
DH_A = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
DH_ALPHA = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)
DH_D = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)

LAB_Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
LAB_TARGET_BASE = np.array([-0.3, 0.5, -0.5])


def _dh(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])


def world_tool0_dh(q: np.ndarray) -> np.ndarray:
    """World pose of tool0 from the DH chain and the mounting, as a 4x4 matrix.

    The ROS base_link of the UR description is the DH base turned by pi about z;
    the mount turns the arm by pi about x below a world-aligned base_link at the spawn point.
    """
    chain = np.eye(4)
    for i in range(6):
        chain = chain @ _dh(DH_A[i], DH_ALPHA[i], DH_D[i], q[i])
    rz_pi = np.diag([-1.0, -1.0, 1.0, 1.0])
    rx_pi = np.diag([1.0, -1.0, -1.0, 1.0])
    mount = np.eye(4)
    mount[:3, 3] = conf.base_offset()
    return mount @ rx_pi @ rz_pi @ chain


@pytest.fixture(scope="module")
def robot() -> pin.RobotWrapper:
    return getRobotModel("ur5")


def test_urdf_has_control_point_frames(robot: pin.RobotWrapper) -> None:
    assert robot.model.nq == 6
    names = [f.name for f in robot.model.frames]
    for frame in CONTROL_POINT_FRAMES:
        assert frame in names, frame
    assert "wrist_3_link-tool0_fixed_joint" in names
    assert [robot.model.names[i] for i in range(1, 7)] == conf.robot_params["ur5"]["joint_names"]


def test_control_points_lie_on_the_links(robot: pin.RobotWrapper) -> None:
    """upper_arm_link_middle halfway along the upper arm, forearm_link_end at the wrist."""
    model, data = robot.model, robot.data
    pin.framesForwardKinematics(model, data, LAB_Q0)
    pos = {
        f: data.oMf[model.getFrameId(f)].translation
        for f in ("forearm_link", "forearm_link_middle", "forearm_link_end", "wrist_1_link")
    }
    np.testing.assert_allclose(pos["forearm_link_end"], pos["wrist_1_link"], atol=1e-12)
    np.testing.assert_allclose(
        pos["forearm_link_middle"], 0.5 * (pos["forearm_link"] + pos["forearm_link_end"]), atol=1e-12
    )


def test_tool0_fk_matches_dh_and_mount(robot: pin.RobotWrapper) -> None:
    rng = np.random.default_rng(42)
    model, data = robot.model, robot.data
    fid = model.getFrameId("tool0")
    for q in [LAB_Q0, np.zeros(6), *rng.uniform(-np.pi, np.pi, (20, 6))]:
        pin.framesForwardKinematics(model, data, q)
        expected = world_tool0_dh(q)
        world = conf.base_offset() + data.oMf[fid].translation
        np.testing.assert_allclose(world, expected[:3, 3], atol=1e-9)
        np.testing.assert_allclose(data.oMf[fid].rotation, expected[:3, :3], atol=1e-9)


def test_arm_hangs_below_the_base(robot: pin.RobotWrapper) -> None:
    """Mounted upside-down: at q = 0 the shoulder lies below base_link (negative base-frame z)."""
    pin.framesForwardKinematics(robot.model, robot.data, np.zeros(6))
    shoulder = robot.data.oMf[robot.model.getFrameId("shoulder_link")].translation
    np.testing.assert_allclose(shoulder, [0.0, 0.0, -0.089159], atol=1e-12)


def test_lab_target_is_reachable(robot: pin.RobotWrapper) -> None:
    """Exercise 1.3's base-frame target [-0.3, 0.5, -0.5] is reached by some q (independent solver)."""
    model, data = robot.model, robot.data
    fid = model.getFrameId("tool0")

    def residual(q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[fid].translation - LAB_TARGET_BASE

    sol = least_squares(residual, LAB_Q0, xtol=1e-14, ftol=1e-14, gtol=1e-14)
    assert np.linalg.norm(residual(sol.x)) < 1e-6


def test_params_values() -> None:
    p = conf.robot_params["ur5"]
    for key in (
        "dt",
        "kp",
        "kd",
        "ki",
        "q_0",
        "joint_names",
        "ee_frame",
        "real_robot",
        "control_type",
        "spawn_x",
        "spawn_y",
        "spawn_z",
        "buffer_size",
    ):
        assert key in p, key
    # Locosim keys that would do nothing here are not offered (the lab refuses them by name).
    assert not {"control_mode", "gripper_sim", "w_postural"} & set(p)
    assert p["dt"] == 0.001
    np.testing.assert_array_equal(p["q_0"], LAB_Q0)
    np.testing.assert_array_equal(p["kp"], [300, 300, 300, 30, 30, 1])
    np.testing.assert_array_equal(p["kd"], [20, 20, 20, 5, 5, 0.5])
    assert (p["spawn_x"], p["spawn_y"], p["spawn_z"]) == (0.5, 0.35, 1.75)
    assert p["ee_frame"] == "tool0"
    assert p["control_type"] in ("position", "torque")


def test_set_pids_md5_is_locosims() -> None:
    from ros_impedance_controller.msg import pid
    from ros_impedance_controller.srv import set_pids

    assert set_pids._md5sum == "8b825b98503459e2c6dd4e723c0dcb96"
    assert pid.__slots__ == ["joint_name", "p_value", "i_value", "d_value"]


def test_urdf_is_generator_output() -> None:
    """robot_urdf/ur5.urdf is exactly what the committed generator writes (deterministic)."""
    root = repository_root()
    result = subprocess.run([sys.executable, str(root / "robot_urdf" / "generate_ur5_urdf.py"), "--check"], check=False)
    assert result.returncode == 0, "robot_urdf/ur5.urdf is stale: run robot_urdf/generate_ur5_urdf.py"


def test_every_joint_has_dynamics_tags() -> None:
    text = (repository_root() / "robot_urdf" / "ur5.urdf").read_text()
    assert text.count('<dynamics damping="0.0" friction="0.0" />') == 6
