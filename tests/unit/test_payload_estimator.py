"""Contact force from joint torques and the Kalman payload estimate, against an arm model carrying the mass."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from base_controllers.components.payload_estimator import (
    PayloadEstimator,
    estimateContactForce,
    estimateContactWrench,
)
from base_controllers.params import GRAVITY
from base_controllers.utils.robot_model import getRobotModel

LAB_Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])


@pytest.fixture(scope="module")
def robot() -> pin.RobotWrapper:
    return getRobotModel("ur5")


def _with_point_mass(
    robot: pin.RobotWrapper, mass: float, offset: np.ndarray | None = None
) -> tuple[pin.Model, pin.Data]:
    """Copy of the model with a point mass rigidly attached at tool0 (+ offset in tool0's frame),
    added to the inertia of tool0's parent joint."""
    model = robot.model.copy()
    frame = model.frames[model.getFrameId("tool0")]
    joint = frame.parentJoint
    lever = frame.placement.act(np.zeros(3) if offset is None else np.asarray(offset, dtype=float))
    model.inertias[joint] = model.inertias[joint] + pin.Inertia(mass, lever, np.zeros((3, 3)))
    return model, model.createData()


@pytest.mark.parametrize("mass", [0.5, 2.0, 5.0])
def test_static_payload_is_recovered_exactly(robot: pin.RobotWrapper, mass: float) -> None:
    rng = np.random.default_rng(30)
    model_p, data_p = _with_point_mass(robot, mass)
    for q in [LAB_Q0, *rng.uniform(-2.5, 2.5, (10, 6))]:
        if abs(np.sin(q[4])) < 0.2:  # keep clear of the wrist singularity for this exactness check
            continue
        tau = pin.rnea(model_p, data_p, q, np.zeros(6), np.zeros(6))  # holding torque with the payload
        F = estimateContactForce(robot, q, tau)
        np.testing.assert_allclose(F, [0.0, 0.0, -mass * GRAVITY], atol=1e-9)
        assert -F[2] / GRAVITY == pytest.approx(mass, abs=1e-6)


def test_moving_arm_force_includes_the_payload_inertia(robot: pin.RobotWrapper) -> None:
    """At qdd = 0, qd != 0 the payload pushes with m (g - a), a = classical acceleration of tool0."""
    mass = 2.0
    model_p, data_p = _with_point_mass(robot, mass)
    q = LAB_Q0
    qd = np.array([0.3, -0.2, 0.4, 0.1, -0.5, 0.2])
    tau = pin.rnea(model_p, data_p, q, qd, np.zeros(6))
    F = estimateContactForce(robot, q, tau, qd=qd)
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q, qd, np.zeros(6))
    pin.updateFramePlacements(robot.model, data)
    acc = pin.getFrameClassicalAcceleration(
        robot.model, data, robot.model.getFrameId("tool0"), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    ).linear
    np.testing.assert_allclose(F, mass * (robot.model.gravity.linear - acc), atol=1e-9)
    # Ignoring qd would be wrong by the centripetal part.
    assert np.linalg.norm(estimateContactForce(robot, q, tau) - F) > 1e-2


def test_off_centre_payload_needs_the_6d_pseudo_inverse(robot: pin.RobotWrapper) -> None:
    """Mass 10 cm off the tool origin: the wrench has a moment; the force part stays m g exactly."""
    mass = 3.0
    offset = np.array([0.0, 0.0, 0.1])
    model_p, data_p = _with_point_mass(robot, mass, offset)
    q = LAB_Q0
    tau = pin.rnea(model_p, data_p, q, np.zeros(6), np.zeros(6))
    w = estimateContactWrench(robot, q, tau)
    np.testing.assert_allclose(w[:3], [0.0, 0.0, -mass * GRAVITY], atol=1e-9)
    pin.framesForwardKinematics(robot.model, robot.data, q)
    R = robot.data.oMf[robot.model.getFrameId("tool0")].rotation
    np.testing.assert_allclose(w[3:], np.cross(R @ offset, [0.0, 0.0, -mass * GRAVITY]), atol=1e-9)
    # The lab's 3D form (J_lin^T)^+ reads the moment as force.
    J = pin.computeFrameJacobian(
        robot.model, robot.data, q, robot.model.getFrameId("tool0"), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )
    F_3d = np.linalg.pinv(J[:3].T) @ (pin.computeGeneralizedGravity(robot.model, robot.data, q) - tau)
    assert np.linalg.norm(F_3d - w[:3]) > 0.1


def test_kalman_estimate_converges_and_is_smoother_than_raw(robot: pin.RobotWrapper) -> None:
    mass = 2.0
    model_p, data_p = _with_point_mass(robot, mass)
    q = LAB_Q0
    tau_true = pin.rnea(model_p, data_p, q, np.zeros(6), np.zeros(6))
    rng = np.random.default_rng(31)
    estimator = PayloadEstimator(dt=1e-3, process_noise=1e-4, measurement_noise=0.05)
    raw, filtered = [], []
    for _ in range(3000):
        F = estimateContactForce(robot, q, tau_true + rng.normal(0.0, 0.3, 6))
        filtered.append(estimator.update(F))
        raw.append(estimator.raw_mass)
    raw_tail, filt_tail = np.array(raw[-1000:]), np.array(filtered[-1000:])
    assert abs(estimator.mass - mass) < 0.02 * mass
    assert abs(filt_tail.mean() - mass) < 0.02 * mass
    assert filt_tail.var() < 0.05 * raw_tail.var()
    assert estimator.variance < raw_tail.var()


def test_kalman_steady_gain_matches_the_scalar_riccati_solution() -> None:
    """Random-walk mass: the steady posterior variance P (prior P + Q) solves P^2 + Q P - Q R = 0."""
    Q, R, dt = 2e-3, 0.04, 1e-3
    estimator = PayloadEstimator(dt=dt, process_noise=Q / dt, measurement_noise=R)
    for _ in range(20000):
        estimator.update([0.0, 0.0, -GRAVITY])
    posterior = (-Q + np.sqrt(Q * Q + 4 * Q * R)) / 2
    assert estimator.variance == pytest.approx(posterior, rel=1e-9)
    prior = posterior + Q
    assert posterior == pytest.approx(prior * R / (prior + R), rel=1e-12)
    assert estimator.mass == pytest.approx(1.0, abs=1e-12)


def test_non_finite_sample_only_predicts_and_reset_restores() -> None:
    estimator = PayloadEstimator(dt=1e-3, initial_mass=0.0, initial_variance=1.0)
    m1 = estimator.update([0.0, 0.0, -2.0 * GRAVITY])
    v1 = estimator.variance
    assert estimator.update([0.0, 0.0, np.nan]) == m1
    assert estimator.variance > v1
    estimator.reset()
    assert estimator.mass == 0.0 and estimator.variance == 1.0
    with pytest.raises(ValueError, match="measurement_noise"):
        PayloadEstimator(dt=1e-3, measurement_noise=0.0)


def test_invalid_inputs(robot: pin.RobotWrapper) -> None:
    with pytest.raises(ValueError, match="unknown frame"):
        estimateContactForce(robot, LAB_Q0, np.zeros(6), frame="nope")
    with pytest.raises(ValueError, match="entries"):
        estimateContactForce(robot, LAB_Q0, np.zeros(5))
