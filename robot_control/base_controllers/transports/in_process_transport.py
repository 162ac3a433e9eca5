"""Transport that drives the PyBullet simulator core directly, without ROS."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from base_controllers.transports.robot_transport import JointStateSample, RobotTransport, TransportError, WrenchRequest
from base_controllers.utils.robot_model import urdf_path
from ros_impedance_controller.sim_config import ControlType, SimConfig


def simulator_config(robot_name: str, params: Mapping[str, Any], control_type: str, **sim_options: Any) -> SimConfig:
    """The simulator core's ``SimConfig`` for the robot ``robot_name`` with the parameters ``params``.

    ``params`` holds ``params.robot_params`` keys (``joint_names``, ``spawn_x/y/z``
    in m, ``dt`` in s, the gains ``kp``, ``kd``, ``ki``); ``control_type`` is
    "torque" or "position"; ``sim_options`` are further ``SimConfig`` fields
    (``world``, ``payload_mass``, ...). Raises ValueError naming a bad value.
    """
    return SimConfig(
        urdf_path=urdf_path(robot_name),
        joint_names=tuple(params["joint_names"]),
        spawn=(float(params["spawn_x"]), float(params["spawn_y"]), float(params["spawn_z"])),
        dt=float(params["dt"]),
        control_type=ControlType(control_type),
        kp=np.asarray(params["kp"], dtype=float),
        kd=np.asarray(params["kd"], dtype=float),
        ki=np.asarray(params["ki"], dtype=float),
        **sim_options,
    )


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

    @classmethod
    def for_robot(
        cls, robot_name: str, params: Mapping[str, Any], control_type: str, **sim_options: Any
    ) -> InProcessTransport:
        """A transport to a new PyBullet simulator core built from the robot parameters (``simulator_config``)."""
        from ros_impedance_controller.simulator_core import PyBulletSimulator

        return cls(PyBulletSimulator(simulator_config(robot_name, params, control_type, **sim_options)))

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

    def set_pids(self, *, kp: np.ndarray, kd: np.ndarray, ki: np.ndarray) -> bool:
        try:
            self.simulator.set_pids(self.joint_names, kp=kp, kd=kd, ki=ki)
        except ValueError:
            return False
        return True

    def push(self, request: WrenchRequest) -> bool:
        try:
            self.simulator.apply_body_wrench(
                request.body_name,
                request.force,
                request.torque,
                reference_frame=request.reference_frame,
                start_time=request.start_time if request.start_time > 0.0 else None,
                duration=request.duration,
            )
        except ValueError:
            return False
        return True

    def shutdown(self) -> None:
        close = getattr(self.simulator, "close", None)
        if close is not None:
            close()
