"""The ``/pybullet/apply_body_wrench`` service body shared by the simulator node and the UR driver emulation."""
from __future__ import annotations

import threading

import rospy

from ros_impedance_controller.simulator_core import PyBulletSimulator
from ros_impedance_controller.srv import ApplyBodyWrench, ApplyBodyWrenchResponse


def apply_body_wrench(sim: PyBulletSimulator, lock: threading.Condition | threading.Lock,
                      request: ApplyBodyWrench._request_class) -> ApplyBodyWrenchResponse:
    """Schedule the request's wrench (force N, torque N m, in ``reference_frame``, at ``reference_point`` m)
    from ``start_time`` for ``duration`` (simulated s) on ``sim``, under ``lock``.

    A request the simulator refuses (unknown body or frame, non-finite value) is
    logged and answered with success false and the reason.
    """
    w, point = request.wrench, request.reference_point
    try:
        with lock:
            sim.apply_body_wrench(
                request.body_name,
                force=(w.force.x, w.force.y, w.force.z),
                torque=(w.torque.x, w.torque.y, w.torque.z),
                reference_frame=request.reference_frame,
                reference_point=(point.x, point.y, point.z),
                start_time=request.start_time.to_sec(),
                duration=request.duration.to_sec(),
            )
    except ValueError as exc:
        rospy.logerr(f"/pybullet/apply_body_wrench refused: {exc}")
        return ApplyBodyWrenchResponse(success=False, status_message=str(exc))
    return ApplyBodyWrenchResponse(success=True, status_message=f"wrench on {request.body_name} scheduled")
