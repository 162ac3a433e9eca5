"""The per-joint PID + feed-forward law of Locosim's ``ros_impedance_controller`` (no rospy).

tau = kp (q_des - q) + kd (qd_des - qd) + ki * integral(q_des - q) + tau_ffwd,
saturated at the joints' effort limits. Units: rad, rad/s, N m, s.
"""
from __future__ import annotations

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
