#!/usr/bin/env python3
"""rostest node: a push through /pybullet/apply_body_wrench reads back on /ur5/wrench (either control type).

A force F = (12, -8, 20) N, along no axis, on tool0 at its origin (world
frame) while the arm holds q0 with the gravity feed-forward: once the arm
is at rest again, /ur5/wrench (the wrench the environment applies on the
tool, world axes, about the tool0 origin) must read F within 5 % with every
component's sign right, and no torque; before the push and after it ends
it reads zero. The simulator's control type is the launch file's.
"""

from __future__ import annotations

import numpy as np
import rospy
import rostest
from sim_client import Q0, SimulatorTestCase, push_request, reset_to

from ros_impedance_controller.srv import ApplyBodyWrench

FORCE = np.array([12.0, -8.0, 20.0])
#: Push length and the steps averaged at its end, 1 ms each.
PUSH_STEPS = 1500
AVERAGED = 200


def wrench_of(message) -> np.ndarray:
    f, t = message.wrench.force, message.wrench.torque
    return np.array([f.x, f.y, f.z, t.x, t.y, t.z])


class TestPushWrench(SimulatorTestCase):
    NODE = "sim_push_wrench_checker"

    def mean_wrench(self, first_ns: int, last_ns: int) -> np.ndarray:
        self.client.wait_wrench(last_ns)
        window = self.client.wrenches_between(first_ns, last_ns)
        self.assertGreater(len(window), 0)
        return np.mean([wrench_of(w) for w in window], axis=0)

    def test_push_reads_back_on_the_wrist_sensor(self) -> None:
        control_type = rospy.get_param("/ur5/ros_impedance_controller/control_type")
        reset_to(Q0)
        quiet = self.client.hold(self.model, Q0, 200)
        quiet_ns = quiet.header.stamp.to_nsec()
        np.testing.assert_allclose(self.mean_wrench(quiet_ns - 100_000_000, quiet_ns), np.zeros(6), atol=1e-6)
        request = push_request(FORCE, PUSH_STEPS * 1e-3)
        response = rospy.ServiceProxy("/pybullet/apply_body_wrench", ApplyBodyWrench)(request)
        self.assertTrue(response.success, response.status_message)
        pushed = self.client.hold(self.model, Q0, PUSH_STEPS)
        last_ns = pushed.header.stamp.to_nsec()
        reading = self.mean_wrench(last_ns - (AVERAGED - 1) * 1_000_000, last_ns)
        force = reading[:3]
        rospy.loginfo(f"{control_type}: applied {FORCE.tolist()} N, read {np.round(reading, 4).tolist()}")
        np.testing.assert_array_equal(np.sign(force), np.sign(FORCE), err_msg=f"{control_type}: signs of {force}")
        self.assertLess(np.linalg.norm(force - FORCE), 0.05 * np.linalg.norm(FORCE), f"{control_type}: read {force}")
        np.testing.assert_array_less(np.abs(force - FORCE), 0.05 * np.abs(FORCE), err_msg=f"{control_type}: {force}")
        self.assertLess(np.linalg.norm(reading[3:]), 0.05, f"{control_type}: a force at the tool0 origin has no torque")
        released = self.client.hold(self.model, Q0, 600)
        released_ns = released.header.stamp.to_nsec()
        after = self.mean_wrench(released_ns - 100_000_000, released_ns)
        self.assertLess(
            np.linalg.norm(after[:3]), 0.05 * np.linalg.norm(FORCE), f"{control_type}: after the push {after}"
        )


if __name__ == "__main__":
    rostest.rosrun("l8_tests", "sim_push_wrench", TestPushWrench)
