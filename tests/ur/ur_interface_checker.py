#!/usr/bin/env python3
"""rostest node: the simulator with driver:=ur exposes ur_robot_driver's documented interface, and only it.

Checked from the outside against ``ur_documented_interface`` (names, types,
md5 sums written down from the driver's documentation, not imported from the
product): the master's topic types and publishers/subscribers, the services'
types and md5 sums; then the behaviour: 500 Hz joint-state stamps, the
controller switch (a conflict refused), position commands moving the arm,
the wrench in tool0_controller with its bias, zero_ftsensor, a push read back
in world axes, robot_program_running latched, and a protective stop.

Private parameters: ``ft_bias`` (the bias the suite gives the emulation).
"""

from __future__ import annotations

import sys
import threading
import time
import unittest
from pathlib import Path

import numpy as np
import rosgraph
import rosnode
import rospy
import rosservice
import rostest
import yaml
from controller_manager_msgs.srv import ListControllers, LoadController, SwitchController
from geometry_msgs.msg import Point, Vector3, Wrench, WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import Trigger

from base_controllers.utils.robot_model import getRobotModel
from ros_impedance_controller.srv import ApplyBodyWrench, ApplyBodyWrenchRequest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ur_documented_interface as ur

WAIT = 120.0


class Streamer:
    """Records joint states and wrenches; answers every joint state with the target (a controller that streams)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.states: list[tuple[float, list[str], np.ndarray, np.ndarray]] = []
        self.wrenches: list[tuple[float, str, np.ndarray]] = []
        self.target: np.ndarray | None = None
        self.pub = rospy.Publisher(ur.COMMAND_TOPIC, Float64MultiArray, queue_size=10)
        rospy.Subscriber("/ur5/joint_states", JointState, self._on_state, queue_size=2000)
        rospy.Subscriber("/ur5/wrench", WrenchStamped, self._on_wrench, queue_size=2000)

    def _on_state(self, msg: JointState) -> None:
        q = np.array([msg.position[list(msg.name).index(j)] for j in ur.JOINTS])
        effort = np.array([msg.effort[list(msg.name).index(j)] for j in ur.JOINTS])
        with self.lock:
            self.states.append((msg.header.stamp.to_sec(), list(msg.name), q, effort))
            target = self.target
        if target is not None:
            self.pub.publish(Float64MultiArray(data=target.tolist()))

    def _on_wrench(self, msg: WrenchStamped) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        with self.lock:
            self.wrenches.append(
                (msg.header.stamp.to_sec(), msg.header.frame_id, np.array([f.x, f.y, f.z, t.x, t.y, t.z]))
            )

    def wait_states(self, count: int) -> None:
        with self.lock:
            goal = len(self.states) + count
        deadline = time.monotonic() + WAIT
        while time.monotonic() < deadline:
            with self.lock:
                if len(self.states) >= goal:
                    return
            time.sleep(0.01)
        raise AssertionError(f"fewer than {count} joint states in {WAIT} s")

    def last_wrenches(self, count: int) -> np.ndarray:
        with self.lock:
            return np.array([w for _, _, w in self.wrenches[-count:]])

    def last_q(self) -> np.ndarray:
        with self.lock:
            return self.states[-1][2].copy()


class UrInterfaceCheck(unittest.TestCase):
    def test_interface(self) -> None:
        bias = np.array(yaml.safe_load(str(rospy.get_param("~ft_bias"))), dtype=float)
        master = rosgraph.Master("/ur_interface_checker")
        rec = Streamer()
        deadline = time.monotonic() + WAIT
        while time.monotonic() < deadline and not rec.states:
            time.sleep(0.05)
        rec.wait_states(50)
        rospy.wait_for_service("/ur5/controller_manager/switch_controller", WAIT)

        # Names and types, from the master.
        self.assertIn("/ur5/ur_hardware_interface", rosnode.get_node_names())
        types = dict(master.getTopicTypes())
        for topic, kind in ur.TOPICS.items():
            self.assertEqual(types.get(topic), kind, f"{topic}: type {types.get(topic)}, documented {kind}")
        for service, (kind, md5) in ur.SERVICES.items():
            self.assertEqual(rosservice.get_service_type(service), kind, service)
            headers = rosservice.get_service_headers(service, rosservice.get_service_uri(service))
            self.assertEqual(headers["md5sum"], md5, f"{service}: md5 {headers['md5sum']}, documented {md5}")
        _publishers, subscribers, _ = master.getSystemState()
        subscribed = {topic for topic, _ in subscribers}
        self.assertNotIn("/command", subscribed, "driver:=ur must not subscribe Locosim's /command")
        self.assertNotIn(ur.COMMAND_TOPIC, subscribed, "the command topic exists only once the controller is loaded")

        # 500 Hz in the stamps, the driver's joint order, the wrench's frame.
        with rec.lock:
            stamps = np.array([s[0] for s in rec.states[-40:]])
            names = rec.states[-1][1]
            frames = {w[1] for w in rec.wrenches}
        np.testing.assert_allclose(np.diff(stamps), 1.0 / ur.LOOP_HZ, atol=1e-6)
        self.assertEqual(sorted(names), sorted(ur.JOINTS))
        self.assertEqual(frames, {ur.WRENCH_FRAME})

        # Controllers as the driver starts them.
        listing = {
            c.name: c
            for c in rospy.ServiceProxy("/ur5/controller_manager/list_controllers", ListControllers)().controller
        }
        for name in ur.RUNNING:
            self.assertEqual(listing[name].state, "running", name)
        for name in ur.STOPPED:
            self.assertNotEqual(listing[name].state, "running", name)
        self.assertNotIn(ur.POSITION_CONTROLLER, listing)
        self.assertTrue(
            rospy.ServiceProxy("/ur5/controller_manager/load_controller", LoadController)(ur.POSITION_CONTROLLER).ok
        )
        listing = {
            c.name: c
            for c in rospy.ServiceProxy("/ur5/controller_manager/list_controllers", ListControllers)().controller
        }
        self.assertEqual(listing[ur.POSITION_CONTROLLER].type, ur.POSITION_CONTROLLER_TYPE)
        switch = rospy.ServiceProxy("/ur5/controller_manager/switch_controller", SwitchController)
        self.assertFalse(
            switch([ur.POSITION_CONTROLLER], [], 2, False, 0.0).ok,
            "two controllers claiming the same joints: a strict switch must fail",
        )
        self.assertTrue(switch([ur.POSITION_CONTROLLER], ["scaled_pos_joint_traj_controller"], 2, False, 0.0).ok)
        # The stream starts with a hold, as the lab's does: with the position controller running and this
        # publisher connected, the emulation (lockstep) takes no step before the first command.
        # The emulation subscribes the command topic when the switch starts the controller: a command
        # published before that connection is up is lost (the lab's transport waits for it the same way).
        deadline = time.monotonic() + WAIT
        while not rec.pub.get_num_connections():
            self.assertLess(time.monotonic(), deadline, f"the emulation did not subscribe the commands in {WAIT} s")
            time.sleep(0.01)
        hold = rec.last_q()
        with rec.lock:
            rec.target = hold
        rec.pub.publish(Float64MultiArray(data=hold.tolist()))

        # The wrench at rest reads the bias (sensor axes); zero_ftsensor removes it.
        rec.wait_states(100)
        at_rest = rec.last_wrenches(100).mean(axis=0)
        np.testing.assert_allclose(at_rest, bias, atol=0.1)
        self.assertGreater(rec.last_wrenches(100)[:, :3].std(axis=0).min(), 0.01, "the sensor should be noisy")
        self.assertTrue(rospy.ServiceProxy("/ur5/ur_hardware_interface/zero_ftsensor", Trigger)().success)
        rec.wait_states(100)
        np.testing.assert_allclose(rec.last_wrenches(100).mean(axis=0), np.zeros(6), atol=0.1)

        # Position commands move the arm (the checker streams one per joint state: lockstep).
        q_start = rec.last_q()
        target = q_start + np.array([0.05, -0.05, 0.05, 0.0, 0.0, 0.05])
        with rec.lock:
            rec.target = target
        rec.wait_states(1000)
        np.testing.assert_allclose(rec.last_q(), target, atol=1e-3)

        # A push on tool0 reads back, rotated into world axes with the tool orientation.
        robot = getRobotModel("ur5")
        tool = robot.model.getFrameId("tool0")
        push = rospy.ServiceProxy("/pybullet/apply_body_wrench", ApplyBodyWrench)
        request = ApplyBodyWrenchRequest(
            body_name="ur5::tool0",
            reference_frame="world",
            reference_point=Point(0, 0, 0),
            wrench=Wrench(force=Vector3(5.0, -10.0, 20.0), torque=Vector3(0, 0, 0)),
            duration=rospy.Duration(1.0),
        )
        self.assertTrue(push(request).success)
        rec.wait_states(400)
        R = robot.framePlacement(rec.last_q(), tool, update_kinematics=True).rotation
        world = R @ rec.last_wrenches(100)[:, :3].mean(axis=0)
        np.testing.assert_allclose(world, [5.0, -10.0, 20.0], atol=0.6)

        # robot_program_running: latched true; a protective stop turns it false and the arm stops.
        self.assertTrue(rospy.wait_for_message("/ur5/ur_hardware_interface/robot_program_running", Bool, 5.0).data)
        self.assertTrue(rospy.ServiceProxy("/pybullet/protective_stop", Trigger)().success)
        rec.wait_states(20)
        self.assertFalse(rospy.wait_for_message("/ur5/ur_hardware_interface/robot_program_running", Bool, 5.0).data)
        q_stopped = rec.last_q()
        with rec.lock:
            rec.target = q_stopped + 0.1
        time.sleep(1.0)
        rec.wait_states(200)
        np.testing.assert_allclose(rec.last_q(), q_stopped, atol=1e-4, err_msg="the arm moved after the stop")
        rospy.loginfo(
            f"ur interface: bias at rest {np.round(at_rest, 3).tolist()}, push read back "
            f"{np.round(world, 2).tolist()} N"
        )


if __name__ == "__main__":
    rospy.init_node("ur_interface_checker")
    rostest.rosrun("l8_tests", "ur_interface_checker", UrInterfaceCheck)
