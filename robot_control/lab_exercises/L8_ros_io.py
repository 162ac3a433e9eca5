"""ROS side of the lab node: its topics (world frame) and the end of its launch.

Topics: tool pose, its reference, contact force, payload, markers, published
every ``publish_decimation`` ticks (10 = 100 Hz at 1 kHz), markers at 10 Hz:
the 1 kHz loop pays for serialisation only when someone listens, and it
never waits for a subscriber (``LoopTopic``). The
exercise's class gives the reference shown and its own markers
(``reference_position``, ``markers``).
"""

from __future__ import annotations

import math
import os
import signal
import time
import xmlrpc.client
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
import rospy
from geometry_msgs.msg import Point, Pose, Quaternion, WrenchStamped
from std_msgs.msg import Float64
from visualization_msgs.msg import MarkerArray

from base_controllers.utils import rviz_markers as rm
from ros_impedance_controller.direct_topic import publish_function

if TYPE_CHECKING:
    from lab_exercises.L8_admittance import LabAdmittanceController

MARKER_PERIOD_TICKS = 100
GREEN = (0.1, 0.8, 0.1, 0.8)
RED = (0.9, 0.1, 0.1, 0.9)
BLUE = (0.1, 0.3, 0.9, 0.7)
GREY = (0.2, 0.2, 0.2, 0.6)
ORANGE = (1.0, 0.5, 0.0, 0.9)


def _pose(position: np.ndarray, rotation: np.ndarray) -> Pose:
    q = pin.Quaternion(rotation)
    return Pose(position=Point(*map(float, position)), orientation=Quaternion(q.x, q.y, q.z, q.w))


class LoopTopic:
    """A topic published from the control loop, which never waits for a subscriber.

    Each message goes to the subscribers' sockets from the loop's thread
    (``DirectTopic``): one non-blocking send per subscriber, no thread
    switch, and a subscriber that does not read (a paused ``rostopic echo``)
    loses messages, as a full rospy queue drops them. Where rospy lacks what
    that needs, rospy's queued publish (its thread writes).
    """

    def __init__(self, name: str, message_class: type) -> None:
        self.publisher = rospy.Publisher(name, message_class, queue_size=10)
        self.publish = publish_function(self.publisher)

    def subscribed(self) -> bool:
        """Whether any subscriber is connected (a message nobody receives is not built)."""
        return self.publisher.get_num_connections() > 0


class LabPublishers:
    """Publishers of the lab node; ``publish(tick)`` is called once per control tick."""

    def __init__(self, lab: LabAdmittanceController) -> None:
        self.lab = lab
        robot = lab.robot_name
        self.decimation = int(lab.lab["publish_decimation"])
        self.ee_pose = LoopTopic(f"/{robot}/ee_pose", Pose)
        self.ee_pose_des = LoopTopic(f"/{robot}/ee_pose_des", Pose)
        self.contact_force = LoopTopic(f"/{robot}/contact_force", WrenchStamped)
        self.payload = LoopTopic(f"/{robot}/payload_estimate", Float64)
        self.markers = rospy.Publisher("/vis", MarkerArray, queue_size=1, latch=True)

    def publish(self, tick: int) -> None:
        """Every ``decimation`` ticks: each topic's message, built only when the topic has a subscriber
        (rospy drops an unlatched message nobody receives); the latched markers at their own period,
        also only while someone listens (an rviz that connects gets the current ones within a period)."""
        if tick % self.decimation:
            return
        lab = self.lab
        if self.ee_pose.subscribed():
            self.ee_pose.publish(_pose(lab.world(lab.x_ee), lab.w_R_e))
        if self.ee_pose_des.subscribed():
            reference = lab.family.reference_position()
            self.ee_pose_des.publish(_pose(lab.world(reference), getattr(lab, "R_target", lab.w_R_e)))
        if self.contact_force.subscribed():
            self.contact_force.publish(self._wrench(lab.time, lab.contact_force))
        if not math.isnan(lab.payload_estimate) and self.payload.subscribed():
            self.payload.publish(Float64(lab.payload_estimate))
        if tick % MARKER_PERIOD_TICKS == 0 and self.markers.get_num_connections() > 0:
            self.markers.publish(rm.marker_array(self._markers()))

    @staticmethod
    def _wrench(time_s: float, force: np.ndarray) -> WrenchStamped:
        """``force`` (N, world) at ``time_s`` (s), a new message each time: where rospy lacks what
        ``LoopTopic`` needs, a queued publisher serialises it later, from its own thread."""
        msg = WrenchStamped()
        msg.header.frame_id = "world"
        msg.header.stamp = rospy.Time.from_sec(time_s)
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = map(float, force)
        return msg

    def _markers(self) -> list:
        lab = self.lab
        tool = lab.world(lab.x_ee)
        markers = [
            rm.sphere("target", 0, lab.world(lab.p_nominal), 0.04, GREEN),
            rm.sphere("reference", 0, lab.world(lab.p_reference), 0.03, BLUE),
            rm.arrow("contact_force", 0, tool, 0.01 * lab.contact_force, RED),
        ]
        markers.extend(lab.family.markers())
        return markers


#: Wall time the lab waits, after asking its roslaunch to end, for roslaunch to stop it, s.
END_LAUNCH_WAIT = 60.0


def _roslaunch_pids() -> set[int]:
    """Process ids of the roslaunch servers of this master (``/roslaunch/uris``, roslaunch's ``get_pid``)."""
    pids: set[int] = set()
    try:
        uris = rospy.get_param("/roslaunch/uris", {})
    except (KeyError, OSError, rospy.ROSException):
        return pids
    for uri in uris.values() if isinstance(uris, dict) else ():
        try:
            reply: Any = xmlrpc.client.ServerProxy(uri).get_pid()  # XML-RPC: [code, message, pid]
        except (OSError, xmlrpc.client.Error):
            continue
        code, _message, pid = reply
        if code == 1:
            pids.add(int(pid))
    return pids


def end_launch() -> bool:
    """End the roslaunch that started this node as Ctrl-C does; True when it was asked to.

    A ``required`` node that exits makes roslaunch print its red "REQUIRED
    process has died" banner. At a normal end the lab instead sends SIGINT
    to its own roslaunch (the parent process, checked against the roslaunch
    servers registered on the master: never a shell, nor another launch),
    which then stops every node of the launch, this one included, and exits
    0. The lab waits here until roslaunch has stopped it (rospy shut down).
    """
    parent = os.getppid()
    if parent not in _roslaunch_pids():
        return False
    os.kill(parent, signal.SIGINT)
    deadline = time.monotonic() + END_LAUNCH_WAIT
    while not rospy.is_shutdown() and time.monotonic() < deadline:
        time.sleep(0.05)
    return True
