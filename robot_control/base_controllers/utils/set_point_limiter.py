"""Joint set-point limiter: bounded speed and acceleration toward the requested position.

A real UR5 goes into protective stop on a set-point jump; this limiter turns
any jump of the reference into a motion with joint speed at most ``v_max``
and acceleration at most ``a_max``, stopping on the target without overshoot
(the speed toward a target e away is at most about sqrt(2 a_max |e|)). A reference
that moves within the limits passes through unchanged.

``a_max`` can change every tick (``set_acceleration``): ``feasible_acceleration``
gives the bound the arm's drives can follow at the present state, from the
mass matrix, the gravity and velocity torques and the effort limits.
"""

from __future__ import annotations

import math

import numpy as np


def feasible_acceleration(
    mass: np.ndarray, bias: np.ndarray, effort: np.ndarray, a_nominal: np.ndarray, share: float, floor: float
) -> np.ndarray:
    """Joint acceleration bounds (rad/s^2) the drives can give at the present state.

    ``s a_nominal``, with the largest ``s`` in [floor, 1] such that any joint
    accelerations within the bounds need at most ``share`` of the effort
    limits: ``sum_i |M_ji| s a_i + |b_j| <= share tau_max_j`` for every joint j,
    with ``M`` the mass matrix (kg m^2) and ``b`` the gravity and velocity
    torques (N m) at the state. One ``s`` for all joints keeps a multi-joint
    motion coordinated. ``floor`` keeps the arm moving where gravity alone
    takes the share (the drive then lags, it does not stop).
    """
    demand = np.abs(mass) @ a_nominal
    spare = share * effort - np.abs(bias)
    scale = float((spare / demand).min())
    return a_nominal * min(max(scale, floor), 1.0)


def _positive(name: str, value: np.ndarray) -> None:
    """Refuse a limit that is not finite and > 0, naming the setting."""
    if not np.all(np.isfinite(value)) or not np.all(value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value}")


def _read_only(values: np.ndarray) -> np.ndarray:
    """A read-only view of ``values``: a setting cannot change behind the constants derived from it."""
    view = values.view()
    view.flags.writeable = False
    return view


class SetPointLimiter:
    """Per-joint limiter of position set-points sent every ``dt`` s.

    The settings are read-only (``dt``, ``v_max``, ``a_max``); only the
    acceleration limits change, through ``set_acceleration``, which recomputes
    the per-tick constants derived from them.

    Args:
        v_max: joint speed limits, rad/s (> 0), one per joint (their number sets the joints').
        a_max: joint acceleration limits, rad/s^2 (> 0), one per joint or one for all.
        dt: command period, s (> 0).

    Raises:
        ValueError: a setting that is not finite and > 0, or of the wrong shape; the message names it.
    """

    def __init__(self, v_max: np.ndarray, a_max: np.ndarray | float, dt: float) -> None:
        v_max = np.array(v_max, dtype=float)
        if v_max.ndim != 1 or v_max.size == 0:
            raise ValueError(f"v_max must be one speed limit per joint (a non-empty vector), got {v_max}")
        _positive("v_max", v_max)
        _positive("dt", np.asarray(dt, dtype=float))
        self._dt = float(dt)
        self._v_max = _read_only(v_max)
        self._v_min = _read_only(-v_max)
        self._v_max_list: list[float] = v_max.tolist()
        self.q: np.ndarray | None = None
        self.v = np.zeros_like(v_max)
        self.set_acceleration(a_max)

    @property
    def dt(self) -> float:
        """Command period, s (read-only)."""
        return self._dt

    @property
    def v_max(self) -> np.ndarray:
        """Joint speed limits, rad/s (read-only)."""
        return self._v_max

    @property
    def a_max(self) -> np.ndarray:
        """Joint acceleration limits of this tick, rad/s^2 (read-only: change them with ``set_acceleration``)."""
        return self._a_max

    def set_acceleration(self, a_max: np.ndarray | float) -> None:
        """Acceleration limits (rad/s^2, > 0, one per joint or one for all) from this tick on."""
        values = np.asarray(a_max, dtype=float)
        if values.ndim > 1 or values.size not in (1, self._v_max.size):
            raise ValueError(
                f"a_max must be one acceleration limit for all joints or one per joint "
                f"({self._v_max.size}), got {values}"
            )
        # On Python floats: numpy's broadcast and checks of six numbers cost more than the rest of this call.
        accelerations: list[float] = values.reshape(-1).tolist()
        if len(accelerations) == 1:  # one for all joints
            accelerations *= self._v_max.size
        if not all(0.0 < a < math.inf for a in accelerations):
            raise ValueError(f"a_max must be finite and > 0, got {values}")
        self._a_max = _read_only(np.array(accelerations))
        # Per-joint constants of a tick, as Python floats: a dt, (a dt)^2 and 8 a.
        dt = self._dt
        self._dv_list: list[float] = [a * dt for a in accelerations]
        self._dv2_list: list[float] = [dv * dv for dv in self._dv_list]
        self._eight_a_list: list[float] = [8.0 * a for a in accelerations]

    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Start from position ``q`` (rad) moving at ``v`` (rad/s, default 0)."""
        self.q = np.array(q, dtype=float)
        self.v = np.zeros_like(self.q) if v is None else np.array(v, dtype=float)

    def _step(
        self, q_now: np.ndarray, q_target: np.ndarray, qd_target: np.ndarray
    ) -> tuple[list[float], list[float], bool]:
        """Set-points and speeds (rad, rad/s) of one tick from ``q_now`` (rad), joint by joint, and whether all reached.

        A joint reaches its request when ``|e / dt| <= v_max``,
        ``|e / dt - v| <= a_max dt`` and ``|qd_target - v| <= a_max dt``
        (``e = q_target - q``): it moves at ``e / dt``. Another aims at the
        fastest speed from which braking at ``a_max``, one tick at a time,
        stops within ``|e|`` (``v (v + a dt) / (2 a) <= |e|``), or at
        ``e / dt`` if slower, within ``v_max``; its speed changes by at most
        ``a_max dt``. On Python floats: a dozen operations per joint.
        """
        dt = self._dt
        positions, speeds = [], []
        reached = True
        for target, q, rate, v, v_max, dv, dv2, eight_a in zip(
            q_target.tolist(),
            q_now.tolist(),
            qd_target.tolist(),
            self.v.tolist(),
            self._v_max_list,
            self._dv_list,
            self._dv2_list,
            self._eight_a_list,
        ):
            error = target - q
            wanted = error / dt
            reach = abs(wanted)
            if reach <= v_max and abs(wanted - v) <= dv and abs(rate - v) <= dv:
                speed = wanted
            else:
                reached = False
                sign = 1.0 if error > 0.0 else -1.0 if error < 0.0 else 0.0
                braking = sign * 0.5 * (math.sqrt(dv2 + eight_a * abs(error)) - dv)
                goal = braking if abs(braking) < reach else wanted
                goal = min(max(goal, -v_max), v_max)
                speed = min(max(goal, v - dv), v + dv)
            positions.append(q + speed * dt)
            speeds.append(speed)
        return positions, speeds, reached

    def __call__(self, q_target: np.ndarray, qd_target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The limited (q_des, qd_des) of this tick for the requested ones.

        When the request is reachable within one tick at the limits, it is
        passed through exactly; otherwise the set-point advances at the
        limited speed, and that speed is the velocity set-point.
        """
        if self.q is None:
            self.reset(q_target, qd_target)
            return np.array(q_target, dtype=float), self.v.copy()
        q_target = np.asarray(q_target, dtype=float)
        qd_target = np.asarray(qd_target, dtype=float)
        positions, speeds, reached = self._step(self.q, q_target, qd_target)
        if reached:  # passed through exactly, the speed set-point within the limits
            self.q = q_target.copy()
            self.v = np.minimum(np.maximum(qd_target, self._v_min), self._v_max)
        else:
            self.q, self.v = np.array(positions), np.array(speeds)
        return self.q.copy(), self.v.copy()
