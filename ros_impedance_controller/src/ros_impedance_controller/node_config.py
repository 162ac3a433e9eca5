"""The simulator node's private parameters, checked and turned into a ``SimConfig`` (no rospy).

Every private parameter of ``/ur5/ros_impedance_controller`` is listed in
``PARAMETERS``; an unknown name or a malformed value is refused with a
message that names it. Launch arguments arrive as strings, numbers or
booleans, lists possibly as YAML text ("[0, -1.5, 1]"): all are accepted.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .clock_rate import DEFAULT_MAX_RATE, default_max_rate
from .errors import ParameterError
from .joint_controller import JointGains
from .parameter_parsing import as_bool, as_list, as_number, as_vector
from .sim_config import UR5_JOINT_NAMES, ControlType, SimConfig
from .world_description import WorldError, world_path

#: Folder of the gain files shipped with this package.
CONFIG_DIR: Path = Path(__file__).resolve().parents[2] / "config"

#: Private parameter -> what it is (units), for the refusal messages and the docs.
PARAMETERS: dict[str, str] = {
    "robot_name": "robot name: topics /<robot_name>/joint_states and /<robot_name>/wrench (default ur5)",
    "urdf_path": "robot URDF file (default: ur5.urdf of the robot_urdf package)",
    "joint_names": "joint order of commands and states (default: the UR5's six joints)",
    "control_type": "'torque' (PID + feed-forward) or 'position' (stiff position servo)",
    "world": "world name (tavolo, tavolo_obstacles, empty), a world .yaml file, or none",
    "gui": "open a PyBullet window (bool)",
    "lockstep": "wait for each step's command (bool, default true)",
    "lockstep_timeout": "with no controller connected to /command: how long a step waits before it reuses the last command, s of wall time",
    "command_timeout": "wall time without a valid command after which the arm is held where it is, s (default 0.1)",
    "max_rtf": "cap on the real-time factor, 0 = none (default 1 with a GUI, 0 without)",
    "clock_max_rate": "most /clock messages a second of wall time, 0 = one every step "
    "(default 1000 when paced, max_rtf > 0: every step up to real time; 100 unpaced)",
    "dt": "command period, s (default 0.001)",
    "substeps": "physics sub-steps per command period (default 1)",
    "payload_mass": "point mass at the tool, kg (default 0)",
    "spawn_x": "world x of base_link, m",
    "spawn_y": "world y of base_link, m",
    "spawn_z": "world z of base_link, m",
    "q_init": "initial joint positions, rad (default zeros)",
    "gains": "per joint {p, i, d} (default: config/joint_gains_<robot_name>.yaml)",
    "position_gain": "position servo: fraction of the position error removed per sub-step, (0, 1]",
    "velocity_gain": "position servo: fraction of the velocity error removed per sub-step, (0, 1]",
    "joint_damping": "viscous joint damping, N m s/rad (default: the URDF's)",
    "joint_friction": "Coulomb joint friction, N m (default: the URDF's)",
}


@dataclass(frozen=True)
class NodeOptions:
    """Node behaviour around the core: names, lockstep and pacing."""

    robot_name: str
    lockstep: bool
    lockstep_timeout: float
    max_rtf: float
    command_timeout: float = 0.1
    #: Most /clock messages a second of wall time (0: one every step).
    clock_max_rate: float = DEFAULT_MAX_RATE


def _as_bool(name: str, value: Any) -> bool:
    return as_bool(f"parameter {name}", value)


def _as_float(name: str, value: Any) -> float:
    return as_number(f"parameter {name}", value)


def _as_list(name: str, value: Any) -> list:
    return as_list(f"parameter {name}", value)


def _as_vector(name: str, value: Any, size: int) -> np.ndarray:
    return as_vector(f"parameter {name}", value, size)


def load_gain_file(path: Path) -> dict:
    """The ``gains`` mapping of a gain file (``config/joint_gains_ur5.yaml``)."""
    if not path.is_file():
        raise ParameterError(f"gain file not found: {path}")
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict) or not isinstance(data.get("gains"), dict):
        raise ParameterError(f"gain file {path.name}: expected a 'gains' mapping")
    return data["gains"]


def parse_gains(gains: Any, joint_names: tuple[str, ...]) -> JointGains:
    """The gains in ``joint_names`` order from ``{joint: {p, i, d}}``; every joint must be there."""
    if not isinstance(gains, Mapping):
        raise ParameterError(f"parameter gains must map joint names to {{p, i, d}}, got {gains!r}")
    unknown = sorted(set(gains) - set(joint_names))
    missing = [j for j in joint_names if j not in gains]
    if unknown or missing:
        raise ParameterError(f"parameter gains: unknown joints {unknown}, missing joints {missing}")
    kp, ki, kd = (np.zeros(len(joint_names)) for _ in range(3))
    for index, joint in enumerate(joint_names):
        entry = gains[joint]
        if not isinstance(entry, Mapping) or set(entry) - {"p", "i", "d"}:
            raise ParameterError(f"parameter gains/{joint} must be {{p, i, d}}, got {entry!r}")
        for vector, key in ((kp, "p"), (ki, "i"), (kd, "d")):
            value = _as_float(f"gains/{joint}/{key}", entry.get(key, 0.0))
            if value < 0.0:
                raise ParameterError(f"parameter gains/{joint}/{key} must be non-negative, got {value}")
            vector[index] = value
    return JointGains(kp=kp, kd=kd, ki=ki)


def parse_parameters(params: Mapping[str, Any], default_urdf: Path | None) -> tuple[SimConfig, NodeOptions]:
    """Check the node's private parameters; return the core's configuration and the node's options.

    ``default_urdf`` is used when ``urdf_path`` is not given. Raises
    ParameterError naming the first bad parameter.
    """
    unknown = sorted(set(params) - set(PARAMETERS))
    if unknown:
        raise ParameterError(f"unknown parameter(s) {unknown}; known: {sorted(PARAMETERS)}")
    robot_name = str(params.get("robot_name", "ur5"))
    if not robot_name or not robot_name.replace("_", "").isalnum():
        raise ParameterError(f"parameter robot_name must be a ROS name, got {robot_name!r}")
    joint_names = tuple(str(j) for j in _as_list("joint_names", params.get("joint_names", list(UR5_JOINT_NAMES))))
    n = len(joint_names)
    urdf = params.get("urdf_path", default_urdf)
    if urdf is None or not Path(str(urdf)).is_file():
        raise ParameterError(f"parameter urdf_path: no URDF file at {urdf!r}")
    try:
        control_type = ControlType.parse(str(params.get("control_type", "torque")))
    except ValueError as exc:
        raise ParameterError(f"parameter {exc}") from None
    gui = _as_bool("gui", params.get("gui", False))
    if "gains" in params:
        gains = params["gains"]
    else:
        gains = load_gain_file(CONFIG_DIR / f"joint_gains_{robot_name}.yaml")
    joint_gains = parse_gains(gains, joint_names)
    substeps_value = _as_float("substeps", params.get("substeps", 1))
    if substeps_value != int(substeps_value) or substeps_value < 1:
        raise ParameterError(f"parameter substeps must be a positive integer, got {params.get('substeps')!r}")
    world = str(params.get("world", "tavolo")).strip()
    if world not in ("", "none"):
        try:
            world_path(world)
        except WorldError as exc:
            raise ParameterError(f"parameter world: {exc}") from None
    optional: dict[str, Any] = {}
    for name in ("joint_damping", "joint_friction"):
        if name in params:
            optional[name] = _as_vector(name, params[name], n)
    try:
        config = SimConfig(
            urdf_path=Path(str(urdf)),
            joint_names=joint_names,
            spawn=(
                _as_float("spawn_x", params.get("spawn_x", 0.5)),
                _as_float("spawn_y", params.get("spawn_y", 0.35)),
                _as_float("spawn_z", params.get("spawn_z", 1.75)),
            ),
            dt=_as_float("dt", params.get("dt", 0.001)),
            substeps=int(substeps_value),
            control_type=control_type,
            kp=joint_gains.kp,
            kd=joint_gains.kd,
            ki=joint_gains.ki,
            q_init=_as_vector("q_init", params["q_init"], n) if "q_init" in params else np.zeros(n),
            world=None if world in ("", "none") else world,
            gui=gui,
            payload_mass=_as_float("payload_mass", params.get("payload_mass", 0.0)),
            position_gain=_as_float("position_gain", params.get("position_gain", 0.1)),
            velocity_gain=_as_float("velocity_gain", params.get("velocity_gain", 1.0)),
            **optional,
        )
    except ValueError as exc:
        raise ParameterError(f"parameter {exc}") from None
    timeout = _as_float("lockstep_timeout", params.get("lockstep_timeout", 0.25))
    if timeout <= 0.0:
        raise ParameterError(f"parameter lockstep_timeout must be positive (s), got {timeout}")
    command_timeout = _as_float("command_timeout", params.get("command_timeout", 0.1))
    if command_timeout <= 0.0:
        raise ParameterError(f"parameter command_timeout must be positive (s), got {command_timeout}")
    max_rtf = _as_float("max_rtf", params.get("max_rtf", 1.0 if gui else 0.0))
    if max_rtf < 0.0:
        raise ParameterError(f"parameter max_rtf must be >= 0 (0 = no cap), got {max_rtf}")
    clock_max_rate = _as_float("clock_max_rate", params.get("clock_max_rate", default_max_rate(max_rtf)))
    if clock_max_rate < 0.0:
        raise ParameterError(
            f"parameter clock_max_rate must be >= 0 (messages/s of wall time, 0 = every step), got {clock_max_rate}"
        )
    options = NodeOptions(
        robot_name=robot_name,
        lockstep=_as_bool("lockstep", params.get("lockstep", True)),
        lockstep_timeout=timeout,
        max_rtf=max_rtf,
        command_timeout=command_timeout,
        clock_max_rate=clock_max_rate,
    )
    return config, options
