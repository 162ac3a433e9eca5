"""AdmittanceControl: the lab's discrete model against its closed forms, saturation, guards, IK coupling."""

from __future__ import annotations

import logging
import math
import types

import numpy as np
import pinocchio as pin
import pytest

from base_controllers.components.admittance_controller import AdmittanceControl
from base_controllers.components.inverse_kinematics.inv_kinematics_pinocchio import robotKinematics
from base_controllers.utils.robot_model import getRobotModel

DT = 1e-3
LAB_Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
CONF = {"dt": DT, "q_0": LAB_Q0, "ee_frame": "tool0"}


class RecordingIK:
    """Test double of robotKinematics: returns the guess and records the targets it was asked for."""

    ee_frame = "tool0"
    nq = 6

    def __init__(self) -> None:
        self.targets: list[np.ndarray] = []
        self.kwargs: list[dict] = []

    def endeffectorInverseKinematicsLineSearch(self, target, frame, q0, verbose, use_error, **kwargs):
        self.targets.append(np.array(target))
        self.kwargs.append({"frame": frame, **kwargs})
        return np.array(q0, dtype=float), True, False


def _run(ctrl: AdmittanceControl, forces: np.ndarray) -> np.ndarray:
    return np.array([ctrl.updateDisplacement(f) for f in forces])


def test_step_response_matches_exact_discrete_and_continuous_solutions() -> None:
    K, D, F = 1000.0, 300.0, np.array([0.0, 0.0, 30.0])
    ctrl = AdmittanceControl(RecordingIK(), K, D, CONF)
    n = 3000
    dp = _run(ctrl, np.tile(F, (n, 1)))
    k = np.arange(1, n + 1)
    # Exact solution of the backward-difference recursion: dp(k) = F/K (1 - r^k), r = D / (D + K dT).
    r = D / (D + K * DT)
    np.testing.assert_allclose(dp[:, 2], F[2] / K * (1.0 - r**k), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(dp[:, :2], 0.0, atol=0.0)
    # Continuous model D dp' + K dp = F: time constant D/K = 0.3 s, error of the order of dT / tau.
    tau = D / K
    continuous = F[2] / K * (1.0 - np.exp(-k * DT / tau))
    assert np.max(np.abs(dp[:, 2] - continuous)) < 0.5 * DT / tau * F[2] / K
    k_63 = int(np.argmax(dp[:, 2] >= (1.0 - math.exp(-1.0)) * F[2] / K)) + 1
    assert abs(k_63 * DT - tau) <= 2 * DT


def test_steady_state_is_the_compliance_exactly() -> None:
    rng = np.random.default_rng(20)
    A = rng.normal(size=(3, 3))
    K = A @ A.T + 500.0 * np.eye(3)
    B = rng.normal(size=(3, 3))
    D = B @ B.T + 50.0 * np.eye(3)
    F = np.array([12.0, -7.0, 4.0])
    ctrl = AdmittanceControl(RecordingIK(), K, D, CONF)
    dp = _run(ctrl, np.tile(F, (20000, 1)))[-1]
    np.testing.assert_allclose(dp, np.linalg.solve(K, F), rtol=1e-10)
    # K^-1 F is the fixed point of the recursion, to rounding.
    np.testing.assert_allclose(ctrl.updateDisplacement(F), np.linalg.solve(K, F), rtol=1e-12)


def test_non_axis_force_with_anisotropic_stiffness() -> None:
    K = np.diag([600.0, 1000.0, 2000.0])
    F = np.array([10.0, -20.0, 5.0])
    ctrl = AdmittanceControl(RecordingIK(), K, 300.0, CONF)
    dp = _run(ctrl, np.tile(F, (40000, 1)))[-1]
    np.testing.assert_allclose(dp, F / np.diag(K), rtol=1e-12)
    # Each axis is its own first-order lag D/K: after one step, dp = F / (D/dT + K).
    ctrl.reset()
    np.testing.assert_allclose(ctrl.updateDisplacement(F), F / (300.0 / DT + np.diag(K)), rtol=1e-12)


def test_halving_the_stiffness_doubles_the_deflection() -> None:
    F = np.array([0.0, 0.0, 30.0])
    stiff = _run(AdmittanceControl(RecordingIK(), 1000.0, 300.0, CONF), np.tile(F, (20000, 1)))[-1]
    soft = _run(AdmittanceControl(RecordingIK(), 500.0, 300.0, CONF), np.tile(F, (20000, 1)))[-1]
    np.testing.assert_allclose(soft, 2.0 * stiff, rtol=1e-9)


def test_saturation_without_windup() -> None:
    """A force that would shift 0.3 m saturates at 0.1 m; on release the decay from the boundary is the free
    decay of the unsaturated model started there (the same ticks to fall below 1 mm)."""
    K, D = 1000.0, 300.0
    direction = np.array([1.0, 2.0, -2.0]) / 3.0
    ctrl = AdmittanceControl(RecordingIK(), K, D, {**CONF, "max_displacement": 0.1})
    pushed = _run(ctrl, np.tile(300.0 * direction, (5000, 1)))
    assert np.max(np.linalg.norm(pushed, axis=1)) <= 0.1 + 1e-15
    np.testing.assert_allclose(pushed[-1], 0.1 * direction, rtol=1e-12)
    released = _run(ctrl, np.zeros((3000, 3)))

    reference = AdmittanceControl(RecordingIK(), K, D, {**CONF, "max_displacement": 10.0})
    _run(reference, np.tile(K * 0.1 * direction, (30000, 1)))  # settles exactly on the boundary, unsaturated
    np.testing.assert_allclose(reference.dp, 0.1 * direction, rtol=1e-12)
    free = _run(reference, np.zeros((3000, 3)))
    np.testing.assert_allclose(released, free, rtol=1e-9, atol=1e-15)
    r = D / (D + K * DT)
    np.testing.assert_allclose(np.linalg.norm(released, axis=1), 0.1 * r ** np.arange(1, 3001), rtol=1e-9)
    ticks = int(np.argmax(np.linalg.norm(released, axis=1) < 1e-3))
    assert ticks == int(np.argmax(np.linalg.norm(free, axis=1) < 1e-3)) == math.ceil(math.log(1e-2) / math.log(r)) - 1


def test_non_finite_force_is_replaced_by_the_last_valid_one(caplog: pytest.LogCaptureFixture) -> None:
    F = np.array([5.0, 0.0, 30.0])
    held = AdmittanceControl(RecordingIK(), 1000.0, 300.0, CONF)
    guarded = AdmittanceControl(RecordingIK(), 1000.0, 300.0, CONF)
    expected = _run(held, np.tile(F, (3000, 1)))
    forces = np.tile(F, (3000, 1))
    forces[1000:2500] = np.nan
    forces[1200, 1] = np.inf
    with caplog.at_level(logging.WARNING, logger="base_controllers.components.admittance_controller"):
        got = _run(guarded, forces)
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=0.0)
    warnings = [r for r in caplog.records if "non-finite" in r.getMessage()]
    assert len(warnings) == 2  # 1500 ignored samples, one warning per WARN_EVERY = 1000


@pytest.mark.parametrize(
    ("Kx", "Dx", "match"),
    [
        (np.array([[1000.0, 10.0, 0.0], [0.0, 1000.0, 0.0], [0.0, 0.0, 1000.0]]), 300.0, "Kx must be symmetric"),
        (-1000.0, 300.0, "Kx must be positive definite"),
        (np.diag([1000.0, 0.0, 1000.0]), 300.0, "Kx must be positive definite"),
        (1000.0, np.diag([300.0, -1.0, 300.0]), "Dx must be positive semi-definite"),
        (np.nan, 300.0, "Kx must be finite"),
        (1000.0, np.inf, "Dx must be finite"),
        (np.eye(2), 300.0, "Kx must be a scalar or a 3x3"),
    ],
)
def test_invalid_gains_are_refused_and_old_gains_kept(Kx, Dx, match: str) -> None:
    ctrl = AdmittanceControl(RecordingIK(), 1000.0, 300.0, CONF)
    with pytest.raises(ValueError, match=match):
        ctrl.setAdmittanceGains(Kx, Dx)
    np.testing.assert_array_equal(ctrl.Kx, 1000.0 * np.eye(3))
    np.testing.assert_array_equal(ctrl.Dx, 300.0 * np.eye(3))
    np.testing.assert_allclose(ctrl.updateDisplacement([0.0, 0.0, 30.0]), [0.0, 0.0, 30.0 / (300.0 / DT + 1000.0)])
    with pytest.raises(ValueError, match=match):
        AdmittanceControl(RecordingIK(), Kx, Dx, CONF)


def test_scalar_and_matrix_gains_agree_and_zero_damping_is_a_pure_spring() -> None:
    F = np.array([3.0, -1.0, 2.0])
    a = AdmittanceControl(RecordingIK(), 800.0, 200.0, CONF).updateDisplacement(F)
    b = AdmittanceControl(RecordingIK(), 800.0 * np.eye(3), 200.0 * np.eye(3), CONF).updateDisplacement(F)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(AdmittanceControl(RecordingIK(), 800.0, 0.0, CONF).updateDisplacement(F), F / 800.0)


def test_conf_as_module_and_missing_dt() -> None:
    module = types.ModuleType("L8_conf")
    module.dt = DT
    module.max_displacement = 0.05
    ctrl = AdmittanceControl(RecordingIK(), 1000.0, 300.0, module)
    assert ctrl.max_displacement == 0.05
    with pytest.raises(ValueError, match="'dt'"):
        AdmittanceControl(RecordingIK(), 1000.0, 300.0, {"q_0": LAB_Q0})
    with pytest.raises(ValueError, match="max_displacement"):
        AdmittanceControl(RecordingIK(), 1000.0, 300.0, {"dt": DT, "max_displacement": -1.0})


def test_reference_goes_through_the_postural_ik() -> None:
    ik = RecordingIK()
    ctrl = AdmittanceControl(ik, 1000.0, 300.0, CONF)
    p_des = np.array([-0.3, 0.5, -0.5])
    _q_des, target = ctrl.computeAdmittanceReference([0.0, 0.0, 30.0], p_des, LAB_Q0)
    np.testing.assert_allclose(target, p_des + ctrl.dp)
    np.testing.assert_allclose(ik.targets[-1], target)
    assert ik.kwargs[-1]["frame"] == "tool0" and ik.kwargs[-1]["postural_task"] is True
    np.testing.assert_array_equal(ik.kwargs[-1]["q_postural"], LAB_Q0)
    ctrl.setPosturalTask(np.zeros(6))
    ctrl.computeAdmittanceReference([0.0, 0.0, 30.0], p_des, LAB_Q0)
    np.testing.assert_array_equal(ik.kwargs[-1]["q_postural"], np.zeros(6))
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.dp, np.zeros(3))


def test_with_the_real_ik_the_tool_follows_the_shifted_set_point() -> None:
    """Exercise 2.3 in miniature: 30 N along z for 1 s from q0; FK(q_des) = p_des + dp every tick."""
    robot = getRobotModel("ur5")
    ikin = robotKinematics(robot, "tool0")
    ctrl = AdmittanceControl(ikin, 1000.0, 300.0, CONF)
    fid = robot.model.getFrameId("tool0")
    pin.framesForwardKinematics(robot.model, robot.data, LAB_Q0)
    p_des = robot.data.oMf[fid].translation.copy()
    q = LAB_Q0.copy()
    for _ in range(1000):
        q, target = ctrl.computeAdmittanceReference([0.0, 0.0, 30.0], p_des, q)
        assert ctrl.ik_success
        pin.framesForwardKinematics(robot.model, robot.data, q)
        np.testing.assert_allclose(robot.data.oMf[fid].translation, target, atol=1e-6)
    r = 300.0 / (300.0 + 1000.0 * DT)
    assert ctrl.dp[2] == pytest.approx(0.03 * (1.0 - r**1000), rel=1e-12)
