"""Point-to-point polynomial trajectories (lab exercise 1.5), per coordinate.

``p(t) = p0 + (p1 - p0) s(tau)``, ``tau = (t - t0) / T`` in [0, 1], with the
time-scaling ``s``:

* ``cubic``: ``s = 3 tau^2 - 2 tau^3``; zero velocity at both ends, peak speed
  ``1.5 L / T`` at mid-time (L = |p1 - p0| per coordinate);
* ``quintic``: ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``; zero velocity and
  acceleration at both ends, peak speed ``1.875 L / T``.

Before ``t0`` the trajectory rests at ``p0``, after ``t0 + T`` at ``p1``
(velocity and acceleration zero). Units follow the inputs: m (or rad for
Euler angles) and s.

:class:`EulerOrientationTrajectory` interpolates roll-pitch-yaw angles this
way (the lab's hint) and returns the rotation matrix with the world-frame
angular velocity and acceleration.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from base_controllers.utils.math_tools import (
    eul2Rot,
    eulerAccelerationsToAngularAcceleration,
    eulerRatesToAngularVelocity,
)

__all__ = ["POLY_TYPES", "EulerOrientationTrajectory", "PolynomialTrajectory", "time_scaling"]

PolyType = Literal["cubic", "quintic"]
#: Accepted values of ``poly_type``.
POLY_TYPES: tuple[str, ...] = ("cubic", "quintic")


def time_scaling(poly_type: str, tau: float) -> tuple[float, float, float]:
    """``(s, ds/dtau, d2s/dtau2)`` of the normalised profile at ``tau``, clamped to [0, 1]."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    if poly_type == "cubic":
        return t2 * (3.0 - 2.0 * tau), 6.0 * tau * (1.0 - tau), 6.0 - 12.0 * tau
    if poly_type == "quintic":
        t3 = t2 * tau
        return (
            t3 * (10.0 - 15.0 * tau + 6.0 * t2),
            30.0 * t2 * (1.0 - 2.0 * tau + t2),
            60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2),
        )
    raise ValueError(f"poly_type must be one of {POLY_TYPES}, got {poly_type!r}")


class PolynomialTrajectory:
    """Rest-to-rest polynomial from ``p0`` to ``p1`` in ``duration`` seconds, starting at ``t0``."""

    def __init__(
        self, p0: np.ndarray, p1: np.ndarray, duration: float, poly_type: PolyType = "quintic", t0: float = 0.0
    ) -> None:
        if poly_type not in POLY_TYPES:
            raise ValueError(f"poly_type must be one of {POLY_TYPES}, got {poly_type!r}")
        if not (math.isfinite(duration) and duration > 0.0):
            raise ValueError(f"duration must be finite and > 0 s, got {duration!r}")
        if not math.isfinite(t0):
            raise ValueError(f"t0 must be finite, got {t0!r}")
        start = np.array(p0, dtype=float).reshape(-1)
        end = np.array(p1, dtype=float).reshape(-1)
        if start.shape != end.shape or not (np.all(np.isfinite(start)) and np.all(np.isfinite(end))):
            raise ValueError(f"p0 and p1 must be finite vectors of the same length, got {p0!r} and {p1!r}")
        self.poly_type: str = poly_type
        self.duration = float(duration)
        self.t0 = float(t0)
        self.p0 = start
        self.p1 = end
        self._delta = end - start

    @property
    def t_end(self) -> float:
        """Time at which ``p1`` is reached (s)."""
        return self.t0 + self.duration

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration (new arrays) at time ``t`` (s), clamped outside the motion."""
        T = self.duration
        tau = (t - self.t0) / T
        if tau >= 1.0:
            return self.p1.copy(), np.zeros_like(self.p1), np.zeros_like(self.p1)
        s, ds, dds = time_scaling(self.poly_type, tau)
        delta = self._delta
        return self.p0 + s * delta, (ds / T) * delta, (dds / (T * T)) * delta

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.evaluate(t)


class EulerOrientationTrajectory:
    """Orientation moving from ``rpy0`` to ``rpy1`` (rad) along a polynomial in roll-pitch-yaw angles.

    With ``shortest=True`` each target angle is first shifted by a multiple of
    2 pi to lie within pi of the start angle. Keep |pitch| away from pi/2,
    where the Euler-rate map is singular.
    """

    def __init__(
        self,
        rpy0: np.ndarray,
        rpy1: np.ndarray,
        duration: float,
        poly_type: PolyType = "quintic",
        t0: float = 0.0,
        shortest: bool = True,
    ) -> None:
        start = np.array(rpy0, dtype=float).reshape(-1)
        end = np.array(rpy1, dtype=float).reshape(-1)
        if start.shape != (3,) or end.shape != (3,):
            raise ValueError(f"rpy0 and rpy1 must be 3 angles (rad), got {rpy0!r} and {rpy1!r}")
        if shortest:
            end = end - 2.0 * math.pi * np.round((end - start) / (2.0 * math.pi))
        self.angles = PolynomialTrajectory(start, end, duration, poly_type, t0)

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(w_R_e, omega, omega_dot, rpy)`` at ``t``: rotation, world-frame angular velocity (rad/s),
        angular acceleration (rad/s^2) and the Euler angles (rad)."""
        rpy, rpy_dot, rpy_ddot = self.angles.evaluate(t)
        omega = eulerRatesToAngularVelocity(rpy, rpy_dot)
        omega_dot = eulerAccelerationsToAngularAcceleration(rpy, rpy_dot, rpy_ddot)
        return eul2Rot(rpy), omega, omega_dot, rpy
