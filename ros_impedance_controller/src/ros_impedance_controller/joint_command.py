"""A joint command (Locosim's ``/command``) and its merge into the previous one (no rospy)."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JointCommand:
    """References for every joint, in the simulator's joint order: rad, rad/s, N m."""

    q_des: np.ndarray
    qd_des: np.ndarray
    tau_ffwd: np.ndarray

    @classmethod
    def hold(cls, q: np.ndarray) -> "JointCommand":
        """Stay at ``q`` at rest, with no feed-forward torque."""
        q = np.array(q, dtype=float)
        return cls(q_des=q, qd_des=np.zeros_like(q), tau_ffwd=np.zeros_like(q))

    def with_positions(self, joint_names: Sequence[str], names: Sequence[str], positions: Sequence[float]) -> "JointCommand":
        """This command with the named joints asked to stay at ``positions`` at rest, no feed-forward."""
        q_des, qd_des, tau = self.q_des.copy(), self.qd_des.copy(), self.tau_ffwd.copy()
        for name, value in zip(names, positions):
            i = list(joint_names).index(name)
            q_des[i], qd_des[i], tau[i] = float(value), 0.0, 0.0
        return JointCommand(q_des=q_des, qd_des=qd_des, tau_ffwd=tau)


def merge_command(
    previous: JointCommand,
    joint_names: Sequence[str],
    names: Sequence[str],
    position: Sequence[float],
    velocity: Sequence[float],
    effort: Sequence[float],
) -> JointCommand:
    """The command a JointState message asks for, starting from ``previous``.

    Without ``names`` the vectors are in ``joint_names`` order and
    ``position`` must cover every joint; with ``names`` only those joints
    change. An empty ``velocity`` or ``effort`` means zeros for the joints
    addressed. Raises ValueError (naming the field) on unknown or repeated
    names, a length mismatch or a non-finite value.
    """
    order = list(joint_names)
    addressed = list(names) if len(names) else order
    if len(set(addressed)) != len(addressed):
        raise ValueError(f"command: repeated joint names in {addressed}")
    unknown = [name for name in addressed if name not in order]
    if unknown:
        raise ValueError(f"command: unknown joint(s) {unknown}; known: {order}")
    indices = [order.index(name) for name in addressed]
    fields = {}
    for label, values, required in (("position", position, True), ("velocity", velocity, False), ("effort", effort, False)):
        array = np.asarray(values, dtype=float).reshape(-1)
        if array.size == 0 and not required:
            array = np.zeros(len(addressed))
        if array.size != len(addressed):
            raise ValueError(f"command: {label} has {array.size} values for {len(addressed)} joints")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"command: {label} must be finite, got {array.tolist()}")
        fields[label] = array
    q_des, qd_des, tau = previous.q_des.copy(), previous.qd_des.copy(), previous.tau_ffwd.copy()
    q_des[indices] = fields["position"]
    qd_des[indices] = fields["velocity"]
    tau[indices] = fields["effort"]
    return JointCommand(q_des=q_des, qd_des=qd_des, tau_ffwd=tau)
