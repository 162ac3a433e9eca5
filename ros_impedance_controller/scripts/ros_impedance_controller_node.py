#!/usr/bin/env python3
"""``/ur5/ros_impedance_controller``: the PyBullet simulator behind Locosim's ROS interface.

Subscribes ``/command`` (sensor_msgs/JointState: position = q_des, velocity
= qd_des, effort = tau_ffwd; names optional, matched by name) and
``/<robot>/set_payload_mass`` (std_msgs/Float64, kg). Publishes, once per
step and all stamped with the simulated time of that step:
``/<robot>/wrench`` (geometry_msgs/WrenchStamped: the wrench the
environment applies on the tool, world axes, torque about the tool0 origin,
frame_id ``world``), ``/<robot>/joint_states`` (measured q, qd and joint
torque) and ``/clock``, in that order. Services: ``/set_pids`` (Locosim's),
``/pybullet/apply_body_wrench``, ``/pybullet/clear_body_wrenches``,
``/pybullet/set_model_configuration``, ``/pybullet/set_payload_mass``
(std_srvs/Trigger: re-reads ``~payload_mass``), ``/pybullet/pause_physics``,
``/pybullet/unpause_physics``.

Lockstep (``~lockstep``, default true): after publishing step k the node
waits for the command of step k, up to ``~lockstep_timeout`` s of wall
time, then steps with the command in force. Without a cap on the pace
(``~max_rtf`` 0) the step runs in the subscriber thread as soon as the
command is in: no hand-over between threads on the closed loop. A
malformed command is refused whole (the arm keeps the last valid one);
when no valid command came for ``~command_timeout`` s the arm is held where
it is, gravity-compensated, until commands come back.
Private parameters: ``ros_impedance_controller.node_config.PARAMETERS``.
"""
from __future__ import annotations

import sys
import threading
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import rospkg
import rospy
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Empty, EmptyResponse, Trigger, TriggerResponse

from ros_impedance_controller.joint_command import CommandError, CommandSource, JointCommand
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
from ros_impedance_controller.throttle import KeyedThrottle
from ros_impedance_controller.ur_driver_emulation import DriverParameterError, driver_sim_config, pop_driver_options
from ros_impedance_controller.video_recorder import VideoError, VideoRecorder, pop_video_options
from ros_impedance_controller.world_description import WorldError

#: Seconds between two reports of the same kind.
_WARN_PERIOD = 5.0
#: How long a paused loop sleeps between checks, s.
_PAUSE_POLL = 0.1


def _default_urdf() -> Path | None:
    """``ur5.urdf`` of the robot_urdf package, if ROS can find that package."""
    try:
        return Path(rospkg.RosPack().get_path("robot_urdf")) / "ur5.urdf"
    except rospkg.ResourceNotFound:
        return None


def _rounded(values: np.ndarray) -> list[float]:
    """``values`` to 0.1 mrad for a log line (no negative zeros)."""
    return (np.round(values, 4) + 0.0).tolist()


def _publisher(topic: str, message_class: type) -> rospy.Publisher:
    """A publisher that writes in the caller's thread, Nagle off.

    Without ``queue_size`` rospy sends from the publishing thread instead of
    handing each message to a queue thread: one thread switch less per
    message on the closed loop, and no message is ever dropped (a lockstep
    simulator must not drop states). rospy warns about the missing queue
    size; that is the point here, so the warning is silenced.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SyntaxWarning)
        return rospy.Publisher(topic, message_class, tcp_nodelay=True, queue_size=None)


class StatePublisher:
    """``/<robot>/wrench``, ``/<robot>/joint_states`` and ``/clock`` from one ``SimState``, messages reused.

    The wrench goes before the joint state (a controller ticking on the
    state wants the wrench of the same step); ``/clock`` goes last: every
    node with ``use_sim_time`` reads it, the controller too, and read after
    the state that work overlaps the next physics step instead of delaying
    the controller's answer.
    """

    def __init__(self, robot: str, joint_names: tuple[str, ...]) -> None:
        self._stamp = rospy.Time()
        self._clock = Clock(clock=self._stamp)
        self._wrench = WrenchStamped()
        self._wrench.header.stamp = self._stamp
        self._wrench.header.frame_id = "world"
        self._joints = JointState()
        self._joints.header.stamp = self._stamp
        self._joints.name = list(joint_names)
        self._clock_pub = _publisher("/clock", Clock)
        self._wrench_pub = _publisher(f"/{robot}/wrench", WrenchStamped)
        self._state_pub = _publisher(f"/{robot}/joint_states", JointState)

    def publish(self, state: SimState) -> None:
        """Publish the three messages of ``state``, stamped with its simulated time (rounded to the ns)."""
        self._stamp.secs, self._stamp.nsecs = divmod(round(state.time * 1e9), 1_000_000_000)
        force, torque = self._wrench.wrench.force, self._wrench.wrench.torque
        force.x, force.y, force.z, torque.x, torque.y, torque.z = state.wrench.tolist()
        self._wrench_pub.publish(self._wrench)
        joints = self._joints
        joints.position = state.q.tolist()
        joints.velocity = state.qd.tolist()
        joints.effort = state.tau.tolist()
        self._state_pub.publish(joints)
        self._clock_pub.publish(self._clock)


class SimulatorNode:
    """The ROS shell around ``PyBulletSimulator``: topics, services, lockstep, pacing, command loss.

    One condition (``self._lock``) guards the simulator, the command source
    and the step bookkeeping; every step publishes its state while holding
    it, so states go out in order whichever thread stepped.
    """

    def __init__(
        self, simulator: PyBulletSimulator, options: NodeOptions, on_step: Callable[[SimState], None] | None = None
    ) -> None:
        self._sim = simulator
        self._options = options
        self._on_step = on_step
        self._lock = threading.Condition()
        self._running = True
        self._source = CommandSource(simulator.joint_names, self._gravity_hold(), options.command_timeout)
        self._step_in_callback = options.lockstep and options.max_rtf <= 0.0
        self._pending = False
        self._last_step_wall = time.monotonic()
        self._missed = 0
        self._reports = KeyedThrottle(_WARN_PERIOD)
        robot = options.robot_name
        self._publisher = StatePublisher(robot, simulator.joint_names)
        rospy.Subscriber("/command", JointState, self._on_command, queue_size=1, tcp_nodelay=True)
        rospy.Subscriber(f"/{robot}/set_payload_mass", Float64, self._on_payload_mass, queue_size=10)
        rospy.Service("/set_pids", set_pids, self._on_set_pids)
        rospy.Service("/pybullet/apply_body_wrench", ApplyBodyWrench, self._on_apply_body_wrench)
        rospy.Service("/pybullet/clear_body_wrenches", Empty, self._on_clear_body_wrenches)
        rospy.Service("/pybullet/set_model_configuration", SetModelConfiguration, self._on_set_model_configuration)
        rospy.Service("/pybullet/set_payload_mass", Trigger, self._on_reload_payload_mass)
        rospy.Service("/pybullet/pause_physics", Empty, self._on_pause)
        rospy.Service("/pybullet/unpause_physics", Empty, self._on_unpause)
        rospy.on_shutdown(self._wake)

    # ------------------------------------------------------------------ loop

    def spin(self) -> None:
        """Step and publish until shutdown."""
        with self._lock:
            self._publisher.publish(self._sim.get_state())
            self._last_step_wall = time.monotonic()
        rospy.loginfo(f"holding q = {_rounded(self._sim.get_state().q)} rad until the first /command")
        pacer = RealTimePacer(self._options.max_rtf)
        while not rospy.is_shutdown():
            with self._lock:
                if not self._running:
                    self._lock.wait(_PAUSE_POLL)
                    if self._running:
                        pacer.restart(self._sim.time)
                    continue
                if self._options.lockstep and not self._pending and not self._lockstep_timed_out():
                    continue
                self._step_and_publish()
                sim_time = self._sim.time
            pacer.wait(sim_time)

    def _lockstep_timed_out(self) -> bool:
        """Wait (lock held, released while waiting) for a command or the lockstep timeout; True on timeout."""
        timeout = self._options.lockstep_timeout
        remaining = self._last_step_wall + timeout - time.monotonic()
        if remaining > 0.0:
            self._lock.wait(remaining)
            return False
        if self._source.accepted > 0:
            self._missed += 1
            rospy.logwarn_throttle(
                _WARN_PERIOD,
                f"lockstep: no command within {timeout} s, stepping with the one in force ({self._missed} so far)",
            )
        return True

    def _step_and_publish(self) -> None:
        """One step with the command in force (a hold after a loss) and its publication; lock held."""
        if self._source.lost():
            self._hold_after_loss()
        command = self._source.command
        state = self._sim.step(command.q_des, command.qd_des, command.tau_ffwd)
        self._pending = False
        self._last_step_wall = time.monotonic()
        self._publisher.publish(state)
        if self._on_step is not None:
            self._on_step(state)

    def _gravity_hold(self) -> JointCommand:
        """Hold the measured position at rest with the gravity torques of the simulated robot and payload."""
        q = self._sim.get_state().q
        return JointCommand.hold(q, self._sim.gravity_torques(q))

    def _hold_after_loss(self) -> None:
        self._source.hold(self._gravity_hold())
        rospy.logwarn_throttle(
            _WARN_PERIOD,
            f"no valid /command for {self._source.timeout} s: holding q = "
            f"{_rounded(self._source.command.q_des)} rad, gravity-compensated, until commands come back",
        )

    def _wake(self) -> None:
        with self._lock:
            self._lock.notify_all()

    # ------------------------------------------------------------------ inputs

    def _on_command(self, message: JointState) -> None:
        """Merge a /command; in lockstep without pacing, step right here (subscriber thread)."""
        with self._lock:
            try:
                resumed = self._source.accept(message.name, message.position, message.velocity, message.effort)
            except CommandError as exc:
                self._report_refused(exc)
            else:
                if resumed and self._source.accepted > 1:
                    rospy.loginfo("/command back: following the commands again")
            if not self._options.lockstep:
                return
            self._pending = True
            if self._step_in_callback and self._running:
                self._step_and_publish()
            else:
                self._lock.notify_all()

    def _report_refused(self, error: CommandError) -> None:
        held = self._reports.allow((error.reason, error.field))
        if held is not None:
            more = f" ({held} more of this kind since the last report)" if held else ""
            rospy.logerr(
                f"/command refused ({error.reason} in {error.field}), the arm keeps the last valid command: {error}{more}"
            )

    def _on_payload_mass(self, message: Float64) -> None:
        error = self._set_payload_mass(message.data)
        if error:
            rospy.logerr(f"/{self._options.robot_name}/set_payload_mass refused: {error}")
        else:
            rospy.set_param("~payload_mass", float(message.data))

    def _set_payload_mass(self, mass: object) -> str | None:
        """Attach ``mass`` kg at the tool (a hold in force is re-computed); the refusal message, or None."""
        try:
            value = float(mass)
        except (TypeError, ValueError):
            return f"payload mass must be a number of kg, got {mass!r}"
        with self._lock:
            try:
                self._sim.set_payload_mass(value)
            except ValueError as exc:
                return str(exc)
            if self._source.holding:
                self._source.replace(self._gravity_hold())
        rospy.loginfo(f"payload mass {value} kg")
        return None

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
            rospy.logerr(f"/set_pids refused, gains unchanged: {exc}")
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
            rospy.logerr(f"/pybullet/apply_body_wrench refused: {exc}")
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
                self._source.replace(self._gravity_hold())
        except ValueError as exc:
            rospy.logerr(f"/pybullet/set_model_configuration refused: {exc}")
            return SetModelConfigurationResponse(success=False, status_message=str(exc))
        return SetModelConfigurationResponse(success=True, status_message="configuration set, held until the next command")

    def _on_reload_payload_mass(self, _request: object) -> TriggerResponse:
        mass = rospy.get_param("~payload_mass", 0.0)
        error = self._set_payload_mass(mass)
        if error:
            rospy.logerr(f"/pybullet/set_payload_mass refused: {error}")
            return TriggerResponse(success=False, message=error)
        return TriggerResponse(success=True, message=f"payload mass {float(mass)} kg")

    def _on_pause(self, _request: object) -> EmptyResponse:
        with self._lock:
            self._running = False
            self._lock.notify_all()
        return EmptyResponse()

    def _on_unpause(self, _request: object) -> EmptyResponse:
        with self._lock:
            if not self._running:
                self._running = True
                self._source.restart()
                self._last_step_wall = time.monotonic()
            self._lock.notify_all()
        return EmptyResponse()


def main() -> int:
    """Start the node; exit code 2 on a refused parameter, 1 when the simulator cannot start."""
    # The simulator is the source of /clock: it does not listen to it (one message less to
    # read per step); its own logs and throttles run on the wall clock.
    rospy.init_node("ros_impedance_controller", disable_rostime=True)
    try:
        video, params = pop_video_options(rospy.get_param("~", {}))
        driver, params = pop_driver_options(params)
        config, options = parse_parameters(params, _default_urdf())
        if driver.enabled:
            config = driver_sim_config(config, driver)
    except (ParameterError, VideoError, DriverParameterError) as exc:
        rospy.logfatal(str(exc))
        return 2
    try:
        simulator = PyBulletSimulator(config)
    except (SimulatorError, WorldError, ValueError) as exc:
        rospy.logfatal(f"simulator cannot start: {exc}")
        return 1
    recorder: VideoRecorder | None = None
    try:
        rospy.loginfo(
            f"PyBullet simulator: {config.control_type.value} control, world {config.world or 'none'}, "
            f"dt {config.dt} s x {config.substeps} sub-step(s), lockstep {options.lockstep}, max_rtf {options.max_rtf}, "
            f"command timeout {options.command_timeout} s"
        )
        if driver.enabled:  # driver:=ur: ur_robot_driver's interface instead of /command
            from ros_impedance_controller.ur_driver_interface import UrDriverNode

            UrDriverNode(simulator, options, driver, config.payload_mass).spin()
            return 0
        recorder = VideoRecorder.for_simulation(video, config) if video.enabled else None
        SimulatorNode(simulator, options, recorder.on_step if recorder else None).spin()
    finally:
        if recorder is not None:
            rospy.loginfo(recorder.finish().describe(video))
        simulator.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
