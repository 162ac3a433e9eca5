"""What the simulator emulates of ur_robot_driver (ROS 1, UR e-Series) with ``driver:=ur``; no rospy.

The ROS shell is ``ur_driver_interface.py``. This module holds the parts
that are plain logic, unit-tested without a master:

* :class:`UrDriverOptions`: the node's ``driver`` parameters (popped before
  the simulator's own parameters are checked);
* :class:`ControllerManager`: ros_control's controller manager as the UR
  driver configures it (stock controllers plus Locosim's
  ``joint_group_pos_controller``): list, load, unload, switch;
* :class:`WristSensor`: the wrench as the driver reports it, in
  ``tool0_controller`` axes, with a constant bias and noise (fixed seed)
  that ``zero_ftsensor`` removes;
* :func:`motor_currents`: the ``effort`` of the driver's joint states.
"""
from __future__ import annotations

import collections
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: Values of the node's ``driver`` parameter.
DRIVERS = ("impedance", "ur")
#: Controller type of the position group controller Locosim adds to the driver's controllers file.
JOINT_GROUP_POSITION = "position_controllers/JointGroupPositionController"
#: Name of that controller.
POSITION_CONTROLLER = "joint_group_pos_controller"
#: ros_control's strictness values (controller_manager_msgs/SwitchController).
BEST_EFFORT = 1
STRICT = 2
#: Nominal torque constant per joint at the joint output, N m/A: joint torque = k * current.
#: The effort of the driver's joint states is a current (RTDE actual_current), not a torque.
TORQUE_CONSTANTS = (13.0, 13.0, 9.0, 4.5, 4.5, 4.5)

#: Private parameters of the ur driver emulation -> meaning (units).
UR_PARAMETERS: dict[str, str] = {
    "driver": "'impedance' (Locosim's /command interface, default) or 'ur' (ur_robot_driver's interface)",
    "loop_hz": "ur: control loop rate, Hz (e-Series 500; joint states and wrench at this rate)",
    "ft_bias": "ur: constant bias of the wrist sensor, [fx, fy, fz, tx, ty, tz] in N and N m, tool0_controller axes",
    "ft_noise": "ur: standard deviation of the sensor noise, [force N, torque N m]",
    "ft_seed": "ur: seed of the sensor noise (runs are repeatable)",
    "protective_stop_force": "ur: tool force (N) beyond which the robot goes into protective stop (UR default 150)",
    "payload_after_zero": "ur: the payload_mass is mounted at the first zero_ftsensor call (the tool is zeroed empty)",
}


class DriverParameterError(ValueError):
    """A ``driver`` parameter the node refuses (the message names it)."""


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise DriverParameterError(f"parameter {name} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise DriverParameterError(f"parameter {name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise DriverParameterError(f"parameter {name} must be finite, got {value!r}")
    return number


def _numbers(name: str, value: Any, size: int) -> tuple[float, ...]:
    if isinstance(value, str):
        import yaml

        value = yaml.safe_load(value)
    if not isinstance(value, (list, tuple)) or len(value) != size:
        raise DriverParameterError(f"parameter {name} must be a list of {size} numbers, got {value!r}")
    return tuple(_number(name, v) for v in value)


def _flag(name: str, value: Any) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.strip().lower() in ("true", "false"):
        return value.strip().lower() == "true"
    raise DriverParameterError(f"parameter {name} must be true or false, got {value!r}")


@dataclass(frozen=True)
class UrDriverOptions:
    """The ur driver emulation's settings (``driver:=ur``); defaults as documented in ``UR_PARAMETERS``."""

    driver: str = "impedance"
    loop_hz: float = 500.0
    ft_bias: tuple[float, ...] = (4.0, -3.0, 6.0, 0.2, -0.1, 0.15)
    ft_noise: tuple[float, float] = (0.2, 0.005)
    ft_seed: int = 0
    protective_stop_force: float = 150.0
    payload_after_zero: bool = True

    @property
    def period(self) -> float:
        """Control period, s."""
        return 1.0 / self.loop_hz

    @property
    def enabled(self) -> bool:
        """True with ``driver:=ur``."""
        return self.driver == "ur"


def pop_driver_options(params: Mapping[str, Any]) -> tuple[UrDriverOptions, dict[str, Any]]:
    """Split the ``driver`` parameters off the node's private parameters: (options, the rest)."""
    rest = dict(params)
    given = {name: rest.pop(name) for name in list(rest) if name in UR_PARAMETERS}
    driver = str(given.get("driver", "impedance")).strip()
    if driver not in DRIVERS:
        raise DriverParameterError(f"parameter driver must be one of {list(DRIVERS)}, got {driver!r}")
    if driver != "ur":
        extra = sorted(set(given) - {"driver"})
        if extra:
            raise DriverParameterError(f"parameter(s) {extra} apply only with driver:=ur")
        return UrDriverOptions(driver=driver), rest
    loop_hz = _number("loop_hz", given.get("loop_hz", 500.0))
    if not 1.0 <= loop_hz <= 1000.0:
        raise DriverParameterError(f"parameter loop_hz must be in [1, 1000] Hz, got {loop_hz}")
    noise = _numbers("ft_noise", given.get("ft_noise", [0.2, 0.005]), 2)
    if min(noise) < 0.0:
        raise DriverParameterError(f"parameter ft_noise must be >= 0, got {list(noise)}")
    seed = _number("ft_seed", given.get("ft_seed", 0))
    stop_force = _number("protective_stop_force", given.get("protective_stop_force", 150.0))
    if stop_force <= 0.0:
        raise DriverParameterError(f"parameter protective_stop_force must be > 0 N, got {stop_force}")
    options = UrDriverOptions(
        driver=driver,
        loop_hz=loop_hz,
        ft_bias=_numbers("ft_bias", given.get("ft_bias", list(UrDriverOptions.ft_bias)), 6),
        ft_noise=(noise[0], noise[1]),
        ft_seed=int(seed),
        protective_stop_force=stop_force,
        payload_after_zero=_flag("payload_after_zero", given.get("payload_after_zero", True)),
    )
    return options, rest


def physics_substeps(period: float, physics_dt: float = 0.001) -> int:
    """Physics sub-steps per control period so that each is at most ``physics_dt`` s (1 ms: stable)."""
    return max(1, int(math.ceil(period / physics_dt - 1e-9)))


def motor_currents(tau: Sequence[float]) -> list[float]:
    """Current-like joint efforts (A) from joint torques (N m): tau / k per joint (``TORQUE_CONSTANTS``)."""
    return [t / k for t, k in zip(tau, TORQUE_CONSTANTS)]


# ---------------------------------------------------------------------- controller manager


@dataclass
class Controller:
    """One controller of the manager: name, type, the joints it claims through which interface."""

    name: str
    type: str
    hardware_interface: str
    claims_joints: bool
    state: str = "initialized"


@dataclass
class ControllerManager:
    """ros_control's controller manager with the UR driver's controllers (Noetic semantics).

    Loaded at start, as the driver's launch file does: running
    ``joint_state_controller``, ``scaled_pos_joint_traj_controller``,
    ``speed_scaling_state_controller``, ``force_torque_sensor_controller``;
    loaded and stopped: ``pos_joint_traj_controller``,
    ``joint_group_vel_controller``. Configured (on the parameter server)
    but not loaded: ``joint_group_pos_controller``, Locosim's addition.
    A switch that would leave two running controllers claiming the same
    joint fails (strict) and changes nothing.
    """

    joint_names: tuple[str, ...]
    loaded: dict[str, Controller] = field(default_factory=dict)
    configured: dict[str, tuple[str, str, bool]] = field(default_factory=dict)

    @classmethod
    def ur_default(cls, joint_names: Sequence[str]) -> "ControllerManager":
        """The manager as ur_robot_driver's ur5e_bringup starts it, plus Locosim's position group controller."""
        configured = {
            "joint_state_controller": ("joint_state_controller/JointStateController",
                                       "hardware_interface::JointStateInterface", False),
            "scaled_pos_joint_traj_controller": ("position_controllers/ScaledJointTrajectoryController",
                                                 "scaled_controllers::ScaledPositionJointInterface", True),
            "speed_scaling_state_controller": ("scaled_controllers/SpeedScalingStateController",
                                               "scaled_controllers::SpeedScalingInterface", False),
            "force_torque_sensor_controller": ("force_torque_sensor_controller/ForceTorqueSensorController",
                                               "hardware_interface::ForceTorqueSensorInterface", False),
            "pos_joint_traj_controller": ("position_controllers/JointTrajectoryController",
                                          "hardware_interface::PositionJointInterface", True),
            "joint_group_vel_controller": ("velocity_controllers/JointGroupVelocityController",
                                           "hardware_interface::VelocityJointInterface", True),
            POSITION_CONTROLLER: (JOINT_GROUP_POSITION, "hardware_interface::PositionJointInterface", True),
        }
        manager = cls(tuple(joint_names), configured=configured)
        for name in ("joint_state_controller", "scaled_pos_joint_traj_controller", "speed_scaling_state_controller",
                     "force_torque_sensor_controller", "pos_joint_traj_controller", "joint_group_vel_controller"):
            manager.load(name)
        for name in ("joint_state_controller", "scaled_pos_joint_traj_controller", "speed_scaling_state_controller",
                     "force_torque_sensor_controller"):
            manager.loaded[name].state = "running"
        return manager

    def load(self, name: str) -> bool:
        """Load a configured controller (state 'initialized'); False if unknown or already loaded."""
        if name in self.loaded or name not in self.configured:
            return False
        kind, interface, claims = self.configured[name]
        self.loaded[name] = Controller(name, kind, interface, claims)
        return True

    def unload(self, name: str) -> bool:
        """Unload a loaded, not running controller."""
        controller = self.loaded.get(name)
        if controller is None or controller.state == "running":
            return False
        del self.loaded[name]
        return True

    def running(self, name: str) -> bool:
        """True when ``name`` is loaded and running."""
        controller = self.loaded.get(name)
        return controller is not None and controller.state == "running"

    def switch(self, start: Sequence[str], stop: Sequence[str], strictness: int) -> tuple[bool, list[str]]:
        """Stop then start controllers; (ok, names started). Nothing changes when it fails."""
        if strictness not in (BEST_EFFORT, STRICT):
            strictness = BEST_EFFORT  # ros_control: 0 means best effort
        unknown = [n for n in (*start, *stop) if n not in self.loaded]
        if unknown and strictness == STRICT:
            return False, []
        stop = [n for n in stop if n in self.loaded]
        start = [n for n in start if n in self.loaded]
        states = {n: c.state for n, c in self.loaded.items()}
        for name in stop:
            if states[name] == "running":
                states[name] = "stopped"
        started = [n for n in start if states[n] != "running"]
        for name in start:
            states[name] = "running"
        claimed = [n for n, s in states.items() if s == "running" and self.loaded[n].claims_joints]
        if len(claimed) > 1:
            return False, []
        for name, state in states.items():
            self.loaded[name].state = state
        return True, started

    def resources(self, name: str) -> list[str]:
        """Joints the controller claims (none for state controllers)."""
        return list(self.joint_names) if self.loaded[name].claims_joints else []


# ---------------------------------------------------------------------- wrist sensor


class WristSensor:
    """The wrench the driver publishes: environment wrench in tool0_controller axes + bias + noise - zero offset.

    ``read`` takes the simulator's wrench (force N, torque N m, world axes,
    about the tool0 origin: what the environment applies on the tool) and
    the world rotation of tool0; the constant ``bias`` is in the sensor's
    axes, as a real sensor's drift is. ``zero`` makes the mean raw reading
    of the last ``window`` readings the offset (``zero_ftsensor``, at rest).
    """

    def __init__(self, bias: Sequence[float], noise: Sequence[float], seed: int, window: int = 50) -> None:
        self._bias = np.asarray(bias, dtype=float)
        self._sigma = np.array([noise[0]] * 3 + [noise[1]] * 3, dtype=float)
        self._rng = np.random.default_rng(seed)
        self._offset = np.zeros(6)
        self._raw = self._bias.copy()
        self._recent: collections.deque[np.ndarray] = collections.deque(maxlen=window)

    def read(self, wrench_world: np.ndarray, R_world_tool: np.ndarray) -> np.ndarray:
        """The published wrench (6,), tool0_controller axes."""
        local = np.concatenate([R_world_tool.T @ wrench_world[:3], R_world_tool.T @ wrench_world[3:]])
        self._raw = local + self._bias + self._sigma * self._rng.standard_normal(6)
        self._recent.append(self._raw)
        return self._raw - self._offset

    def zero(self) -> None:
        """``zero_ftsensor``: from now on the recent mean raw reading reads zero."""
        self._offset = np.mean(self._recent, axis=0) if self._recent else self._raw.copy()

    @property
    def offset(self) -> np.ndarray:
        """The offset subtracted since the last zeroing (6,)."""
        return self._offset.copy()


def tool_force_exceeds(wrench_world: np.ndarray, threshold: float) -> bool:
    """True when the force the environment applies on the tool exceeds ``threshold`` N (protective stop)."""
    f = wrench_world[:3]
    return float(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]) > threshold * threshold


def driver_sim_config(config: Any, options: UrDriverOptions) -> Any:
    """The simulator core's ``SimConfig`` for the driver: one step per control period, 1 ms physics, position servo."""
    from dataclasses import replace

    from .sim_config import ControlType

    return replace(config, dt=options.period, substeps=physics_substeps(options.period),
                   control_type=ControlType.POSITION)
