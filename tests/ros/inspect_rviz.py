#!/usr/bin/env python3
"""rostest node: what L8_rviz.launch gives rviz, checked without a display.

- the world -> base_link transform is static, at the spawn, world-aligned;
- for several joint configurations published on /ur5/joint_states, the TF
  tree (robot_state_publisher's /tf and /tf_static, composed here) puts tool0
  where Pinocchio's forward kinematics does (world = base offset + base
  frame), within 1e-6 m and 1e-6 rad;
- robot_control/rviz/L8.rviz shows RobotModel, TF and the MarkerArray /vis in
  the fixed frame world, and every mesh URI of the URDF resolves.

The TF messages are decoded from their own definition (genpy.dynamic), so
the test needs neither tf2_ros nor tf2_msgs for Python.
"""

from __future__ import annotations

import re
import threading
import time
import unittest
from pathlib import Path

import genpy.dynamic
import numpy as np
import pinocchio as pin
import rospkg
import rospy
import rostest
import yaml
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

import base_controllers.params as conf
from base_controllers.utils.robot_model import getRobotModel, repository_root

TOLERANCE = 1e-6
TIMEOUT = 100.0


class TFCollector:
    """Latest transform of each child frame from /tf and /tf_static: child -> (parent, stamp s, SE3)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._classes: dict[str, type] = {}
        self.static: dict[str, tuple[str, float, pin.SE3]] = {}
        self.dynamic: dict[str, tuple[str, float, pin.SE3]] = {}
        rospy.Subscriber("/tf", rospy.AnyMsg, self._on_message, callback_args=False, queue_size=100)
        rospy.Subscriber("/tf_static", rospy.AnyMsg, self._on_message, callback_args=True, queue_size=100)

    def _decode(self, raw: rospy.AnyMsg):
        header = raw._connection_header
        type_name = header["type"]
        if type_name not in self._classes:
            generated = genpy.dynamic.generate_dynamic(type_name, header["message_definition"])
            self._classes[type_name] = generated[type_name]
        return self._classes[type_name]().deserialize(raw._buff)

    def _on_message(self, raw: rospy.AnyMsg, static: bool) -> None:
        message = self._decode(raw)
        with self._lock:
            table = self.static if static else self.dynamic
            for item in message.transforms:
                t, r = item.transform.translation, item.transform.rotation
                placement = pin.XYZQUATToSE3(np.array([t.x, t.y, t.z, r.x, r.y, r.z, r.w]))
                table[item.child_frame_id] = (item.header.frame_id, item.header.stamp.to_sec(), placement)

    def stamp(self, child: str) -> float:
        with self._lock:
            return self.dynamic.get(child, ("", -1.0, None))[1]

    def chain(self, target: str, fixed: str = "world") -> pin.SE3:
        """fixed -> target, composed from the latest transforms (KeyError when a link is missing)."""
        with self._lock:
            tables = {**self.static, **self.dynamic}
        placement = pin.SE3.Identity()
        frame = target
        for _ in range(64):
            if frame == fixed:
                return placement
            parent, _stamp, parent_T_frame = tables[frame]
            placement = parent_T_frame * placement
            frame = parent
        raise KeyError(f"no chain from {fixed} to {target}")


class RvizTFCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("inspect_rviz", anonymous=True)
        cls.tf = TFCollector()
        cls.robot = getRobotModel("ur5")
        cls.names = list(conf.robot_params["ur5"]["joint_names"])
        cls.publisher = rospy.Publisher("/ur5/joint_states", JointState, queue_size=10)

    def _wait(self, condition, what: str) -> None:
        deadline = time.monotonic() + TIMEOUT
        while not condition():
            self.assertLess(time.monotonic(), deadline, f"timed out waiting for {what}")
            time.sleep(0.02)

    def test_static_world_to_base_link_at_the_spawn(self) -> None:
        self._wait(lambda: "base_link" in self.tf.static, "the static world -> base_link transform on /tf_static")
        parent, _stamp, placement = self.tf.static["base_link"]
        self.assertEqual(parent, "world")
        np.testing.assert_allclose(placement.translation, conf.base_offset("ur5"), atol=1e-12)
        np.testing.assert_allclose(placement.rotation, np.eye(3), atol=1e-12)

    def test_tool0_from_tf_matches_pinocchio(self) -> None:
        rng = np.random.default_rng(8)
        configurations = [
            np.array(conf.robot_params["ur5"]["q_0"], dtype=float),
            np.zeros(6),
            *rng.uniform(-np.pi, np.pi, size=(3, 6)),
        ]
        frame_id = self.robot.model.getFrameId("tool0")
        self._wait(lambda: self.publisher.get_num_connections() > 0, "robot_state_publisher on /ur5/joint_states")
        self._wait(lambda: "base_link" in self.tf.static and "tool0" in self.tf.static, "the static transforms")
        for k, q in enumerate(configurations):
            stamp = rospy.Time.now() + rospy.Duration(1.0 + k)
            message = JointState(header=Header(stamp=stamp), name=self.names, position=list(q))
            deadline = time.monotonic() + TIMEOUT
            while self.tf.stamp("wrist_3_link") < stamp.to_sec() - 1e-9:
                self.assertLess(time.monotonic(), deadline, f"no /tf for configuration {k} within {TIMEOUT} s")
                self.publisher.publish(message)
                time.sleep(0.05)
            measured = self.tf.chain("tool0")
            expected = self.robot.framePlacement(q, frame_id, update_kinematics=True)
            position_error = np.linalg.norm(measured.translation - (conf.base_offset("ur5") + expected.translation))
            rotation_error = np.linalg.norm(pin.log3(expected.rotation.T @ measured.rotation))
            self.assertLess(position_error, TOLERANCE, f"tool0 position, q = {q.tolist()}")
            self.assertLess(rotation_error, TOLERANCE, f"tool0 orientation, q = {q.tolist()}")

    def test_rviz_config_shows_the_robot_tf_and_the_markers_in_world(self) -> None:
        config = yaml.safe_load((repository_root() / "robot_control" / "rviz" / "L8.rviz").read_text())
        manager = config["Visualization Manager"]
        self.assertEqual(manager["Global Options"]["Fixed Frame"], "world")
        displays = {display["Class"]: display for display in manager["Displays"]}
        self.assertEqual(displays["rviz/RobotModel"]["Robot Description"], "robot_description")
        self.assertTrue(displays["rviz/TF"]["Enabled"])
        self.assertEqual(displays["rviz/MarkerArray"]["Marker Topic"], "/vis")
        self.assertTrue(all(display["Enabled"] for display in displays.values()))

    def test_robot_description_meshes_resolve(self) -> None:
        description = rospy.get_param("/robot_description")
        uris = set(re.findall(r'filename="package://([^/"]+)/([^"]+)"', description))
        self.assertTrue(uris, "no package:// mesh in /robot_description")
        packages = rospkg.RosPack()
        for package, relative in uris:
            path = Path(packages.get_path(package)) / relative
            self.assertTrue(path.is_file(), f"package://{package}/{relative} does not resolve ({path})")


if __name__ == "__main__":
    rostest.rosrun("l8_tests", "inspect_rviz", RvizTFCheck)
