"""Contact force from joint torques and a Kalman-filtered payload mass (lab exercise 2.5).

Dynamics with an external wrench ``w = [F; M]`` acting at a frame (world-
aligned, moment about the frame origin): ``M(q) qdd + h(q, qd) = tau + J^T w``
with ``h = C(q, qd) qd + g(q)`` and ``J`` the LOCAL_WORLD_ALIGNED frame
Jacobian. At zero acceleration (the lab's static case, qd = 0: ``g = tau + J^T F``):

    w = (J^T)^+ (h(q, qd) - tau),   F = w[:3],   payload m = -F_z / g.

The 6D pseudo-inverse is used and its force part kept: it is exact for any
wrench, while the lab's 3D form ``(J_lin^T)^+`` misreads a moment at the
tool (a payload whose centre of mass is off the tool origin) as force.
Near a wrist singularity the unobservable wrench directions are dropped
(truncated pseudo-inverse).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from filterpy.kalman import KalmanFilter

from base_controllers.params import GRAVITY
from base_controllers.utils.math_tools import svd

__all__ = ["PayloadEstimator", "estimateContactForce", "estimateContactWrench"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Singular values of J below this fraction of the largest are treated as zero.
_RCOND = 1e-6


def estimateContactWrench(
    robot: pin.RobotWrapper,
    q: np.ndarray,
    tau: np.ndarray,
    frame: str = "tool0",
    qd: np.ndarray | None = None,
    data: pin.Data | None = None,
) -> np.ndarray:
    """Wrench ``[F (N); M (N m)]`` the environment applies at ``frame``, world-aligned, from joint torques.

    ``q`` (rad), ``qd`` (rad/s, default zero) and ``tau`` (N m, the joint
    torques the motors apply) describe an instant of zero joint acceleration.
    ``data`` defaults to ``robot.data``.
    """
    model = robot.model
    data = robot.data if data is None else data
    q = np.asarray(q, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if q.shape != (model.nq,) or tau.shape != (model.nv,):
        raise ValueError(f"q and tau must have {model.nq} and {model.nv} entries, got {q.shape} and {tau.shape}")
    if not model.existFrame(frame):
        raise ValueError(f"unknown frame {frame!r}")
    if qd is None:
        bias = pin.computeGeneralizedGravity(model, data, q)
    else:
        bias = pin.nonLinearEffects(model, data, q, np.asarray(qd, dtype=float))
    J = pin.computeFrameJacobian(model, data, q, model.getFrameId(frame), _LWA)
    U, s, Vt = svd(J.T, False)
    inv_s = np.where(s > _RCOND * s[0], 1.0 / np.where(s > 0.0, s, 1.0), 0.0)
    return Vt.T.dot(inv_s * U.T.dot(bias - tau))


def estimateContactForce(
    robot: pin.RobotWrapper,
    q: np.ndarray,
    tau: np.ndarray,
    frame: str = "tool0",
    qd: np.ndarray | None = None,
    data: pin.Data | None = None,
) -> np.ndarray:
    """Force (N, world/base-aligned) the environment applies at ``frame``: the force part of
    :func:`estimateContactWrench`, ``F = (J^T)^+ (g(q) + C(q, qd) qd - tau)``."""
    return estimateContactWrench(robot, q, tau, frame, qd, data)[:3]


class PayloadEstimator:
    """Kalman filter (filterpy) on a constant payload mass measured as ``m = -F_z / g``.

    Model: ``m(k+1) = m(k) + w``, ``w ~ N(0, process_noise dt)`` (process noise
    spectral density in kg^2/s, so the filter's memory does not depend on the
    rate); measurement ``z = m + v``, ``v ~ N(0, measurement_noise)`` (kg^2).
    """

    def __init__(
        self,
        dt: float,
        process_noise: float = 1e-4,
        measurement_noise: float = 1e-2,
        initial_mass: float = 0.0,
        initial_variance: float = 100.0,
        gravity: float = GRAVITY,
    ) -> None:
        for name, value in (
            ("dt", dt),
            ("measurement_noise", measurement_noise),
            ("initial_variance", initial_variance),
            ("gravity", gravity),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(process_noise) and process_noise >= 0.0):
            raise ValueError(f"process_noise must be finite and >= 0, got {process_noise!r}")
        if not math.isfinite(initial_mass):
            raise ValueError(f"initial_mass must be finite, got {initial_mass!r}")
        self.dt = float(dt)
        self.gravity = float(gravity)
        self._initial = (float(initial_mass), float(initial_variance))
        self._kf = KalmanFilter(dim_x=1, dim_z=1)
        self._kf.F = np.eye(1)
        self._kf.H = np.eye(1)
        self._kf.Q = np.array([[process_noise * self.dt]])
        self._kf.R = np.array([[measurement_noise]])
        #: Last unfiltered mass measurement, kg (nan before the first one).
        self.raw_mass = math.nan
        self.reset()

    def reset(self) -> None:
        """Back to the initial mass and variance."""
        mass, variance = self._initial
        self._kf.x = np.array([[mass]])
        self._kf.P = np.array([[variance]])
        self.raw_mass = math.nan

    @property
    def mass(self) -> float:
        """Filtered payload mass, kg."""
        return float(self._kf.x[0, 0])

    @property
    def variance(self) -> float:
        """Variance of the filtered mass, kg^2."""
        return float(self._kf.P[0, 0])

    def update(self, F: np.ndarray) -> float:
        """Fold in one contact-force sample ``F`` (N, world-aligned; z up); returns the filtered mass (kg).

        A non-finite sample only advances the prediction.
        """
        raw = -float(np.asarray(F, dtype=float).reshape(-1)[2]) / self.gravity
        self._kf.predict()
        if math.isfinite(raw):
            self.raw_mass = raw
            self._kf.update(np.array([[raw]]))
        return self.mass
