"""Configuration of the PyBullet simulator core (no rospy).

Units: SI throughout (m, s, rad, N m, kg). Gains are per joint, in the order
of ``joint_names``: ``kp`` in N m/rad, ``kd`` in N m s/rad, ``ki`` in N m/(rad s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import numpy as np

from .finite import all_finite

#: Joint order of the UR5 (Locosim's) everywhere in this project: commands, states, gains.
UR5_JOINT_NAMES: tuple[str, ...] = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)

#: Standard gravity, m/s^2 (along -z of the world frame).
GRAVITY: float = 9.81


class ControlType(str, Enum):
    """How the simulated drives follow the command (Locosim's ``control_type``)."""

    #: tau = kp (q_des - q) + kd (qd_des - qd) + ki integral + tau_ffwd, saturated.
    TORQUE = "torque"
    #: A stiff position servo tracks q_des / qd_des; tau_ffwd is ignored.
    POSITION = "position"

    @classmethod
    def parse(cls, value: str | ControlType) -> ControlType:
        """The control type named by ``value`` ("torque" or "position")."""
        try:
            return cls(value)
        except ValueError:
            raise ValueError(f"control_type must be 'torque' or 'position', got {value!r}") from None


def _vector(name: str, value: object, size: int) -> np.ndarray:
    """``value`` as a float vector of ``size`` finite entries, or ValueError naming ``name``."""
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (size,):
        raise ValueError(f"{name} must have {size} values, got {array.size}: {value!r}")
    if not all_finite(array.tolist()):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array


@dataclass
class SimConfig:
    """Everything the simulator core needs to build its world.

    ``spawn`` is the world position of the URDF root link (``base_link``, m);
    the root is world-aligned (the URDF itself carries the upside-down mount).
    ``dt`` is the command period (s); each ``step`` integrates it in
    ``substeps`` physics sub-steps, and the torque-mode joint loop is closed
    on every sub-step (a drive's loop runs faster than the command).
    ``joint_damping`` / ``joint_friction`` (N m s/rad, N m) override the
    URDF's ``<dynamics>`` values when given. ``position_gain`` and
    ``velocity_gain`` are the position servo's gains (PyBullet motor units:
    the fraction of the position error, and of the velocity error, that the
    servo removes per sub-step).
    """

    urdf_path: Path
    joint_names: tuple[str, ...] = UR5_JOINT_NAMES
    spawn: tuple[float, float, float] = (0.5, 0.35, 1.75)
    dt: float = 0.001
    substeps: int = 1
    control_type: ControlType = ControlType.TORQUE
    kp: np.ndarray = field(default_factory=lambda: np.array([300.0, 300.0, 300.0, 30.0, 30.0, 1.0]))
    kd: np.ndarray = field(default_factory=lambda: np.array([20.0, 20.0, 20.0, 5.0, 5.0, 0.5]))
    ki: np.ndarray = field(default_factory=lambda: np.zeros(6))
    q_init: np.ndarray = field(default_factory=lambda: np.zeros(6))
    world: str | None = None
    gui: bool = False
    payload_mass: float = 0.0
    gravity: float = GRAVITY
    position_gain: float = 0.1
    velocity_gain: float = 1.0
    joint_damping: np.ndarray | None = None
    joint_friction: np.ndarray | None = None
    tool_link: str = "tool0"
    payload_link: str = "payload_link"
    sensor_joint: str = "wrist_3_link-tool0_fixed_joint"

    def __post_init__(self) -> None:
        self.urdf_path = Path(self.urdf_path)
        self.joint_names = tuple(self.joint_names)
        self.control_type = ControlType.parse(self.control_type)
        n = len(self.joint_names)
        if n == 0 or len(set(self.joint_names)) != n:
            raise ValueError(f"joint_names must be distinct and non-empty, got {list(self.joint_names)}")
        self.spawn = tuple(_vector("spawn", self.spawn, 3).tolist())
        for name in ("kp", "kd", "ki"):
            gains = _vector(name, getattr(self, name), n)
            if np.any(gains < 0.0):
                raise ValueError(f"{name} must be non-negative, got {gains.tolist()}")
            setattr(self, name, gains)
        self.q_init = _vector("q_init", self.q_init, n)
        for name in ("joint_damping", "joint_friction"):
            value = getattr(self, name)
            if value is not None:
                array = _vector(name, value, n)
                if np.any(array < 0.0):
                    raise ValueError(f"{name} must be non-negative, got {array.tolist()}")
                setattr(self, name, array)
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"dt must be a positive time in s, got {self.dt!r}")
        if isinstance(self.substeps, bool) or int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {self.substeps!r}")
        self.substeps = int(self.substeps)
        if not (math.isfinite(self.payload_mass) and self.payload_mass >= 0.0):
            raise ValueError(f"payload_mass must be a non-negative mass in kg, got {self.payload_mass!r}")
        if not math.isfinite(self.gravity):
            raise ValueError(f"gravity must be finite, got {self.gravity!r}")
        for name in ("position_gain", "velocity_gain"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= 1.0):
                raise ValueError(f"{name} must be in (0, 1], got {value!r}")

    @property
    def sub_dt(self) -> float:
        """Physics time step, s."""
        return self.dt / self.substeps
