#!/usr/bin/env python3
"""A lockstep simulator whose run starts only once a controller is connected (for transport tests).

The simulator node steps on its own (``lockstep_timeout``) until a controller
connects, so the state a controller starts from depends on when it started.
This node publishes nothing until the controller subscribes to the joint
states and the wrench and publishes ``/command``; then it steps the simulator
core once per command, in the command's callback, publishing the wrench and
the joint state of each step (genpy messages, as the simulator node does).
Same controller code, same commands: two runs can be compared bit for bit.

Usage: ``lockstep_start_sim.py RECORD.json`` (its own master from the
environment). Serves ``/pybullet/apply_body_wrench`` and, as no-ops (it
steps only on commands anyway), ``/pybullet/pause_physics`` and
``/pybullet/unpause_physics``, which the lab calls at its start and end. At shutdown it writes
every command received: ``[secs, nsecs, names, position, velocity, effort]``
(floats as JSON reprs: exact), and the pushes applied.
"""

from __future__ import annotations

import json
import sys
import threading

import numpy as np
import rospy
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from std_srvs.srv import Empty, EmptyResponse

from base_controllers.base_controller_fixed import BaseControllerFixed
from lab_exercises.L8_admittance import SIMULATOR_START
from ros_impedance_controller.direct_topic import synchronous_publisher
from ros_impedance_controller.srv import ApplyBodyWrench, ApplyBodyWrenchResponse

ROBOT = "ur5"


class LockstepStartSim:
    """The simulator core behind the lab's topics, one step per command, started by the controller."""

    def __init__(self, record: str) -> None:
        holder = BaseControllerFixed(
            ROBOT, {"control_type": "position"}, transport="in_process", sim_options={"q_init": SIMULATOR_START.copy()}
        )
        holder.startSimulator("tavolo", use_torque_control=False)
        self.sim = holder.transport.simulator
        self.record = record
        self.commands: list[list] = []
        self.pushes: list[list] = []
        self._lock = threading.Lock()
        self._wrench = WrenchStamped()
        self._wrench.header.frame_id = "world"
        self._joints = JointState(name=list(self.sim.joint_names))
        self._wrench_pub = synchronous_publisher(f"/{ROBOT}/wrench", WrenchStamped)
        self._state_pub = synchronous_publisher(f"/{ROBOT}/joint_states", JointState)
        self._command_sub = rospy.Subscriber(
            "/command", JointState, self._on_command, queue_size=None, tcp_nodelay=True
        )
        rospy.Service("/pybullet/apply_body_wrench", ApplyBodyWrench, self._on_apply_body_wrench)
        for name in ("/pybullet/pause_physics", "/pybullet/unpause_physics"):
            rospy.Service(name, Empty, lambda _request: EmptyResponse())

    def controller_connected(self) -> bool:
        return (
            self._state_pub.get_num_connections() > 0
            and self._wrench_pub.get_num_connections() > 0
            and self._command_sub.get_num_connections() > 0
        )

    def publish(self) -> None:
        """The wrench, then the joint state, of the current step (lock held)."""
        state = self.sim.get_state()
        stamp = rospy.Time(*divmod(round(state.time * 1e9), 1_000_000_000))
        self._wrench.header.stamp = stamp
        force, torque = self._wrench.wrench.force, self._wrench.wrench.torque
        force.x, force.y, force.z, torque.x, torque.y, torque.z = state.wrench.tolist()
        self._wrench_pub.publish(self._wrench)
        self._joints.header.stamp = stamp
        self._joints.position, self._joints.velocity, self._joints.effort = (
            state.q.tolist(),
            state.qd.tolist(),
            state.tau.tolist(),
        )
        self._state_pub.publish(self._joints)

    def _on_command(self, message: JointState) -> None:
        stamp = message.header.stamp
        self.commands.append(
            [
                stamp.secs,
                stamp.nsecs,
                list(message.name),
                list(message.position),
                list(message.velocity),
                list(message.effort),
            ]
        )
        with self._lock:
            self.sim.step(np.array(message.position), np.array(message.velocity), np.array(message.effort))
            self.publish()

    def _on_apply_body_wrench(self, request) -> ApplyBodyWrenchResponse:
        w = request.wrench
        force, torque = (w.force.x, w.force.y, w.force.z), (w.torque.x, w.torque.y, w.torque.z)
        with self._lock:
            self.sim.apply_body_wrench(
                request.body_name,
                force=force,
                torque=torque,
                reference_frame=request.reference_frame,
                start_time=request.start_time.to_sec(),
                duration=request.duration.to_sec(),
            )
            self.pushes.append([self.sim.get_state().time, list(force)])
        return ApplyBodyWrenchResponse(success=True, status_message="scheduled")

    def write(self) -> None:
        with open(self.record, "w") as out:
            json.dump({"commands": self.commands, "pushes": self.pushes}, out)


def main() -> int:
    rospy.init_node("ros_impedance_controller", anonymous=False, disable_rostime=True)
    node = LockstepStartSim(sys.argv[1])
    stop = threading.Event()
    rospy.on_shutdown(stop.set)
    while not node.controller_connected():
        if stop.wait(0.05):
            return 1
    with node._lock:
        node.publish()
    stop.wait()
    node.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
