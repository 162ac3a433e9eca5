#!/usr/bin/env python3
"""rostest node: the simulator node's ROS interface (DESIGN.md) in lockstep, headless.

Drives ``/command`` one message per received joint state and checks the
topics and services against the contract and against Pinocchio: the
gravity feed-forward of the model holds the arm, a scheduled push is felt
by the wrist sensor for exactly its duration, every command gives exactly
one 1 ms step.
"""
from __future__ import annotations

import threading
import time
import unittest

import numpy as np
import pinocchio as pin
import rosnode
import rospy
import rostest
from geometry_msgs.msg import Point, Vector3, Wrench, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Empty

from base_controllers.utils.robot_model import getRobotModel
from ros_impedance_controller.msg import pid
from ros_impedance_controller.srv import (
    ApplyBodyWrench,
    ApplyBodyWrenchRequest,
    SetModelConfiguration,
    set_pids,
)

Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
NAMES = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
DT_NS = 1_000_000
#: Wall time allowed for one answer of the simulator, s (generous: shared machine).
WAIT = 20.0


class SimClient:
    """Records every joint state and wrench; sends commands."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self.states: list[JointState] = []
        self.wrenches: list[WrenchStamped] = []
        self.clock_ns = -1
        rospy.Subscriber("/ur5/joint_states", JointState, self._on_state, queue_size=10000, tcp_nodelay=True)
        rospy.Subscriber("/ur5/wrench", WrenchStamped, self._on_wrench, queue_size=10000, tcp_nodelay=True)
        rospy.Subscriber("/clock", Clock, self._on_clock, queue_size=10000, tcp_nodelay=True)
        self._pub = rospy.Publisher("/command", JointState, queue_size=1, tcp_nodelay=True)

    def _on_state(self, msg: JointState) -> None:
        with self._cond:
            self.states.append(msg)
            self._cond.notify_all()

    def _on_wrench(self, msg: WrenchStamped) -> None:
        with self._cond:
            self.wrenches.append(msg)
            self._cond.notify_all()

    def _on_clock(self, msg: Clock) -> None:
        self.clock_ns = msg.clock.to_nsec()

    def wait_connected(self) -> None:
        deadline = time.monotonic() + WAIT
        while self._pub.get_num_connections() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)

    def wait_wrench(self, stamp_ns: int, timeout: float = WAIT) -> None:
        """Wait until the wrench stamped ``stamp_ns`` has arrived (it travels on its own connection)."""
        with self._cond:
            done = self._cond.wait_for(
                lambda: any(w.header.stamp.to_nsec() >= stamp_ns for w in self.wrenches[-5:]), timeout
            )
        if not done:
            raise AssertionError(f"no wrench stamped {stamp_ns} ns within {timeout} s")

    def count(self) -> int:
        with self._cond:
            return len(self.states)

    def wait_state(self, after: int, timeout: float = WAIT) -> JointState:
        """The first state received after ``after`` states."""
        with self._cond:
            if not self._cond.wait_for(lambda: len(self.states) > after, timeout):
                raise AssertionError(f"no joint state after #{after} within {timeout} s")
            return self.states[after]

    def send(self, q_des, qd_des=None, tau=None, names=None) -> None:
        msg = JointState()
        msg.name = list(names or [])
        msg.position = list(map(float, q_des))
        msg.velocity = list(map(float, qd_des if qd_des is not None else np.zeros(len(q_des))))
        msg.effort = list(map(float, tau if tau is not None else np.zeros(len(q_des))))
        self._pub.publish(msg)

    def exchange(self, q_des, qd_des=None, tau=None) -> JointState:
        """Send a command answering the latest state; return the state it produced."""
        n = self.count()
        self.send(q_des, qd_des, tau)
        return self.wait_state(n)


def q_of(msg: JointState) -> np.ndarray:
    return np.array([msg.position[msg.name.index(n)] for n in NAMES])


class TestSimulatorNode(unittest.TestCase):
    client: SimClient
    robot: pin.RobotWrapper

    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("simulator_node_checker")
        cls.client = SimClient()
        cls.client.wait_connected()
        cls.client.wait_state(0)
        cls.robot = getRobotModel("ur5")
        for name in ("/set_pids", "/pybullet/apply_body_wrench", "/pybullet/set_model_configuration",
                     "/pybullet/pause_physics", "/pybullet/unpause_physics", "/pybullet/clear_body_wrenches"):
            rospy.wait_for_service(name, timeout=WAIT)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        return pin.computeGeneralizedGravity(self.robot.model, self.robot.data, q).copy()

    def reset_to_q0(self) -> None:
        response = rospy.ServiceProxy("/pybullet/set_model_configuration", SetModelConfiguration)(NAMES, Q0.tolist())
        self.assertTrue(response.success, response.status_message)

    def test_node_name_is_locosims(self) -> None:
        self.assertIn("/ur5/ros_impedance_controller", rosnode.get_node_names())

    def test_lockstep_one_step_per_command_and_gravity_feedforward_holds(self) -> None:
        self.reset_to_q0()
        client = self.client
        state = client.exchange(Q0, tau=self.gravity(Q0))
        stamps = [state.header.stamp.to_nsec()]
        for _ in range(300):
            state = client.exchange(Q0, tau=self.gravity(q_of(state)))
            stamps.append(state.header.stamp.to_nsec())
        self.assertEqual(set(np.diff(stamps)), {DT_NS}, "each command must give exactly one 1 ms step")
        np.testing.assert_allclose(q_of(state), Q0, atol=1e-4)
        self.assertEqual(list(state.name), NAMES)
        self.assertEqual(len(state.effort), 6)
        deadline = time.monotonic() + WAIT
        while client.clock_ns < stamps[-1] and time.monotonic() < deadline:
            time.sleep(0.001)  # /clock of a step follows its joint state
        self.assertGreaterEqual(client.clock_ns, stamps[-1])

    def test_set_pids_acks_valid_gains_and_refuses_negative_ones(self) -> None:
        proxy = rospy.ServiceProxy("/set_pids", set_pids)
        valid = [pid(joint_name=n, p_value=p, i_value=0.0, d_value=d)
                 for n, p, d in zip(NAMES, [300, 300, 300, 30, 30, 1], [20, 20, 20, 5, 5, 0.5])]
        self.assertTrue(proxy(valid).ack)
        negative = [pid(joint_name="elbow_joint", p_value=-1.0, i_value=0.0, d_value=0.0)]
        self.assertFalse(proxy(negative).ack)
        unknown = [pid(joint_name="no_joint", p_value=1.0, i_value=0.0, d_value=0.0)]
        self.assertFalse(proxy(unknown).ack)

    def test_push_is_felt_by_the_wrist_sensor_for_its_duration(self) -> None:
        self.reset_to_q0()
        client = self.client
        state = client.exchange(Q0, tau=self.gravity(Q0))
        request = ApplyBodyWrenchRequest(
            body_name="ur5::tool0",
            reference_frame="world",
            reference_point=Point(0.0, 0.0, 0.0),
            wrench=Wrench(force=Vector3(0.0, 0.0, 30.0), torque=Vector3(0.0, 0.0, 0.0)),
            start_time=rospy.Time(0),
            duration=rospy.Duration(0.05),
        )
        push = rospy.ServiceProxy("/pybullet/apply_body_wrench", ApplyBodyWrench)
        response = push(request)
        self.assertTrue(response.success, response.status_message)
        first = state.header.stamp.to_nsec()
        for _ in range(120):
            state = client.exchange(Q0, tau=self.gravity(q_of(state)))
        last = state.header.stamp.to_nsec()
        client.wait_wrench(last)
        with client._cond:
            window = [w for w in client.wrenches if first < w.header.stamp.to_nsec() <= last]
        self.assertEqual(len(window), 120)
        pushed = [w for w in window if abs(w.wrench.force.z - 30.0) < 1e-6]
        self.assertEqual(len(pushed), 50, "a 50 ms push lasts 50 steps of 1 ms")
        self.assertTrue(all(w.header.frame_id == "world" for w in window))
        quiet = [w for w in window if abs(w.wrench.force.z) < 1e-9]
        self.assertEqual(len(quiet), 70)
        request.body_name = "ur5::hand"
        refused = push(request)
        self.assertFalse(refused.success)
        self.assertIn("hand", refused.status_message)

    def test_set_model_configuration_moves_the_arm_and_refuses_unknown_joints(self) -> None:
        proxy = rospy.ServiceProxy("/pybullet/set_model_configuration", SetModelConfiguration)
        target = Q0 + np.array([0.2, -0.1, 0.1, 0.0, 0.3, -0.2])
        self.assertTrue(proxy(NAMES, target.tolist()).success)
        state = self.client.exchange(target, tau=self.gravity(target))
        np.testing.assert_allclose(q_of(state), target, atol=1e-4)
        refused = proxy(["elbow"], [0.0])
        self.assertFalse(refused.success)
        self.assertIn("elbow", refused.status_message)
        self.reset_to_q0()

    def test_pause_stops_time_and_unpause_resumes_it(self) -> None:
        client = self.client
        rospy.ServiceProxy("/pybullet/pause_physics", Empty)()
        time.sleep(0.3)  # wall time: simulated time stands still now
        paused_at = client.count()
        for _ in range(5):
            client.send(Q0, tau=self.gravity(Q0))
            time.sleep(0.1)
        self.assertEqual(client.count(), paused_at, "no step while paused")
        rospy.ServiceProxy("/pybullet/unpause_physics", Empty)()
        client.wait_state(paused_at)

    def test_without_commands_the_simulator_steps_on_the_timeout(self) -> None:
        client = self.client
        start = client.count()
        client.send([0.0] * 5)  # malformed: ignored, the last good command stays
        resumed = client.wait_state(start + 2)
        self.assertIn("/ur5/ros_impedance_controller", rosnode.get_node_names())
        previous = client.states[start + 1]
        self.assertEqual(resumed.header.stamp.to_nsec() - previous.header.stamp.to_nsec(), DT_NS)


if __name__ == "__main__":
    rostest.rosrun("l8_tests", "simulator_node", TestSimulatorNode)
