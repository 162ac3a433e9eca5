"""math_tools: Euler angles, skew, orientation error and Euler-rate maps vs independent constructions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm, logm
from scipy.spatial.transform import Rotation

from base_controllers.utils.math_tools import (
    Math,
    Tomega,
    angularAccelerationToEulerAccelerations,
    angularVelocityToEulerRates,
    computeOrientationError,
    eul2Rot,
    eulerAccelerationsToAngularAcceleration,
    eulerRatesToAngularVelocity,
    rot2eul,
    skew,
    svd,
)


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _random_rpy(rng: np.random.Generator, n: int) -> np.ndarray:
    """Angles away from the gimbal lock: roll, yaw in (-pi, pi), pitch in (-1.4, 1.4)."""
    return np.column_stack([rng.uniform(-3.1, 3.1, n), rng.uniform(-1.4, 1.4, n), rng.uniform(-3.1, 3.1, n)])


def test_eul2rot_is_zyx_product() -> None:
    rng = np.random.default_rng(0)
    for r, p, y in _random_rpy(rng, 50):
        np.testing.assert_allclose(eul2Rot([r, p, y]), _rz(y) @ _ry(p) @ _rx(r), atol=1e-14)


def test_eul2rot_matches_scipy_extrinsic_xyz() -> None:
    """Rz(y) Ry(p) Rx(r) is scipy's extrinsic 'xyz' sequence (r, p, y): a second, independent source."""
    rpy = np.array([-1.9, -0.5, -0.1])
    np.testing.assert_allclose(eul2Rot(rpy), Rotation.from_euler("xyz", rpy).as_matrix(), atol=1e-14)


def test_rot2eul_inverts_eul2rot() -> None:
    rng = np.random.default_rng(1)
    for rpy in _random_rpy(rng, 50):
        np.testing.assert_allclose(rot2eul(eul2Rot(rpy)), rpy, atol=1e-12)


def test_rot2eul_gimbal_lock_returns_an_equivalent_triple() -> None:
    for pitch in (np.pi / 2, -np.pi / 2):
        R = eul2Rot([0.3, pitch, -0.7])
        np.testing.assert_allclose(eul2Rot(rot2eul(R)), R, atol=1e-12)


def test_rot2eul_rejects_non_rotations() -> None:
    with pytest.raises(ValueError, match="rotation"):
        rot2eul(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="3x3"):
        rot2eul(np.eye(2))


def test_eul2rot_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="rpy"):
        eul2Rot([0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="rpy"):
        eul2Rot([0.0, 1.0])


def test_skew_is_cross_product() -> None:
    rng = np.random.default_rng(2)
    for v, u in zip(rng.normal(size=(20, 3)), rng.normal(size=(20, 3))):
        S = skew(v)
        np.testing.assert_allclose(S @ u, np.cross(v, u), atol=1e-14)
        np.testing.assert_allclose(S, -S.T, atol=0.0)


def test_orientation_error_against_matrix_logarithm() -> None:
    """e_o = w_R_e vee(logm(w_R_e^T w_R_d)), with scipy's general matrix logarithm."""
    rng = np.random.default_rng(3)
    for _ in range(30):
        w_R_e = Rotation.random(random_state=rng).as_matrix()
        w_R_d = Rotation.random(random_state=rng).as_matrix()
        L = np.real(logm(w_R_e.T @ w_R_d))
        local = np.array([L[2, 1], L[0, 2], L[1, 0]])
        if np.linalg.norm(local) > 3.0:  # near pi the axis sign is ambiguous
            continue
        np.testing.assert_allclose(computeOrientationError(w_R_e, w_R_d), w_R_e @ local, atol=1e-9)


def test_orientation_error_rotates_actual_onto_desired_in_world() -> None:
    """exp(skew(e_o)) w_R_e = w_R_d: the error is a world-frame rotation vector."""
    rng = np.random.default_rng(4)
    for _ in range(30):
        w_R_e = Rotation.random(random_state=rng).as_matrix()
        w_R_d = Rotation.from_rotvec(rng.uniform(-1.0, 1.0, 3)).as_matrix() @ w_R_e
        e_o = computeOrientationError(w_R_e, w_R_d)
        np.testing.assert_allclose(expm(skew(e_o)) @ w_R_e, w_R_d, atol=1e-12)
    np.testing.assert_allclose(computeOrientationError(w_R_e, w_R_e), np.zeros(3), atol=1e-15)


def test_euler_rate_map_matches_finite_differences() -> None:
    """omega = vee(R_dot R^T) from a central difference of eul2Rot along rpy + t rpy_dot."""
    rng = np.random.default_rng(5)
    h = 1e-6
    for rpy, rpy_dot in zip(_random_rpy(rng, 20), rng.normal(size=(20, 3))):
        R_dot = (eul2Rot(rpy + h * rpy_dot) - eul2Rot(rpy - h * rpy_dot)) / (2 * h)
        W = R_dot @ eul2Rot(rpy).T
        omega_fd = np.array([W[2, 1], W[0, 2], W[1, 0]])
        np.testing.assert_allclose(eulerRatesToAngularVelocity(rpy, rpy_dot), omega_fd, atol=1e-8)
        np.testing.assert_allclose(angularVelocityToEulerRates(rpy, omega_fd), rpy_dot, atol=1e-7)


def test_tomega_closed_form() -> None:
    r, p, y = 0.4, -0.3, 1.2
    expected = np.array(
        [[np.cos(y) * np.cos(p), -np.sin(y), 0.0], [np.sin(y) * np.cos(p), np.cos(y), 0.0], [-np.sin(p), 0.0, 1.0]]
    )
    np.testing.assert_allclose(Tomega([r, p, y]), expected, atol=1e-14)


def test_angular_acceleration_matches_finite_differences() -> None:
    """omega_dot from differentiating omega(t) along a quadratic Euler-angle path."""
    rng = np.random.default_rng(6)
    h = 1e-5
    for rpy0, v, a in zip(_random_rpy(rng, 10), rng.normal(size=(10, 3)), rng.normal(size=(10, 3))):

        def omega(t: float) -> np.ndarray:
            return eulerRatesToAngularVelocity(rpy0 + v * t + 0.5 * a * t * t, v + a * t)  # noqa: B023  (used in this iteration)

        fd = (omega(h) - omega(-h)) / (2 * h)
        np.testing.assert_allclose(eulerAccelerationsToAngularAcceleration(rpy0, v, a), fd, atol=1e-7)
        np.testing.assert_allclose(angularAccelerationToEulerAccelerations(rpy0, v, fd), a, atol=1e-6)


def test_euler_rate_inverse_refused_at_gimbal_lock() -> None:
    with pytest.raises(ValueError, match="pitch"):
        angularVelocityToEulerRates([0.0, np.pi / 2, 0.0], [0.0, 0.0, 1.0])


def test_math_class_exposes_functions() -> None:
    m = Math()
    np.testing.assert_array_equal(m.eul2Rot([0.1, 0.2, 0.3]), eul2Rot([0.1, 0.2, 0.3]))
    np.testing.assert_array_equal(m.skew([1.0, 2.0, 3.0]), skew([1.0, 2.0, 3.0]))


@pytest.mark.parametrize("shape", [(3, 6), (6, 6), (6, 3)])
@pytest.mark.parametrize("full", [True, False])
def test_svd_matches_numpy(shape: tuple[int, int], full: bool) -> None:
    a = np.random.default_rng(7).normal(size=shape)
    U, s, Vt = svd(a, full)
    U_np, s_np, Vt_np = np.linalg.svd(a, full_matrices=full)
    assert U.shape == U_np.shape and Vt.shape == Vt_np.shape
    np.testing.assert_allclose(s, s_np, atol=1e-12)
    k = s.size
    np.testing.assert_allclose(U[:, :k] @ np.diag(s) @ Vt[:k], a, atol=1e-12)
    np.testing.assert_allclose(Vt @ Vt.T, np.eye(Vt.shape[0]), atol=1e-12)
