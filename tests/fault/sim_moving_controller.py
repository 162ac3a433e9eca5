#!/usr/bin/env python3
"""A minimal lockstep controller for the fault suites, run as its own process (to be killed).

``sim_moving_controller.py NODE_NAME AMPLITUDE FREQUENCY``: from the first
measured state q_start, it holds q_start for ``HOLD`` s of simulated time,
then the shoulder pan and lift joints follow q_start + A (1 - cos(2 pi f t))
(rad, t in s since the hold, so the swing starts at rest), with the
matching velocity and the gravity feed-forward g(q) of Pinocchio's model;
the other joints hold. One command
per received joint state, stamped with that state's stamp.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import rospy
from sensor_msgs.msg import JointState
from sim_client import RobotModel, command, q_of

#: Simulated time the start is held before the swing, s.
HOLD = 1.0
#: Joints that move: shoulder pan and shoulder lift.
MOVING = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 0.0])


class MovingController:
    """Answers each joint state with the next reference of the swing."""

    def __init__(self, amplitude: float, frequency: float) -> None:
        self._amplitude = amplitude
        self._omega = 2.0 * math.pi * frequency
        self._model = RobotModel()
        self._start: tuple[float, np.ndarray] | None = None
        self._pub = rospy.Publisher("/command", JointState, queue_size=1, tcp_nodelay=True)
        rospy.Subscriber("/ur5/joint_states", JointState, self._on_state, queue_size=1, tcp_nodelay=True)

    def _on_state(self, state: JointState) -> None:
        q = q_of(state)
        now = state.header.stamp.to_sec()
        if self._start is None:
            self._start = (now, q)
        t = max(0.0, now - self._start[0] - HOLD)
        q_des = self._start[1] + self._amplitude * (1.0 - math.cos(self._omega * t)) * MOVING
        qd_des = self._amplitude * self._omega * math.sin(self._omega * t) * MOVING
        message = command(q_des, qd_des, self._model.gravity(q))
        message.header.stamp = state.header.stamp  # the state this command answers
        self._pub.publish(message)


def main() -> int:
    name, amplitude, frequency = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
    rospy.init_node(name)
    MovingController(amplitude, frequency)
    rospy.spin()
    return 0


if __name__ == "__main__":
    sys.exit(main())
