"""The simulated joint drives (no rospy): Locosim's torque law and the position-mode servo.

Torque mode (``JointPIDController``, Locosim's ``ros_impedance_controller``):
tau = kp (q_des - q) + kd (qd_des - qd) + ki * integral(q_des - q) + tau_ffwd,
saturated at the joints' effort limits. Position mode
(``CascadePositionServo``): a position loop whose velocity command respects
the joint speed limits and the braking the drive can do, ahead of an
effort-limited velocity loop. Units: rad, rad/s, N m, s.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


class JointPIDController:
    """Joint-space PID with feed-forward and effort saturation, for ``joint_names``.

    The integral term is clamped so that ``ki * integral`` never exceeds the
    effort limit (anti-windup).
    """

    def __init__(
        self,
        joint_names: Sequence[str],
        kp: np.ndarray,
        ki: np.ndarray,
        kd: np.ndarray,
        effort_limits: np.ndarray,
    ) -> None:
        self._names = tuple(joint_names)
        self._index = {name: i for i, name in enumerate(self._names)}
        n = len(self._names)
        self._limits = np.asarray(effort_limits, dtype=float).reshape(n)
        if np.any(np.isnan(self._limits)) or np.any(self._limits <= 0.0):
            raise ValueError(f"effort limits must be positive (inf for none), got {self._limits.tolist()}")
        self._kp = np.zeros(n)
        self._ki = np.zeros(n)
        self._kd = np.zeros(n)
        self._integral = np.zeros(n)
        self._integral_bound = np.zeros(n)
        self._limits_list = self._limits.tolist()
        self.set_gains(self._names, kp, ki, kd)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint order of every vector of this controller."""
        return self._names

    @property
    def gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copies of (kp, ki, kd) in ``joint_names`` order."""
        return self._kp.copy(), self._ki.copy(), self._kd.copy()

    @property
    def effort_limits(self) -> np.ndarray:
        """Saturation torque of each joint, N m."""
        return self._limits.copy()

    def set_gains(self, joint_names: Sequence[str], kp: Sequence[float], ki: Sequence[float], kd: Sequence[float]) -> None:
        """Set the gains of the named joints; all or nothing.

        Raises ValueError (gains unchanged) on an unknown joint, a repeated
        joint, mismatched lengths, or a negative or non-finite gain.
        """
        names = list(joint_names)
        values = [np.asarray(v, dtype=float).reshape(-1) for v in (kp, ki, kd)]
        if any(v.size != len(names) for v in values):
            raise ValueError(
                f"set_gains: {len(names)} joints but {[v.size for v in values]} kp/ki/kd values"
            )
        if len(set(names)) != len(names):
            raise ValueError(f"set_gains: repeated joint in {names}")
        unknown = [name for name in names if name not in self._index]
        if unknown:
            raise ValueError(f"set_gains: unknown joint(s) {unknown}; known: {list(self._names)}")
        for label, vector in zip(("kp", "ki", "kd"), values):
            bad = [(name, float(g)) for name, g in zip(names, vector) if not (np.isfinite(g) and g >= 0.0)]
            if bad:
                raise ValueError(f"set_gains: {label} must be finite and non-negative, got {bad}")
        for i, name in enumerate(names):
            j = self._index[name]
            self._kp[j], self._ki[j], self._kd[j] = values[0][i], values[1][i], values[2][i]
        with np.errstate(divide="ignore", invalid="ignore"):
            self._integral_bound = np.where(self._ki > 0.0, self._limits / self._ki, 0.0)
        self._integral_active = bool(np.any(self._ki > 0.0))
        self._integral[self._ki == 0.0] = 0.0
        self._kp_list, self._ki_list, self._kd_list = self._kp.tolist(), self._ki.tolist(), self._kd.tolist()

    def reset_integral(self) -> None:
        """Forget the accumulated position error."""
        self._integral[:] = 0.0

    def torque(
        self,
        q: Sequence[float],
        qd: Sequence[float],
        q_des: Sequence[float],
        qd_des: Sequence[float],
        tau_ffwd: Sequence[float],
        dt: float,
    ) -> list[float]:
        """Saturated joint torques (N m, a list in ``joint_names`` order) for one control interval of ``dt`` s.

        The integral accumulates ``(q_des - q) dt`` before it is used. Plain
        Python on six numbers: this runs on every physics sub-step, where a
        numpy call costs about as much as the whole law; without an integral
        term (every ki zero, Locosim's gains) one loop does it all.
        """
        if self._integral_active:
            return self._pid_torque(q, qd, q_des, qd_des, tau_ffwd, dt)
        torques: list[float] = []
        for kp, kd, lim, d, m, vd, v, ff in zip(
            self._kp_list, self._kd_list, self._limits_list, q_des, q, qd_des, qd, tau_ffwd
        ):
            t = kp * (d - m) + kd * (vd - v) + ff
            torques.append(-lim if t < -lim else lim if t > lim else t)
        return torques

    def _pid_torque(
        self,
        q: Sequence[float],
        qd: Sequence[float],
        q_des: Sequence[float],
        qd_des: Sequence[float],
        tau_ffwd: Sequence[float],
        dt: float,
    ) -> list[float]:
        """``torque`` with the integral term (some ki > 0); the same arithmetic, in the same order."""
        error = [d - m for d, m in zip(q_des, q)]
        tau = [
            kp * e + kd * (vd - v) + ff
            for kp, kd, e, vd, v, ff in zip(self._kp_list, self._kd_list, error, qd_des, qd, tau_ffwd)
        ]
        self._integral += np.asarray(error) * dt
        np.clip(self._integral, -self._integral_bound, self._integral_bound, out=self._integral)
        tau = [t + ki * i for t, ki, i in zip(tau, self._ki_list, self._integral.tolist())]
        return [-lim if t < -lim else lim if t > lim else t for t, lim in zip(tau, self._limits_list)]


class CascadePositionServo:
    """Position-mode drive of an industrial arm: position error -> velocity command -> velocity loop.

    The velocity command of joint j is

        v_j = clip(qd_des_j + sign(e_j) min(k |e_j|, sqrt(2 a_j |e_j|)), -v_max_j, v_max_j),

    with ``e = q_des - q`` (rad), ``k`` the position gain (1/s), ``v_max``
    the joint speed limits (rad/s) and ``a_j`` the deceleration (rad/s^2)
    the joint can brake with (``braking``). The square-root branch is the
    speed from which braking at ``a_j`` stops on the set-point: a drive that
    lags behind an unreachable set-point catches up and stops without
    overshoot, and no integrator winds up. The velocity loop (the simulator's
    velocity motor, clipped at the effort limits) follows ``v``.
    """

    def __init__(self, position_gain: float, speed_limits: Sequence[float]) -> None:
        if not (np.isfinite(position_gain) and position_gain > 0.0):
            raise ValueError(f"position gain must be positive (1/s), got {position_gain!r}")
        limits = np.asarray(speed_limits, dtype=float).reshape(-1)
        if np.any(~np.isfinite(limits)) or np.any(limits <= 0.0):
            raise ValueError(f"speed limits must be positive and finite (rad/s), got {limits.tolist()}")
        self._gain = float(position_gain)
        self._limits = limits.tolist()

    @property
    def position_gain(self) -> float:
        """Gain k from position error to velocity command, 1/s."""
        return self._gain

    def linear_range(self, braking: Sequence[float]) -> list[float]:
        """Largest |e_j| (rad) for which the command is the linear k e_j, for decelerations ``braking``."""
        return [2.0 * a / (self._gain * self._gain) for a in braking]

    def velocity_command(
        self, q: Sequence[float], q_des: Sequence[float], qd_des: Sequence[float], braking: Sequence[float] | None
    ) -> list[float]:
        """Velocity command (rad/s) per joint; ``braking`` None means every error is in the linear range."""
        k = self._gain
        command: list[float] = []
        if braking is None:
            for m, d, vd, lim in zip(q, q_des, qd_des, self._limits):
                v = vd + k * (d - m)
                command.append(-lim if v < -lim else lim if v > lim else v)
            return command
        for m, d, vd, lim, a in zip(q, q_des, qd_des, self._limits, braking):
            e = d - m
            size = abs(e)
            correction = min(k * size, math.sqrt(2.0 * a * size))
            v = vd + (correction if e >= 0.0 else -correction)
            command.append(-lim if v < -lim else lim if v > lim else v)
        return command
