"""ROS pieces the ROS transports share (``RosTransport``, ``UrDriverTransport``): the push request, the release."""

from __future__ import annotations

import threading
from collections.abc import Iterable
from typing import Any

import rospy
from geometry_msgs.msg import Point, Vector3, Wrench

from base_controllers.transports.robot_transport import WrenchRequest


def apply_body_wrench_request(request: WrenchRequest) -> Any:
    """The ``ros_impedance_controller/ApplyBodyWrench`` request of ``request`` (about the link origin)."""
    from ros_impedance_controller.srv import ApplyBodyWrenchRequest

    return ApplyBodyWrenchRequest(
        body_name=request.body_name,
        reference_frame=request.reference_frame,
        reference_point=Point(0.0, 0.0, 0.0),
        wrench=Wrench(force=Vector3(*request.force.tolist()), torque=Vector3(*request.torque.tolist())),
        start_time=rospy.Time.from_sec(request.start_time),
        duration=rospy.Duration.from_sec(request.duration),
    )


class TopicsRelease:
    """The stop-then-release sequence of a ROS transport, idempotent.

    ``stop()`` marks the transport as stopping and wakes every thread waiting
    on ``cond``; ``release(handles)`` then unregisters the subscribers and
    publishers once.
    """

    def __init__(self, cond: threading.Condition) -> None:
        self._cond = cond
        self.stopping = False
        self._released = False

    def stop(self) -> None:
        """Mark stopping and wake the waiters."""
        with self._cond:
            self.stopping = True
            self._cond.notify_all()

    def release(self, handles: Iterable[Any]) -> None:
        """Unregister ``handles`` (rospy subscribers and publishers), the first time only."""
        if self._released:
            return
        self._released = True
        for handle in handles:
            handle.unregister()
