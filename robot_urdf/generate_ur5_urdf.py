#!/usr/bin/env python3
"""Generate ``robot_urdf/ur5.urdf``: the example-robot-data UR5 mounted as in Locosim's lab 8.

The source is ``ur_description/urdf/ur5_robot.urdf`` of the installed
``example-robot-data`` package. The output differs from it as follows
(see the lab ERRATA):

* ``base_link`` is a new, massless root link, aligned with the world. The
  simulator places it at the spawn point (0.5, 0.35, 1.75) m.
* The original base link is renamed ``base_link_inertia`` and hangs below
  ``base_link`` through the fixed joint ``base_link-base_link_inertia``,
  rotated by pi about x: the arm is mounted upside-down.
* The control-point frames ``upper_arm_link_middle``, ``forearm_link_middle``
  and ``forearm_link_end`` are added as massless fixed links.
* ``tool0`` hangs from ``wrist_3_link`` through the fixed joint
  ``wrist_3_link-tool0_fixed_joint``: the wrist force/torque sensor sits
  there. ``payload_link`` (massless, fixed to ``tool0`` at its origin) is
  where the simulator attaches a payload mass.
* Every revolute joint carries ``<dynamics damping="0.0" friction="0.0"/>``.
* Gazebo, transmission, ``world``, ``base`` and ``ee_link`` elements are dropped.

Mesh URIs become ``package://example_robot_data/...``, the ROS package name
in example-robot-data's package.xml (its own URDF writes the folder name,
``example-robot-data``, which rospack cannot find). ``make setup`` links the
installed package as ``.venv/ros_share/example_robot_data`` and
``setup.bash`` puts that folder on ``ROS_PACKAGE_PATH``, so Pinocchio, the
simulator and rviz all resolve the meshes of the installed package. The output is deterministic: run it twice, get the same
bytes.

Usage: ``python robot_urdf/generate_ur5_urdf.py [--output PATH] [--check]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import example_robot_data

SOURCE_RELATIVE = "ur_description/urdf/ur5_robot.urdf"
DEFAULT_OUTPUT = Path(__file__).resolve().parent / "ur5.urdf"

#: Control-point frames: name -> (parent link, xyz offset in the parent frame, m).
#: Upper arm: shoulder (0, 0, 0) to elbow (0, -0.1197, 0.425); forearm: elbow
#: (0, 0, 0) to wrist_1 (0, 0, 0.39225). The tubes run along the parent's z axis.
CONTROL_POINTS: dict[str, tuple[str, tuple[float, float, float]]] = {
    "upper_arm_link_middle": ("upper_arm_link", (0.0, 0.0, 0.2125)),
    "forearm_link_middle": ("forearm_link", (0.0, 0.0, 0.196125)),
    "forearm_link_end": ("forearm_link", (0.0, 0.0, 0.39225)),
}

DROPPED_TAGS = ("gazebo", "transmission")
DROPPED_LINKS = ("world", "base", "ee_link")
MOUNT_JOINT = "base_link-base_link_inertia"
SENSOR_JOINT = "wrist_3_link-tool0_fixed_joint"
PAYLOAD_JOINT = "tool0-payload_fixed_joint"
SOURCE_PACKAGE_URI = "package://example-robot-data/"
PACKAGE_URI = "package://example_robot_data/"


def source_urdf_path() -> Path:
    """Path of example-robot-data's UR5 URDF in the installed package."""
    return Path(example_robot_data.getModelPath(SOURCE_RELATIVE)) / SOURCE_RELATIVE


def _massless_link(name: str) -> ET.Element:
    """A link with an explicit zero inertial (PyBullet would give it 1 kg otherwise)."""
    link = ET.Element("link", {"name": name})
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "mass", {"value": "0"})
    ET.SubElement(inertial, "origin", {"rpy": "0 0 0", "xyz": "0 0 0"})
    ET.SubElement(
        inertial,
        "inertia",
        dict.fromkeys(("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), "0"),
    )
    return link


def _fixed_joint(name: str, parent: str, child: str, xyz: str, rpy: str) -> ET.Element:
    joint = ET.Element("joint", {"name": name, "type": "fixed"})
    ET.SubElement(joint, "parent", {"link": parent})
    ET.SubElement(joint, "child", {"link": child})
    ET.SubElement(joint, "origin", {"rpy": rpy, "xyz": xyz})
    return joint


def _fmt(values: tuple[float, ...]) -> str:
    return " ".join(repr(float(v)) for v in values)


def build_mounted_urdf(source: ET.Element) -> ET.Element:
    """Return the mounted UR5 tree built from example-robot-data's ``robot`` element."""
    robot = ET.Element("robot", {"name": "ur5"})
    robot.text = "\n"
    robot.append(_massless_link("base_link"))
    robot.append(_fixed_joint(MOUNT_JOINT, "base_link", "base_link_inertia", "0 0 0", _fmt((math.pi, 0.0, 0.0))))
    for element in source:
        if not isinstance(element.tag, str) or element.tag in DROPPED_TAGS:
            continue
        name = element.get("name", "")
        if element.tag == "link" and name in DROPPED_LINKS:
            continue
        if element.tag == "joint":
            parent = element.find("parent").get("link")
            child = element.find("child").get("link")
            if parent in DROPPED_LINKS or child in DROPPED_LINKS:
                continue
        if element.tag == "link" and name == "base_link":
            element.set("name", "base_link_inertia")
        if element.tag == "joint":
            parent_el = element.find("parent")
            if parent_el.get("link") == "base_link":
                parent_el.set("link", "base_link_inertia")
            if element.get("type") == "revolute":
                for old in element.findall("dynamics"):
                    element.remove(old)
                ET.SubElement(element, "dynamics", {"damping": "0.0", "friction": "0.0"})
        for mesh in element.iter("mesh"):
            mesh.set("filename", mesh.get("filename").replace(SOURCE_PACKAGE_URI, PACKAGE_URI))
        robot.append(element)
    for frame, (parent, xyz) in CONTROL_POINTS.items():
        robot.append(_massless_link(frame))
        robot.append(_fixed_joint(f"{parent}-{frame}_fixed_joint", parent, frame, _fmt(xyz), "0 0 0"))
    robot.append(_massless_link("payload_link"))
    robot.append(_fixed_joint(PAYLOAD_JOINT, "tool0", "payload_link", "0 0 0", "0 0 0"))
    return robot


def render(source_path: Path) -> str:
    """The generated URDF as text."""
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=False))
    source = ET.parse(source_path, parser=parser).getroot()
    robot = build_mounted_urdf(source)
    ET.indent(robot, space="  ")
    header = (
        '<?xml version="1.0" encoding="utf-8"?>\n'
        "<!-- Generated by robot_urdf/generate_ur5_urdf.py from example-robot-data's\n"
        "     ur_description/urdf/ur5_robot.urdf. Do not edit: edit the generator. -->\n"
    )
    return header + ET.tostring(robot, encoding="unicode") + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT)
    parser.add_argument("--check", action="store_true", help="exit 1 if the output file is not up to date")
    args = parser.parse_args(argv)
    text = render(source_urdf_path())
    if args.check:
        current = args.output.read_text() if args.output.exists() else ""
        return 0 if current == text else 1
    args.output.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
