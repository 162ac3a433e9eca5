"""Rotation helpers of lab 8 (Locosim's ``math_tools``), built on Pinocchio's SO(3) tools.

Conventions:

* Euler angles are roll-pitch-yaw ``rpy = (r, p, y)`` in rad with
  ``R = Rz(y) Ry(p) Rx(r)`` (ZYX, Locosim's and Pinocchio's ``rpy``).
* Rotation matrices ``a_R_b`` map coordinates in frame b to frame a; ``w`` is
  the world (or the world-aligned base) frame, ``e`` the end-effector.
* Angular velocities and orientation errors are expressed in the world frame
  unless a name says otherwise.

Module-level functions are the API; :class:`Math` exposes the same functions
as methods for code written against Locosim's ``Math()`` object.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from ros_impedance_controller.finite import finite_vector

__all__ = [
    "Math",
    "Tomega",
    "angularAccelerationToEulerAccelerations",
    "angularVelocityToEulerRates",
    "computeOrientationError",
    "eul2Rot",
    "eulerAccelerationsToAngularAcceleration",
    "eulerRatesToAngularVelocity",
    "rot2eul",
    "skew",
    "svd",
]


def _as_vector3(value: np.ndarray, name: str) -> np.ndarray:
    """``value`` as a finite float (3,) array; ValueError naming ``name`` otherwise."""
    return finite_vector(name, value, 3)


def _as_rotation(value: np.ndarray, name: str, tol: float = 1e-6) -> np.ndarray:
    """``value`` as a (3, 3) rotation matrix (orthonormal, det +1 within ``tol``)."""
    mat = np.asarray(value, dtype=float)
    if mat.shape != (3, 3) or not np.all(np.isfinite(mat)):
        raise ValueError(f"{name} must be a finite 3x3 matrix, got {value!r}")
    if np.max(np.abs(mat.T @ mat - np.eye(3))) > tol or np.linalg.det(mat) < 0.0:
        raise ValueError(f"{name} is not a rotation matrix: {mat.tolist()}")
    return mat


def eul2Rot(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrix of roll-pitch-yaw angles (rad): ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = _as_vector3(rpy, "rpy")
    return pin.rpy.rpyToMatrix(r, p, y)


def rot2eul(R: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw angles (rad) of a rotation matrix, inverse of :func:`eul2Rot`.

    Ranges: roll and yaw in [-pi, pi], pitch in [-pi/2, pi/2]; at pitch = +-pi/2
    (gimbal lock) one of the equivalent triples is returned.
    """
    return np.asarray(pin.rpy.matrixToRpy(_as_rotation(R, "R")), dtype=float)


def skew(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix ``[v]x`` with ``skew(v) @ u == np.cross(v, u)``."""
    return pin.skew(_as_vector3(v, "v"))


def computeOrientationError(w_R_e: np.ndarray, w_R_des: np.ndarray) -> np.ndarray:
    """Orientation error (rad), world frame: ``e_o = w_R_e log3(w_R_e^T w_R_des)``.

    The axis-angle vector that rotates the actual end-effector frame onto the
    desired one (lab eq. 1, ERRATA 1.4), expressed in the world frame; it is
    zero when the two coincide and its norm is the rotation angle in [0, pi].
    """
    w_R_e = _as_rotation(w_R_e, "w_R_e")
    w_R_des = _as_rotation(w_R_des, "w_R_des")
    return w_R_e @ pin.log3(w_R_e.T @ w_R_des)


def Tomega(rpy: np.ndarray) -> np.ndarray:
    """Matrix ``T(rpy)`` with ``omega_world = T(rpy) @ rpy_dot`` (Locosim's name).

    Columns: the world-frame roll, pitch and yaw axes ``Rz Ry e_x``, ``Rz e_y``, ``e_z``.
    Singular at pitch = +-pi/2.
    """
    return pin.rpy.computeRpyJacobian(_as_vector3(rpy, "rpy"), pin.ReferenceFrame.WORLD)


def eulerRatesToAngularVelocity(rpy: np.ndarray, rpy_dot: np.ndarray) -> np.ndarray:
    """World-frame angular velocity (rad/s) of roll-pitch-yaw angles moving at ``rpy_dot`` (rad/s)."""
    return Tomega(rpy) @ _as_vector3(rpy_dot, "rpy_dot")


def angularVelocityToEulerRates(rpy: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw rates (rad/s) that produce the world-frame angular velocity ``omega`` (rad/s).

    Raises ValueError at the gimbal lock (|pitch| = pi/2), where the map is not invertible.
    """
    rpy = _as_vector3(rpy, "rpy")
    _check_not_gimbal_lock(rpy)
    inverse = pin.rpy.computeRpyJacobianInverse(rpy, pin.ReferenceFrame.WORLD)
    return inverse @ _as_vector3(omega, "omega")


def eulerAccelerationsToAngularAcceleration(rpy: np.ndarray, rpy_dot: np.ndarray, rpy_ddot: np.ndarray) -> np.ndarray:
    """World-frame angular acceleration (rad/s^2): ``omega_dot = T rpy_ddot + T_dot rpy_dot``."""
    rpy = _as_vector3(rpy, "rpy")
    rpy_dot = _as_vector3(rpy_dot, "rpy_dot")
    t_dot = pin.rpy.computeRpyJacobianTimeDerivative(rpy, rpy_dot, pin.ReferenceFrame.WORLD)
    return Tomega(rpy) @ _as_vector3(rpy_ddot, "rpy_ddot") + t_dot @ rpy_dot


def angularAccelerationToEulerAccelerations(rpy: np.ndarray, rpy_dot: np.ndarray, omega_dot: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw accelerations (rad/s^2) giving the world-frame angular acceleration ``omega_dot``."""
    rpy = _as_vector3(rpy, "rpy")
    rpy_dot = _as_vector3(rpy_dot, "rpy_dot")
    _check_not_gimbal_lock(rpy)
    t_dot = pin.rpy.computeRpyJacobianTimeDerivative(rpy, rpy_dot, pin.ReferenceFrame.WORLD)
    rhs = _as_vector3(omega_dot, "omega_dot") - t_dot @ rpy_dot
    return pin.rpy.computeRpyJacobianInverse(rpy, pin.ReferenceFrame.WORLD) @ rhs


def svd(a: np.ndarray, full_matrices: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``U, s, Vt`` with ``a = U diag(s) Vt``, as ``np.linalg.svd``, for small matrices in control loops.

    Calls LAPACK's ``dgesdd`` through scipy, without numpy's per-call
    overhead (about 4 us instead of 9 us for a 3x6 matrix); falls back to
    ``np.linalg.svd`` if LAPACK reports no convergence.
    """
    u, s, vt, info = lapack.dgesdd(a, full_matrices=int(full_matrices))
    if info != 0:
        return np.linalg.svd(a, full_matrices=full_matrices)
    return u, s, vt


def _check_not_gimbal_lock(rpy: np.ndarray, tol: float = 1e-9) -> None:
    if abs(np.cos(rpy[1])) < tol:
        raise ValueError(f"Euler-rate map is singular at pitch = +-pi/2: rpy = {rpy.tolist()}")


class Math:
    """Locosim's ``Math()`` helper: the module's functions as methods."""

    eul2Rot = staticmethod(eul2Rot)
    rot2eul = staticmethod(rot2eul)
    skew = staticmethod(skew)
    Tomega = staticmethod(Tomega)
    computeOrientationError = staticmethod(computeOrientationError)
    eulerRatesToAngularVelocity = staticmethod(eulerRatesToAngularVelocity)
    angularVelocityToEulerRates = staticmethod(angularVelocityToEulerRates)
