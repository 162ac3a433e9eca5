#!/usr/bin/env python3
"""``/ur5/ros_impedance_controller``: the PyBullet simulator behind Locosim's ROS interface.

Subscribes ``/command`` (sensor_msgs/JointState: position = q_des, velocity
= qd_des, effort = tau_ffwd; names optional). Publishes, once per step and
all stamped with the simulated time of that step: ``/clock``,
``/<robot>/wrench`` (geometry_msgs/WrenchStamped: the wrench the
environment applies on the tool, world axes, torque about the tool0 origin,
frame_id ``world``) and ``/<robot>/joint_states`` (measured q, qd and joint
torque), in that order. Services: ``/set_pids`` (Locosim's),
``/pybullet/apply_body_wrench``, ``/pybullet/clear_body_wrenches``,
``/pybullet/set_model_configuration``, ``/pybullet/pause_physics``,
``/pybullet/unpause_physics``.

Lockstep (``~lockstep``, default true): after publishing step k the node
waits for the command of step k, up to ``~lockstep_timeout`` s of wall
time, then steps with the last command it has. ``~max_rtf`` caps the pace.
Private parameters: ``ros_impedance_controller.node_config.PARAMETERS``.
"""
from __future__ import annotations

import sys
import threading
from pathlib import Path

import rospkg
import rospy
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Empty, EmptyResponse

from ros_impedance_controller.joint_command import JointCommand, merge_command
from ros_impedance_controller.lockstep import CommandMailbox
from ros_impedance_controller.node_config import NodeOptions, ParameterError, parse_parameters
from ros_impedance_controller.pacing import RealTimePacer
from ros_impedance_controller.sim_state import SimState
from ros_impedance_controller.simulator_core import PyBulletSimulator, SimulatorError
from ros_impedance_controller.srv import (
    ApplyBodyWrench,
    ApplyBodyWrenchResponse,
    SetModelConfiguration,
    SetModelConfigurationResponse,
    set_pids,
    set_pidsResponse,
)
from ros_impedance_controller.world_description import WorldError

#: Seconds between two warnings of the same kind.
_WARN_PERIOD = 5.0


def _stamp(time_s: float) -> rospy.Time:
    """ROS time of a simulated time in s, rounded to the nanosecond."""
    return rospy.Time(nsecs=int(round(time_s * 1e9)))


def _default_urdf() -> Path | None:
    """``ur5.urdf`` of the robot_urdf package, if ROS can find that package."""
    try:
        return Path(rospkg.RosPack().get_path("robot_urdf")) / "ur5.urdf"
    except rospkg.ResourceNotFound:
        return None


class SimulatorNode:
    """The ROS shell around ``PyBulletSimulator``: topics, services, lockstep and pacing."""

    def __init__(self, simulator: PyBulletSimulator, options: NodeOptions) -> None:
        self._sim = simulator
        self._options = options
        self._lock = threading.Lock()
        self._mailbox: CommandMailbox[JointState] = CommandMailbox()
        self._running = threading.Event()
        self._running.set()
        self._command = JointCommand.hold(simulator.get_state().q)
        self._missed = 0
        robot = options.robot_name
        self._clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
        self._wrench_pub = rospy.Publisher(f"/{robot}/wrench", WrenchStamped, queue_size=10)
        self._state_pub = rospy.Publisher(f"/{robot}/joint_states", JointState, queue_size=10)
        rospy.Subscriber("/command", JointState, self._mailbox.post, queue_size=1, tcp_nodelay=True)
        rospy.Service("/set_pids", set_pids, self._on_set_pids)
        rospy.Service("/pybullet/apply_body_wrench", ApplyBodyWrench, self._on_apply_body_wrench)
        rospy.Service("/pybullet/clear_body_wrenches", Empty, self._on_clear_body_wrenches)
        rospy.Service("/pybullet/set_model_configuration", SetModelConfiguration, self._on_set_model_configuration)
        rospy.Service("/pybullet/pause_physics", Empty, self._on_pause)
        rospy.Service("/pybullet/unpause_physics", Empty, self._on_unpause)
        rospy.on_shutdown(self._mailbox.wake)

    # ------------------------------------------------------------------ loop

    def spin(self) -> None:
        """Step and publish until shutdown."""
        pacer = RealTimePacer(self._options.max_rtf)
        self._publish(self._sim.get_state())
        while not rospy.is_shutdown():
            if not self._running.is_set():
                self._running.wait(0.1)
                if self._running.is_set():
                    pacer.restart(self._sim.time)
                continue
            self._take_command()
            with self._lock:
                if not self._running.is_set():
                    continue
                command = self._command
                state = self._sim.step(command.q_des, command.qd_des, command.tau_ffwd)
            self._publish(state)
            pacer.wait(state.time)

    def _take_command(self) -> None:
        timeout = self._options.lockstep_timeout if self._options.lockstep else 0.0
        message = self._mailbox.take(timeout)
        if message is None:
            if self._options.lockstep and self._mailbox.posted > 0 and self._running.is_set():
                self._missed += 1
                rospy.logwarn_throttle(
                    _WARN_PERIOD,
                    f"lockstep: no command within {timeout} s, stepping with the last one ({self._missed} so far)",
                )
            return
        with self._lock:
            try:
                self._command = merge_command(
                    self._command, self._sim.joint_names, message.name, message.position, message.velocity, message.effort
                )
            except ValueError as exc:
                rospy.logwarn_throttle(_WARN_PERIOD, f"/command ignored: {exc}")

    def _publish(self, state: SimState) -> None:
        stamp = _stamp(state.time)
        self._clock_pub.publish(Clock(clock=stamp))
        wrench = WrenchStamped()
        wrench.header.stamp = stamp
        wrench.header.frame_id = "world"
        wrench.wrench.force.x, wrench.wrench.force.y, wrench.wrench.force.z = state.wrench[:3].tolist()
        wrench.wrench.torque.x, wrench.wrench.torque.y, wrench.wrench.torque.z = state.wrench[3:].tolist()
        self._wrench_pub.publish(wrench)
        joints = JointState()
        joints.header.stamp = stamp
        joints.name = list(self._sim.joint_names)
        joints.position = state.q.tolist()
        joints.velocity = state.qd.tolist()
        joints.effort = state.tau.tolist()
        self._state_pub.publish(joints)

    # ------------------------------------------------------------------ services

    def _on_set_pids(self, request: set_pids._request_class) -> set_pidsResponse:
        names = [pid.joint_name for pid in request.data]
        try:
            with self._lock:
                self._sim.set_pids(
                    names,
                    [pid.p_value for pid in request.data],
                    [pid.i_value for pid in request.data],
                    [pid.d_value for pid in request.data],
                )
        except ValueError as exc:
            rospy.logwarn(f"/set_pids refused: {exc}")
            return set_pidsResponse(ack=False)
        return set_pidsResponse(ack=True)

    def _on_apply_body_wrench(self, request: ApplyBodyWrench._request_class) -> ApplyBodyWrenchResponse:
        w = request.wrench
        try:
            with self._lock:
                self._sim.apply_body_wrench(
                    request.body_name,
                    force=(w.force.x, w.force.y, w.force.z),
                    torque=(w.torque.x, w.torque.y, w.torque.z),
                    reference_frame=request.reference_frame,
                    reference_point=(request.reference_point.x, request.reference_point.y, request.reference_point.z),
                    start_time=request.start_time.to_sec(),
                    duration=request.duration.to_sec(),
                )
        except ValueError as exc:
            return ApplyBodyWrenchResponse(success=False, status_message=str(exc))
        return ApplyBodyWrenchResponse(success=True, status_message=f"wrench on {request.body_name} scheduled")

    def _on_clear_body_wrenches(self, _request: object) -> EmptyResponse:
        with self._lock:
            self._sim.clear_body_wrenches()
        return EmptyResponse()

    def _on_set_model_configuration(
        self, request: SetModelConfiguration._request_class
    ) -> SetModelConfigurationResponse:
        try:
            with self._lock:
                self._sim.set_model_configuration(request.joint_names, request.joint_positions)
                self._command = self._command.with_positions(
                    self._sim.joint_names, request.joint_names, request.joint_positions
                )
        except ValueError as exc:
            return SetModelConfigurationResponse(success=False, status_message=str(exc))
        return SetModelConfigurationResponse(success=True, status_message="configuration set")

    def _on_pause(self, _request: object) -> EmptyResponse:
        self._running.clear()
        self._mailbox.wake()
        return EmptyResponse()

    def _on_unpause(self, _request: object) -> EmptyResponse:
        self._running.set()
        return EmptyResponse()


def main() -> int:
    """Start the node; exit code 2 on a refused parameter, 1 when the simulator cannot start."""
    rospy.init_node("ros_impedance_controller")
    try:
        config, options = parse_parameters(rospy.get_param("~", {}), _default_urdf())
    except ParameterError as exc:
        rospy.logfatal(str(exc))
        return 2
    try:
        simulator = PyBulletSimulator(config)
    except (SimulatorError, WorldError, ValueError) as exc:
        rospy.logfatal(f"simulator cannot start: {exc}")
        return 1
    try:
        rospy.loginfo(
            f"PyBullet simulator: {config.control_type.value} control, world {config.world or 'none'}, "
            f"dt {config.dt} s x {config.substeps} sub-steps, lockstep {options.lockstep}, max_rtf {options.max_rtf}"
        )
        SimulatorNode(simulator, options).spin()
    finally:
        simulator.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
