"""The mounted UR5 as a Pinocchio model (no rospy).

The URDF is ``robot_urdf/ur5.urdf`` of this repository. Its mesh URIs are
``package://example_robot_data/...``: they resolve against the installed
example-robot-data package, found from Python, so no ROS environment is
needed to build the model.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

import example_robot_data
import pinocchio as pin

from base_controllers.errors import BaseControllersError

#: Control-point frames of the obstacle-avoidance planner (lab text, section 3).
CONTROL_POINT_FRAMES: tuple[str, ...] = (
    "tool0",
    "upper_arm_link_middle",
    "forearm_link",
    "forearm_link_middle",
    "forearm_link_end",
)


class RobotModelError(BaseControllersError, RuntimeError):
    """The robot description cannot be found or loaded."""


def repository_root() -> Path:
    """Root of this repository (``L8_ROOT`` when set, else found from this file)."""
    env = os.environ.get("L8_ROOT")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3]


def urdf_path(robot_name: str = "ur5") -> Path:
    """Path of the robot's URDF, ``robot_urdf/<robot_name>.urdf``."""
    path = repository_root() / "robot_urdf" / f"{robot_name}.urdf"
    if not path.is_file():
        raise RobotModelError(f"robot description not found: robot_urdf/{robot_name}.urdf")
    return path


def example_robot_data_share() -> Path:
    """Folder of the installed example-robot-data package (the one holding ``robots/``)."""
    robots = Path(example_robot_data.getModelPath("ur_description/urdf/ur5_robot.urdf"))
    return robots.parent.resolve()


def resolve_package_uris(urdf_text: str) -> str:
    """URDF text with ``package://example_robot_data/`` replaced by the installed package's path."""
    return urdf_text.replace("package://example_robot_data/", f"{example_robot_data_share()}/")


@lru_cache(maxsize=None)
def _load(robot_name: str) -> tuple[pin.Model, pin.GeometryModel]:
    text = resolve_package_uris(urdf_path(robot_name).read_text())
    model = pin.buildModelFromXML(text)
    visual = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL)
    return model, visual


def getRobotModel(robot_name: str = "ur5") -> pin.RobotWrapper:
    """A fresh ``RobotWrapper`` (own data) of the mounted robot; base frame = ``base_link``.

    Locosim's name. The model is parsed once per process and copied, so each
    caller owns its ``pin.Data``.
    """
    model, visual = _load(robot_name)
    return pin.RobotWrapper(model.copy(), visual_model=visual.copy())
