"""What the simulator reports after each step (no rospy)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SimState:
    """Measured state of the robot at simulated ``time``.

    ``q`` (rad), ``qd`` (rad/s) and ``tau`` (N m) are in the simulator's
    ``joint_names`` order. ``tau`` is the joint torque the drives produced
    over the last step (torque mode: the commanded torque after saturation;
    position mode: the servo's torque), averaged over the physics sub-steps.
    ``wrench`` is the wrist force/torque sensor: force (N) then torque (N m)
    that the environment (contacts, pushes, payload weight and inertia)
    applies on the tool, in world axes, about the ``tool0`` origin.
    """

    time: float
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    wrench: np.ndarray

    @property
    def force(self) -> np.ndarray:
        """Force part of ``wrench``, N, world axes."""
        return self.wrench[:3]

    @property
    def torque(self) -> np.ndarray:
        """Torque part of ``wrench`` about the tool0 origin, N m, world axes."""
        return self.wrench[3:]
