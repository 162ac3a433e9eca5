"""Transport that drives the PyBullet simulator core directly, without ROS."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from base_controllers.transports.robot_transport import JointStateSample, RobotTransport, TransportError

if TYPE_CHECKING:
    from ros_impedance_controller.sim_state import SimState
    from ros_impedance_controller.simulator_core import PyBulletSimulator


class InProcessTransport(RobotTransport):
    """Lockstep by construction: each ``send_command`` steps the simulator once.

    Args:
        simulator: a ``ros_impedance_controller.simulator_core.PyBulletSimulator``
            (or anything with the same ``step``/``get_state``/``set_pids``/
            ``apply_body_wrench`` methods).
    """

    def __init__(self, simulator: PyBulletSimulator) -> None:
        self.simulator = simulator
        self.joint_names = list(simulator.joint_names)
        self._state = self._sample(simulator.get_state())
        self._fresh = True

    @staticmethod
    def _sample(state: SimState) -> JointStateSample:
        """The simulator's state as a sample; its arrays are fresh each step, so they are not copied."""
        return JointStateSample(
            time=float(state.time),
            q=np.asarray(state.q, dtype=float),
            qd=np.asarray(state.qd, dtype=float),
            tau=np.asarray(state.tau, dtype=float),
            wrench=np.asarray(state.wrench, dtype=float),
        )

    def wait_for_state(self, timeout: float) -> JointStateSample:
        if not self._fresh:
            raise TransportError("no new state: send a command first (in-process lockstep)")
        self._fresh = False
        return self._state

    def latest_state(self) -> JointStateSample | None:
        return self._state

    def send_command(self, q_des: np.ndarray, qd_des: np.ndarray, tau_ffwd: np.ndarray) -> None:
        self._state = self._sample(self.simulator.step(q_des, qd_des, tau_ffwd))
        self._fresh = True

    def set_pids(self, kp: np.ndarray, kd: np.ndarray, ki: np.ndarray) -> bool:
        try:
            self.simulator.set_pids(self.joint_names, kp, ki, kd)
        except ValueError:
            return False
        return True

    def apply_body_wrench(
        self,
        body_name: str,
        force: np.ndarray,
        torque: np.ndarray,
        duration: float,
        start_time: float = 0.0,
        reference_frame: str = "world",
    ) -> bool:
        try:
            self.simulator.apply_body_wrench(
                body_name,
                np.asarray(force, dtype=float),
                np.asarray(torque, dtype=float),
                reference_frame=reference_frame,
                start_time=start_time if start_time > 0.0 else None,
                duration=duration,
            )
        except ValueError:
            return False
        return True

    def shutdown(self) -> None:
        close = getattr(self.simulator, "close", None)
        if close is not None:
            close()
