"""The interface between a controller and the robot (simulated or real)."""

from __future__ import annotations

import sys
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from base_controllers.errors import BaseControllersError

#: ``__slots__`` for the per-tick sample where dataclasses can make them (3.10+); plain on 3.8.
_SLOTS = {"slots": True} if sys.version_info >= (3, 10) else {}


@dataclass(**_SLOTS)
class JointStateSample:
    """One measurement of the robot, in the transport's ``joint_names`` order.

    Attributes:
        time: sim (or robot) time of the measurement, s.
        q: joint positions, rad.
        qd: joint velocities, rad/s.
        tau: joint torques, N m.
        wrench: wrist F/T reading, (6,): force (N) then torque (N m) that the
            environment applies on the tool, world-aligned, about tool0.
    """

    time: float
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    wrench: np.ndarray = field(default_factory=lambda: np.zeros(6))


@dataclass(frozen=True)
class WrenchRequest:
    """An external wrench on a link for a while (Gazebo's apply_body_wrench, about the link origin).

    Attributes:
        body_name: the link (``tool0`` or ``ur5::tool0``).
        force: (3,) N, in ``reference_frame`` axes.
        torque: (3,) N m, in ``reference_frame`` axes.
        duration: s of sim time (negative: until cleared).
        start_time: sim time of the start, s (0: now).
        reference_frame: "world" or a link name.
    """

    body_name: str
    force: np.ndarray
    torque: np.ndarray
    duration: float
    start_time: float = 0.0
    reference_frame: str = "world"


class TransportError(BaseControllersError, RuntimeError):
    """The robot cannot be reached or refused a request."""


class RobotTransport(ABC):
    """Controller-side view of the robot.

    A control tick is: ``wait_for_state()`` (blocks until the measurement of
    this tick), compute, ``send_command(...)``. In lockstep the robot advances
    exactly one step per command, so no tick is lost.
    """

    joint_names: list[str]

    @abstractmethod
    def wait_for_state(self, timeout: float) -> JointStateSample:
        """Block until a measurement newer than the last one returned; TransportError on timeout."""

    @abstractmethod
    def latest_state(self) -> JointStateSample | None:
        """The newest measurement received so far, without waiting."""

    @abstractmethod
    def send_command(self, q_des: np.ndarray, qd_des: np.ndarray, tau_ffwd: np.ndarray) -> None:
        """Joint position (rad), velocity (rad/s) set-points and feed-forward torques (N m)."""

    @abstractmethod
    def set_pids(self, *, kp: np.ndarray, kd: np.ndarray, ki: np.ndarray) -> bool:
        """Joint PD(I) gains of the torque-mode loop; False when the robot refuses them."""

    def apply_body_wrench(
        self,
        body_name: str,
        force: np.ndarray,
        torque: np.ndarray,
        duration: float,
        start_time: float = 0.0,
        reference_frame: str = "world",
    ) -> bool:
        """External wrench (N, N m) on a link for ``duration`` s of sim time; False when refused.

        The fields of a ``WrenchRequest``; the transport pushes it with ``push``.
        """
        request = WrenchRequest(
            body_name=body_name,
            force=np.asarray(force, dtype=float),
            torque=np.asarray(torque, dtype=float),
            duration=float(duration),
            start_time=float(start_time),
            reference_frame=reference_frame,
        )
        return self.push(request)

    def push(self, request: WrenchRequest) -> bool:
        """Apply ``request`` on the robot; False when refused. Each transport that can push overrides it."""
        raise NotImplementedError(f"{type(self).__name__} cannot apply a wrench")

    def is_shutdown(self) -> bool:
        """True once the controller should stop (Ctrl-C, master gone)."""
        return False

    def shutdown(self) -> None:  # noqa: B027  (optional hook: most transports hold nothing to release)
        """Release the connection (idempotent)."""
