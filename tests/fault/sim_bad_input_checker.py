#!/usr/bin/env python3
"""rostest node: bad input over ROS never moves the arm (simulator in lockstep, torque mode).

- every kind of malformed /command (NaN, inf, wrong length, unknown or
  repeated joint name), answered to each state for 2 s of wall time: the arm
  stays within 1e-3 rad of where the last valid command holds it, the node
  keeps publishing and answering services, and it says why at error level
  on /rosout; a command with reordered names is mapped by name;
- malformed service requests (apply_body_wrench, set_model_configuration,
  set_payload_mass) are refused with a message and change nothing;
- refused /set_pids requests (negative, NaN, unknown joint) leave the gains
  as they were: the arm's response to the same push is the same before and
  after, to 1e-6 rad (while a valid change of gains does change it);
- the payload set at run time over ROS is what the wrist sensor weighs.
"""

from __future__ import annotations

import math
import time

import numpy as np
import rospy
import rostest
from rosgraph_msgs.msg import Log
from sim_client import NAMES, Q0, SIMULATOR, SimulatorTestCase, command, push_request, q_of, reset_to
from std_msgs.msg import Float64
from std_srvs.srv import Empty, Trigger

from ros_impedance_controller.msg import pid
from ros_impedance_controller.srv import ApplyBodyWrench, SetModelConfiguration, set_pids

NAN, INF = math.nan, math.inf
#: The valid parts of every bad command ask for a big move: any of it taken would show.
FAR = Q0 + 0.3
#: Each malformed /command: (label, message factory, what /rosout must say).
BAD_COMMANDS = [
    ("NaN in position", lambda g: command([FAR[0], NAN, *FAR[2:]], tau=g), ("non-finite value in position",)),
    (
        "-inf in velocity",
        lambda g: command(FAR, qd_des=[0, 0, -INF, 0, 0, 0], tau=g),
        ("non-finite value in velocity",),
    ),
    ("inf in effort", lambda g: command(FAR, tau=[*g[:4], INF, g[5]]), ("non-finite value in effort",)),
    (
        "5 positions",
        lambda g: command(FAR[:5], qd_des=np.zeros(5), tau=g[:5]),
        ("wrong length in position", "5 values"),
    ),
    ("6 names, 5 efforts", lambda g: command(FAR, np.zeros(6), g[:5], NAMES), ("wrong length in effort", "5 values")),
    (
        "unknown joint",
        lambda g: command(FAR, tau=g, names=[*NAMES[:2], "elbow", *NAMES[3:]]),
        ("unknown joint", "'elbow'"),
    ),
    (
        "repeated joint",
        lambda g: command(FAR, tau=g, names=[*NAMES[:5], NAMES[0]]),
        ("repeated joint", "shoulder_pan_joint"),
    ),
]
#: Wall time each malformed command is sent for, s.
BAD_FOR = 2.0
#: Force of the pushes, N (on tool0, world axes, for 0.1 s).
PUSH = (12.0, -8.0, 20.0)


class TestBadInput(SimulatorTestCase):
    NODE = "sim_bad_input_checker"
    WITH_ROSOUT = True

    @classmethod
    def setUpClass(cls) -> None:
        super().setUpClass()
        cls.push = rospy.ServiceProxy("/pybullet/apply_body_wrench", ApplyBodyWrench)
        cls.configure = rospy.ServiceProxy("/pybullet/set_model_configuration", SetModelConfiguration)
        cls.set_pids = rospy.ServiceProxy("/set_pids", set_pids)
        cls.clear = rospy.ServiceProxy("/pybullet/clear_body_wrenches", Empty)
        cls.reload_payload = rospy.ServiceProxy("/pybullet/set_payload_mass", Trigger)

    def settle_at_q0(self) -> np.ndarray:
        reset_to(Q0)
        state = self.client.hold(self.model, Q0, 50)
        np.testing.assert_allclose(q_of(state), Q0, atol=1e-5)
        return q_of(state)

    def test_malformed_commands_leave_the_arm_still_and_are_reported(self) -> None:
        g = self.model.gravity(Q0)
        for label, factory, says in BAD_COMMANDS:
            with self.subTest(label):
                start_q = self.settle_at_q0()
                first = self.client.count()
                bad = factory(g)
                self.client.answer_with(lambda _state, bad=bad: bad)
                self.client.send(bad)
                time.sleep(BAD_FOR)
                self.client.answer_with(None)
                states = self.client.states_since(first)
                self.assertGreater(len(states), 10, "the simulator must keep stepping and publishing")
                deviation = max(np.abs(q_of(s) - start_q).max() for s in states)
                self.assertLess(deviation, 1e-3, f"{label}: the arm moved by {deviation} rad")
                self.clear()  # the node still answers services
                self.rosout.wait_for(Log.ERROR, "/command refused", *says)

    def test_reordered_names_are_mapped_by_name(self) -> None:
        self.settle_at_q0()
        target = Q0 + np.array([0.04, -0.03, 0.02, 0.05, -0.06, 0.03])
        order = [4, 0, 5, 2, 1, 3]
        names = [NAMES[i] for i in order]
        state = None
        for _ in range(2500):
            q = q_of(state) if state is not None else Q0
            g = self.model.gravity(q)
            state = self.client.exchange(command(target[order], tau=g[order], names=names))
        np.testing.assert_allclose(q_of(state), target, atol=1e-3)

    def test_malformed_service_requests_are_refused_and_change_nothing(self) -> None:
        self.settle_at_q0()
        refusals = [
            (self.push(push_request((0.0, NAN, 1.0))), "force"),
            (self.push(push_request((INF, 0.0, 1.0))), "force"),
            (self.push(push_request(PUSH, body="ur5::hand")), "hand"),
            (self.push(push_request(PUSH, frame="nowhere")), "nowhere"),
            (self.configure(["elbow"], [0.0]), "elbow"),
            (self.configure(NAMES[:2], [0.0]), "2 joint names but 1 positions"),
            (self.configure(["elbow_joint"], [NAN]), "finite"),
        ]
        for response, fragment in refusals:
            self.assertFalse(response.success, fragment)
            self.assertIn(fragment, response.status_message)
        for bad_mass in (-1.0, "heavy"):
            rospy.set_param(f"{SIMULATOR}/payload_mass", bad_mass)
            response = self.reload_payload()
            self.assertFalse(response.success, f"payload {bad_mass!r}")
            self.assertIn("payload mass", response.message)
        rospy.set_param(f"{SIMULATOR}/payload_mass", 0.0)
        mass_pub = rospy.Publisher("/ur5/set_payload_mass", Float64, queue_size=10, latch=True)
        mass_pub.publish(Float64(NAN))
        self.rosout.wait_for(Log.ERROR, "/ur5/set_payload_mass refused")
        state = self.client.hold(self.model, Q0, 300)
        np.testing.assert_allclose(q_of(state), Q0, atol=1e-5, err_msg="no push, no move, no new payload")
        stamp = state.header.stamp.to_nsec()
        self.client.wait_wrench(stamp)
        wrench = self.client.wrenches_between(stamp, stamp)[-1].wrench
        self.assertLess(abs(wrench.force.z), 1e-6, "no payload was attached")
        mass_pub.unregister()

    def push_response(self) -> np.ndarray:
        """Joint positions over 300 steps after a 0.1 s push, holding Q0 with a fixed command."""
        self.settle_at_q0()
        fixed = command(Q0, tau=self.model.gravity(Q0))
        self.client.exchange(fixed)
        self.assertTrue(self.push(push_request(PUSH)).success)
        return np.array([q_of(self.client.exchange(fixed)) for _ in range(300)])

    def test_refused_set_pids_leave_the_gains_and_the_response_unchanged(self) -> None:
        before = self.push_response()
        deflection = np.abs(before - Q0).max()
        self.assertGreater(deflection, 1e-3, "the push must move the arm, or the comparison proves nothing")
        bad_requests = [
            [pid(joint_name="elbow_joint", p_value=-300.0, i_value=0.0, d_value=20.0)],
            [pid(joint_name="wrist_1_joint", p_value=30.0, i_value=0.0, d_value=NAN)],
            [pid(joint_name="shoulder_lift_joint", p_value=300.0, i_value=-1.0, d_value=20.0)],
            [pid(joint_name="no_such_joint", p_value=1.0, i_value=0.0, d_value=1.0)],
            [
                pid(joint_name="shoulder_pan_joint", p_value=10.0, i_value=0.0, d_value=1.0),
                pid(joint_name="elbow", p_value=10.0, i_value=0.0, d_value=1.0),
            ],
        ]
        for request in bad_requests:
            self.assertFalse(self.set_pids(request).ack, request)
        after = self.push_response()
        np.testing.assert_allclose(after, before, atol=1e-6, err_msg="refused gains must not change the response")
        softer = [
            pid(joint_name=n, p_value=p / 2, i_value=0.0, d_value=d)
            for n, p, d in zip(NAMES, [300, 300, 300, 30, 30, 1], [20, 20, 20, 5, 5, 0.5])
        ]
        self.assertTrue(self.set_pids(softer).ack)
        changed = self.push_response()
        self.assertGreater(np.abs(changed - before).max(), 1e-4, "a valid change of gains must show")
        locosim = [
            pid(joint_name=n, p_value=float(p), i_value=0.0, d_value=float(d))
            for n, p, d in zip(NAMES, [300, 300, 300, 30, 30, 1], [20, 20, 20, 5, 5, 0.5])
        ]
        self.assertTrue(self.set_pids(locosim).ack)

    def test_payload_set_at_run_time_is_weighed_by_the_wrist_sensor(self) -> None:
        for mass, how in ((1.5, "topic"), (0.8, "service"), (0.0, "service")):
            with self.subTest(f"{mass} kg by {how}"):
                if how == "topic":
                    publisher = rospy.Publisher("/ur5/set_payload_mass", Float64, queue_size=10, latch=True)
                    publisher.publish(Float64(mass))
                    self.rosout.wait_for(Log.INFO, f"payload mass {mass} kg")
                    publisher.unregister()
                else:
                    rospy.set_param(f"{SIMULATOR}/payload_mass", mass)
                    self.assertTrue(self.reload_payload().success)
                state = self.client.hold(self.model, Q0, 400, payload=mass)
                stamp = state.header.stamp.to_nsec()
                self.client.wait_wrench(stamp)
                force = self.client.wrenches_between(stamp, stamp)[-1].wrench.force
                np.testing.assert_allclose([force.x, force.y, force.z], [0.0, 0.0, -mass * 9.81], atol=2e-3)
                self.assertEqual(rospy.get_param(f"{SIMULATOR}/payload_mass"), mass)


if __name__ == "__main__":
    rostest.rosrun("l8_tests", "sim_bad_input", TestBadInput)
