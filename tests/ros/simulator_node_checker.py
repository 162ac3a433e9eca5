#!/usr/bin/env python3
"""rostest node: the simulator node's ROS interface (ros_impedance_controller/README.md) in lockstep, headless.

Drives ``/command`` one message per received joint state and checks the
topics and services against the contract and against Pinocchio: the
gravity feed-forward of the model holds the arm, a scheduled push is felt
by the wrist sensor for exactly its duration, every command gives exactly
one 1 ms step. The client, the model and the set-up are the fault suites'
(``tests/fault/sim_client.py``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import rosnode
import rospy
import rostest
from rosgraph_msgs.msg import Clock, Log
from std_srvs.srv import Empty

from ros_impedance_controller.msg import pid
from ros_impedance_controller.srv import ApplyBodyWrench, SetModelConfiguration, set_pids

# rostest puts only this script's folder on sys.path; the simulator's test client is in the fault suites' folder.
sys.path.append(str(Path(__file__).resolve().parents[1] / "fault"))
from sim_client import (
    NAMES,
    Q0,
    WAIT,
    SimClient,
    SimulatorTestCase,
    command,
    push_request,
    q_of,
    reset_to,
)

DT_NS = 1_000_000


class ClockedSimClient(SimClient):
    """The simulator's client that also follows /clock.

    ``clock_ns`` is the latest time it read, ns (-1: none); ``clocks`` every
    time read, ns, in order of arrival.
    """

    def __init__(self) -> None:
        super().__init__()
        self.clock_ns = -1
        self.clocks: list[int] = []
        self._clock_sub = rospy.Subscriber("/clock", Clock, self._on_clock, queue_size=10000, tcp_nodelay=True)

    def _on_clock(self, message: Clock) -> None:
        self.clock_ns = message.clock.to_nsec()
        self.clocks.append(self.clock_ns)


class TestSimulatorNode(SimulatorTestCase):
    NODE = "simulator_node_checker"
    CLIENT = ClockedSimClient
    WITH_ROSOUT = True
    client: ClockedSimClient

    def test_node_name_is_locosims(self) -> None:
        self.assertIn("/ur5/ros_impedance_controller", rosnode.get_node_names())

    def test_lockstep_one_step_per_command_and_gravity_feedforward_holds(self) -> None:
        reset_to(Q0)
        client = self.client
        state = client.exchange(command(Q0, tau=self.model.gravity(Q0)))
        stamps = [state.header.stamp.to_nsec()]
        first_clock = len(client.clocks)
        start = time.monotonic()
        for _ in range(300):
            state = client.exchange(command(Q0, tau=self.model.gravity(q_of(state))))
            stamps.append(state.header.stamp.to_nsec())
        wall = time.monotonic() - start
        self.assertEqual(set(np.diff(stamps)), {DT_NS}, "each command must give exactly one 1 ms step")
        np.testing.assert_allclose(q_of(state), Q0, atol=1e-4)
        self.assertEqual(list(state.name), NAMES)
        self.assertEqual(len(state.effort), 6)
        deadline = time.monotonic() + WAIT
        while client.clock_ns < stamps[-1] and time.monotonic() < deadline:
            time.sleep(0.001)  # /clock of the last step: with the step, or once the simulator waits
        self.assertEqual(client.clock_ns, stamps[-1], "the newest step's time goes out once the simulator waits")
        clocks = client.clocks[first_clock:]
        self.assertEqual(clocks, sorted(set(clocks)), "/clock in order, no time twice")
        ours = [c for c in clocks if c >= stamps[0]]
        self.assertLessEqual(set(ours), set(stamps), "/clock carries the steps' times")
        # clock_max_rate 100 (simulator_node.test): a burst of 20, 100 a wall second, the first step's, the flush.
        self.assertLessEqual(
            len(ours), 20 + 100 * wall + 2, f"{len(ours)} /clock for {len(stamps)} steps in {wall:.2f} s"
        )

    def test_set_pids_acks_valid_gains_and_refuses_negative_ones(self) -> None:
        proxy = rospy.ServiceProxy("/set_pids", set_pids)
        valid = [
            pid(joint_name=n, p_value=p, i_value=0.0, d_value=d)
            for n, p, d in zip(NAMES, [300, 300, 300, 30, 30, 1], [20, 20, 20, 5, 5, 0.5])
        ]
        self.assertTrue(proxy(valid).ack)
        negative = [pid(joint_name="elbow_joint", p_value=-1.0, i_value=0.0, d_value=0.0)]
        self.assertFalse(proxy(negative).ack)
        unknown = [pid(joint_name="no_joint", p_value=1.0, i_value=0.0, d_value=0.0)]
        self.assertFalse(proxy(unknown).ack)

    def test_push_is_felt_by_the_wrist_sensor_for_its_duration(self) -> None:
        reset_to(Q0)
        client = self.client
        state = client.exchange(command(Q0, tau=self.model.gravity(Q0)))
        request = push_request((0.0, 0.0, 30.0), 0.05)
        push = rospy.ServiceProxy("/pybullet/apply_body_wrench", ApplyBodyWrench)
        response = push(request)
        self.assertTrue(response.success, response.status_message)
        first = state.header.stamp.to_nsec()
        for _ in range(120):
            state = client.exchange(command(Q0, tau=self.model.gravity(q_of(state))))
        last = state.header.stamp.to_nsec()
        client.wait_wrench(last)
        window = client.wrenches_between(first + 1, last)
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
        state = self.client.exchange(command(target, tau=self.model.gravity(target)))
        np.testing.assert_allclose(q_of(state), target, atol=1e-4)
        refused = proxy(["elbow"], [0.0])
        self.assertFalse(refused.success)
        self.assertIn("elbow", refused.status_message)
        reset_to(Q0)

    def test_pause_stops_time_and_unpause_resumes_it(self) -> None:
        client = self.client
        rospy.ServiceProxy("/pybullet/pause_physics", Empty)()
        time.sleep(0.3)  # wall time: simulated time stands still now
        paused_at = client.count()
        for _ in range(5):
            client.send(command(Q0, tau=self.model.gravity(Q0)))
            time.sleep(0.1)
        self.assertEqual(client.count(), paused_at, "no step while paused")
        rospy.ServiceProxy("/pybullet/unpause_physics", Empty)()
        client.wait_state(paused_at)

    def test_without_a_controller_the_simulator_steps_on_the_timeout(self) -> None:
        """Runs last (name order): the client, this step's controller, leaves /command at its end."""
        client = self.client
        start = client.count()
        client.send(command([0.0] * 5))  # malformed: refused, the last good command stays; it answers this step
        client.wait_state(start)
        timeout = rospy.get_param("/ur5/ros_impedance_controller/lockstep_timeout")
        time.sleep(4 * timeout)  # wall time: the client is connected, the simulator waits for its next command
        self.assertEqual(client.count(), start + 1, "no step while the controller is connected")
        self.rosout.wait_for(Log.INFO, "lockstep: waiting for the controller's command of step")
        client.leave()
        resumed = client.wait_state(start + 2)
        self.assertIn("/ur5/ros_impedance_controller", rosnode.get_node_names())
        previous = client.states[start + 1]
        self.assertEqual(resumed.header.stamp.to_nsec() - previous.header.stamp.to_nsec(), DT_NS)


if __name__ == "__main__":
    rostest.rosrun("l8_tests", "simulator_node", TestSimulatorNode)
