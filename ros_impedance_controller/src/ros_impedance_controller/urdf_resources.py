"""Turns ``package://`` URIs of a URDF into file paths PyBullet can open (no rospy)."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import rospkg

from .errors import ImpedanceControllerError

_PACKAGE_URI = re.compile(r"package://([A-Za-z0-9_\-]+)/")


class UrdfResourceError(ImpedanceControllerError, RuntimeError):
    """A ``package://`` URI names a package that cannot be found."""


def ros_package_locator() -> Callable[[str], Path]:
    """A function mapping a ROS package name to its folder, found on ``ROS_PACKAGE_PATH``."""
    rospack = rospkg.RosPack()

    def locate(package: str) -> Path:
        try:
            return Path(rospack.get_path(package))
        except rospkg.ResourceNotFound:
            raise UrdfResourceError(
                f"URDF names package://{package}/ but ROS package {package!r} is not on ROS_PACKAGE_PATH "
                "(source setup.bash)"
            ) from None

    return locate


def resolve_package_uris(urdf_text: str, locate: Callable[[str], Path] | None = None) -> str:
    """``urdf_text`` with each ``package://NAME/`` replaced by NAME's folder (``locate``)."""
    locate = locate or ros_package_locator()
    found: dict[str, str] = {}

    def replace(match: re.Match[str]) -> str:
        package = match.group(1)
        if package not in found:
            found[package] = f"{locate(package)}/"
        return found[package]

    return _PACKAGE_URI.sub(replace, urdf_text)
