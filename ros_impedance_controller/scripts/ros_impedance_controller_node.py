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
waits for the command of step k for as long as the controller (the
connection that brought the last command) is connected to ``/command``: a slow, stalled
or stopped controller costs wall time, never a step. With no controller
connected (it went away) a step waits ``~lockstep_timeout`` s of wall
time, then steps with the command in force. Before the very first command
the node does not step: a node that subscribes meanwhile gets the first
state on connecting, and once a publisher has been connected to
``/command`` for 5 s without sending anything the state is published again,
every 5 s (its first command may have gone out before the connection was
up). Without a cap on the pace
(``~max_rtf`` 0) the step runs in the subscriber thread as soon as the
command is in: no hand-over between threads on the closed loop. A
malformed command is refused whole (the arm keeps the last valid one);
when no valid command came for ``~command_timeout`` s the arm is held where
it is, gravity-compensated, until commands come back.
Private parameters: ``ros_impedance_controller.node_config.PARAMETERS``.
With ``/ros_transport/fast_path`` (global, default true; the lab's
transport reads it too) /command is read, and the wrench, joint state and
/clock written, in their wire format (``ros_wire``) instead of through genpy's
message objects, and the three states go straight to the subscribers'
connections: the same numbers to ``CommandSource``, the same bytes on the
wire, bit for bit (tests/unit/test_sim_wire.py). After the first /command,
rospy's receiving thread of a subscription with one publisher reads the
next ones off the socket itself (``direct_connection``), skipping rospy's
per-message machinery, until shutdown or until the publisher leaves. Written that way, a
subscriber that stops reading (a paused ``rostopic echo``) loses states
instead of stopping the simulator (``direct_topic``); rospy's own publish,
the plain path, waits for it.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rospkg
import rospy
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Empty, EmptyResponse, Trigger, TriggerResponse

from ros_impedance_controller import ros_wire
from ros_impedance_controller.clock_rate import ClockRateLimit
from ros_impedance_controller.direct_connection import DirectConnection
from ros_impedance_controller.direct_topic import DirectTopic, synchronous_publisher
from ros_impedance_controller.joint_command import CommandError, CommandSource, JointCommand
from ros_impedance_controller.lockstep import answers_an_earlier_step, stamp_ns
from ros_impedance_controller.node_config import NodeOptions, ParameterError, parse_parameters
from ros_impedance_controller.pacing import RealTimePacer
from ros_impedance_controller.sim_state import SimState
from ros_impedance_controller.simulator_core import PyBulletSimulator, SimulatorError
from ros_impedance_controller.srv import (
    SetModelConfiguration,
    SetModelConfigurationResponse,
    set_pids,
    set_pidsResponse,
)
from ros_impedance_controller.throttle import KeyedThrottle
from ros_impedance_controller.ur_driver_emulation import driver_sim_config, pop_driver_options
from ros_impedance_controller.video_recorder import VideoError, VideoRecorder, pop_video_options
from ros_impedance_controller.world_description import WorldError
from ros_impedance_controller.wrench_service import advertise_wrench_services

#: Seconds between two reports of the same kind.
_WARN_PERIOD = 5.0
#: How long a paused loop sleeps between checks, s.
_PAUSE_POLL = 0.1
#: How often a lockstep wait checks that the controller is still connected, s of wall time.
_CONNECTION_POLL = 0.05
#: Wall time without a step after which the /clock held back by its rate limit goes out, s.
_CLOCK_IDLE = 0.005
#: A lockstep wait for a connected controller is reported once it lasts this long, s of wall time.
_WAIT_REPORT = 1.0
#: Longest wait of a direct read of /command before it looks again, s of wall time (shutdown is seen within
#: ``direct_connection.POLL`` s anyway).
_DIRECT_READ_WAIT = 1.0
#: Boolean parameter shared with the lab's transport: false reads /command through genpy (the reference path).
FAST_PATH_PARAM = "/ros_transport/fast_path"
#: Before the first command, the first state is published again once a publisher has been connected
#: to /command for this long without sending anything, and this often after that, s of wall time.
_FIRST_STATE_REPEAT = 5.0


def _default_urdf() -> Path | None:
    """``ur5.urdf`` of the robot_urdf package, if ROS can find that package."""
    try:
        return Path(rospkg.RosPack().get_path("robot_urdf")) / "ur5.urdf"
    except rospkg.ResourceNotFound:
        return None


def _rounded(values: np.ndarray) -> list[float]:
    """``values`` to 0.1 mrad for a log line (no negative zeros)."""
    return (np.round(values, 4) + 0.0).tolist()


class _WireCommand(JointState):
    """A /command as received: rospy stores its bytes (and its connection header); ``ros_wire`` reads them."""

    def __init__(self) -> None:
        self.raw = b""

    def deserialize(self, str: bytes) -> _WireCommand:
        self.raw = str
        return self


class _WireJointState(JointState):
    """/joint_states written by ``ros_wire`` from ``wire`` = (secs, nsecs, q, qd, tau); rospy sets the seq."""

    def __init__(self, joint_names: list[str]) -> None:
        super().__init__()
        self._names = ros_wire.encode_names(joint_names)
        self.wire: tuple = (0, 0, np.zeros(0), np.zeros(0), np.zeros(0))

    def serialize(self, buff: Any) -> None:
        secs, nsecs, q, qd, tau = self.wire
        buff.write(ros_wire.encode_joint_state(self.header.seq, secs, nsecs, self._names, q, qd, tau))


class _WireWrenchStamped(WrenchStamped):
    """/wrench (frame_id ``world``) written by ``ros_wire`` from ``wire`` = (secs, nsecs, wrench (6,))."""

    def __init__(self) -> None:
        super().__init__()
        self.header.frame_id = "world"
        self.wire: tuple = (0, 0, np.zeros(6))

    def serialize(self, buff: Any) -> None:
        secs, nsecs, wrench = self.wire
        buff.write(ros_wire.encode_wrench_stamped(self.header.seq, secs, nsecs, self.header.frame_id, wrench))


class _Greeter(rospy.SubscribeListener):
    """rospy's SubscribeListener: ``greet(topic, peer_publish)`` for each subscriber that connects.

    ``peer_publish(message)`` sends to that subscriber alone.
    """

    def __init__(self, greet: Callable[[str, Callable[[object], None]], None]) -> None:
        self._greet = greet

    def peer_subscribe(self, topic_name: str, topic_publish: Callable, peer_publish: Callable) -> None:
        self._greet(topic_name, peer_publish)


def _has_live_connection(subscriber: rospy.Subscriber, header: dict | None) -> bool:
    """Whether the connection that delivered a message with ``header`` (its ``_connection_header``) is still open.

    rospy's public API only counts connections. Each connection of rospy's
    TCPROS transport (ros_comm 1.15 and Noetic's 1.16) hands every message
    it delivers its own ``header`` dict, and keeps its socket while open. A
    node that ends or is killed closes its socket, one that is stopped
    (SIGSTOP) or slow keeps it; a node started again under the same name
    comes on a new connection.
    """
    impl = subscriber.impl
    if header is None or impl is None:
        return False
    return any(
        getattr(connection, "header", None) is header
        and getattr(connection, "socket", None) is not None
        and not getattr(connection, "done", True)
        for connection in list(impl.connections)
    )


class StatePublisher:
    """``/<robot>/wrench``, ``/<robot>/joint_states`` and ``/clock`` from one ``SimState``, messages reused.

    The wrench goes before the joint state (a controller ticking on the
    state wants the wrench of the same step); ``/clock`` goes last: every
    node with ``use_sim_time`` reads it, the controller too, and read after
    the state that work overlaps the next physics step instead of delaying
    the controller's answer. ``fast_path``: the three messages written in
    their wire format (``ros_wire``), the same bytes as genpy's, straight to
    each subscriber's connection without waiting for one that does not read
    (``DirectTopic``; rospy's publish costs about 3 us a message and blocks
    on such a subscriber); where rospy lacks what that needs, through
    rospy's publish. ``clock_limit``: a step's ``/clock`` goes out only when
    the limit allows it (None: no limit); the newest time held back goes out
    with ``flush_clock``, when the simulator waits.
    """

    def __init__(
        self,
        robot: str,
        joint_names: tuple[str, ...],
        lock: threading.Condition,
        fast_path: bool = False,
        clock_limit: ClockRateLimit | None = None,
    ) -> None:
        self._joint_names = list(joint_names)
        self._lock = lock
        self._fast_path = fast_path
        self._clock_limit = clock_limit if clock_limit is not None else ClockRateLimit(0.0)
        #: The stamp of the newest step whose /clock was held back by the limit (None: every one went out).
        self._clock_pending: tuple[int, int] | None = None
        self._topics = ("/clock", f"/{robot}/wrench", f"/{robot}/joint_states")
        self._stamp = rospy.Time()
        #: The stamp of the last state published, ns.
        self.stamp_ns = 0
        self._clock = Clock(clock=rospy.Time())
        self._wrench = _WireWrenchStamped() if fast_path else WrenchStamped()
        self._wrench.header.stamp = self._stamp
        self._wrench.header.frame_id = "world"
        self._joints = _WireJointState(self._joint_names) if fast_path else JointState()
        self._joints.header.stamp = self._stamp
        self._joints.name = list(joint_names)
        self._greetings: dict[str, object] = {}
        greeter = _Greeter(self._greet)
        self._clock_pub = synchronous_publisher(self._topics[0], Clock, listener=greeter)
        self._wrench_pub = synchronous_publisher(self._topics[1], WrenchStamped, listener=greeter)
        self._state_pub = synchronous_publisher(self._topics[2], JointState, listener=greeter)
        self._direct = self._direct_topics() if fast_path else None
        self._wrench_frames = ros_wire.WrenchStampedFrames("world")
        self._state_frames = ros_wire.JointStateFrames(self._joint_names)

    def _direct_topics(self) -> tuple[DirectTopic, DirectTopic, DirectTopic] | None:
        """The wrench's, the joint state's and the clock's connections; None if one of them cannot be written directly."""
        wrench, joints, clock = (DirectTopic.of(pub) for pub in (self._wrench_pub, self._state_pub, self._clock_pub))
        if wrench is None or joints is None or clock is None:
            return None
        return wrench, joints, clock

    def _greet(self, topic: str, peer_publish: Callable[[object], None]) -> None:
        # Under the node's lock: a greeting never follows the publication of the first step.
        with self._lock:
            message = self._greetings.get(topic)
            if message is not None:
                peer_publish(message)

    def greet_with(self, state: SimState | None) -> None:
        """Until called with None, a subscriber that connects gets the messages of ``state`` at once (it alone).

        The simulator does not step before the first command: a node that
        subscribes meanwhile gets the state to answer without anyone else
        receiving it twice.
        """
        if state is None:
            self._greetings = {}
            return
        stamp = rospy.Time(*divmod(round(state.time * 1e9), 1_000_000_000))
        wrench = WrenchStamped()
        wrench.header.stamp, wrench.header.frame_id = stamp, "world"
        force, torque = wrench.wrench.force, wrench.wrench.torque
        force.x, force.y, force.z, torque.x, torque.y, torque.z = state.wrench.tolist()
        joints = JointState(
            name=list(self._joint_names),
            position=state.q.tolist(),
            velocity=state.qd.tolist(),
            effort=state.tau.tolist(),
        )
        joints.header.stamp = stamp
        self._greetings = dict(zip(self._topics, (Clock(clock=stamp), wrench, joints)))

    def publish(self, state: SimState) -> None:
        """Publish the messages of ``state``, stamped with its simulated time (rounded to the ns).

        The wrench and the joint state always; ``/clock`` when the limit allows.
        """
        self.stamp_ns = round(state.time * 1e9)
        secs, nsecs = self._stamp.secs, self._stamp.nsecs = divmod(self.stamp_ns, 1_000_000_000)
        direct = self._direct
        if direct is not None:
            self._publish_direct(direct, secs, nsecs, state)
        elif self._fast_path:
            self._wrench.wire = (secs, nsecs, state.wrench)
            self._wrench_pub.publish(self._wrench)
            self._joints.wire = (secs, nsecs, state.q, state.qd, state.tau)
            self._state_pub.publish(self._joints)
        else:
            force, torque = self._wrench.wrench.force, self._wrench.wrench.torque
            force.x, force.y, force.z, torque.x, torque.y, torque.z = state.wrench.tolist()
            self._wrench_pub.publish(self._wrench)
            joints = self._joints
            joints.position = state.q.tolist()
            joints.velocity = state.qd.tolist()
            joints.effort = state.tau.tolist()
            self._state_pub.publish(joints)
        if self._clock_limit.allow():
            self._publish_clock(secs, nsecs)
        else:
            self._clock_pending = (secs, nsecs)

    @property
    def clock_pending(self) -> bool:
        """Whether the newest step's ``/clock`` was held back by the limit."""
        return self._clock_pending is not None

    def flush_clock(self) -> None:
        """Publish the newest ``/clock`` held back by the limit, if any (the simulator is waiting)."""
        if self._clock_pending is not None:
            self._publish_clock(*self._clock_pending)

    def _publish_clock(self, secs: int, nsecs: int) -> None:
        self._clock_pending = None
        direct = self._direct
        if direct is None:
            self._clock.clock.secs, self._clock.clock.nsecs = secs, nsecs
            self._clock_pub.publish(self._clock)
        elif not rospy.is_shutdown():
            direct[2].publish(lambda seq: ros_wire.clock_frame(secs, nsecs))

    def _publish_direct(
        self, topics: tuple[DirectTopic, DirectTopic, DirectTopic], secs: int, nsecs: int, state: SimState
    ) -> None:
        """The wrench's and the joint state's frames written to the subscribers' connections, in that order (none once shutting down, as rospy)."""
        if rospy.is_shutdown():
            return
        wrench, joints, _ = topics
        wrench.publish(lambda seq: self._wrench_frames.frame(seq, secs, nsecs, state.wrench))
        joints.publish(lambda seq: self._state_frames.frame(seq, secs, nsecs, state.q, state.qd, state.tau))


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
        self._last_wait_report = 0.0
        #: Since when a publisher has been connected to /command before the first command (None: none is), s.
        self._silent_since: float | None = None
        self._steps = 0
        self._missed = 0
        #: The connection header of the last /command (None before the first): the controller's connection.
        self._controller: dict | None = None
        self._commands = 0
        #: Commands that answered an earlier step than the current one (lockstep): not stepped with.
        self._late_answers = 0
        self._reports = KeyedThrottle(_WARN_PERIOD)
        robot = options.robot_name
        fast_path = bool(rospy.get_param(FAST_PATH_PARAM, True))
        self._publisher = StatePublisher(
            robot, simulator.joint_names, self._lock, fast_path, ClockRateLimit(options.clock_max_rate)
        )
        #: The /command connection read by its receiving thread itself (fast path), while it is.
        self._direct_command: DirectConnection | None = None
        #: The serialised names of the last wire-format /command and their decoding.
        self._wire_names, self._names = ros_wire.NO_NAMES, list[str]()
        if fast_path:
            command_class, on_command = _WireCommand, self._on_wire_command
        else:
            command_class, on_command = JointState, self._on_command
        self._command_sub = rospy.Subscriber("/command", command_class, on_command, queue_size=1, tcp_nodelay=True)
        rospy.Subscriber(f"/{robot}/set_payload_mass", Float64, self._on_payload_mass, queue_size=10)
        rospy.Service("/set_pids", set_pids, self._on_set_pids)
        advertise_wrench_services(self._sim, self._lock)
        rospy.Service("/pybullet/set_model_configuration", SetModelConfiguration, self._on_set_model_configuration)
        rospy.Service("/pybullet/set_payload_mass", Trigger, self._on_reload_payload_mass)
        rospy.Service("/pybullet/pause_physics", Empty, self._on_pause)
        rospy.Service("/pybullet/unpause_physics", Empty, self._on_unpause)
        rospy.on_shutdown(self._wake)

    # ------------------------------------------------------------------ loop

    def spin(self) -> None:
        """Step and publish until shutdown."""
        with self._lock:
            if self._options.lockstep:
                # One step holding q_init, the same in every run, so that the state on offer until the first
                # command has a non-zero stamp (rqt_plot and plot_topics read a zero stamp as "not set").
                hold = self._source.command
                state = self._sim.step(hold.q_des, hold.qd_des, hold.tau_ffwd)
                self._publisher.greet_with(state)
            else:
                state = self._sim.get_state()
            self._publisher.publish(state)
            self._last_step_wall = time.monotonic()
        rospy.loginfo(f"holding q = {_rounded(self._sim.get_state().q)} rad until the first /command")
        pacer = RealTimePacer(self._options.max_rtf)
        while not rospy.is_shutdown():
            with self._lock:
                self._flush_clock_when_idle()
                if not self._running:
                    self._lock.wait(_PAUSE_POLL)
                    if self._running:  # set by /unpause_physics while this thread waited
                        pacer.restart(self._sim.time)  # type: ignore[unreachable]  # mypy: narrowed before wait()
                    continue
                if self._options.lockstep and not self._pending and not self._lockstep_timed_out():
                    continue
                self._step_and_publish()
                sim_time = self._sim.time
            pacer.wait(sim_time)

    def _flush_clock_when_idle(self) -> None:
        """Publish the /clock the rate limit held back once no step has come for ``_CLOCK_IDLE`` s (lock held).

        Nodes that read the time from /clock (rosout, rosbag, a student's
        node) then see the newest step's time while the simulator waits for a
        command, is paused or has stopped: within ``_CONNECTION_POLL`` s, the
        longest this loop waits.
        """
        if self._publisher.clock_pending and time.monotonic() - self._last_step_wall >= _CLOCK_IDLE:
            self._publisher.flush_clock()

    def _lockstep_timed_out(self) -> bool:
        """Wait a little (lock held, released while waiting) for the command of this step; True: step without it.

        While the controller is connected the wait has no end (a long one is
        logged); without one, the step goes ahead ``lockstep_timeout`` s after
        the last, except before the first command: the simulator does not
        step before it (simulated time starts with the first command).
        """
        waited = time.monotonic() - self._last_step_wall
        if _has_live_connection(self._command_sub, self._controller):
            self._report_wait(waited)
            self._lock.wait(_CONNECTION_POLL)
            return False
        if self._commands == 0:
            self._repeat_first_state()
            return False
        timeout = self._options.lockstep_timeout
        if waited < timeout:
            self._lock.wait(min(timeout - waited, _CONNECTION_POLL))
            return False
        self._missed += 1
        rospy.logwarn_throttle(
            _WARN_PERIOD,
            f"lockstep: no controller connected to /command, stepping every {timeout} s with the command in force "
            f"({self._missed} step(s) so far)",
        )
        return True

    def _repeat_first_state(self) -> None:
        """Before the first command: publish the first state again once a publisher has been connected to
        /command for ``_FIRST_STATE_REPEAT`` s without a word (its first command may have gone out before
        the connection was up), and every as long again; else wait a little (lock released while waiting)."""
        now = time.monotonic()
        if not self._command_sub.get_num_connections():
            self._silent_since = None
        elif self._silent_since is None:
            self._silent_since = now
        elif now - self._silent_since >= _FIRST_STATE_REPEAT:
            self._publisher.publish(self._sim.get_state())
            self._silent_since = now
            return
        self._lock.wait(_CONNECTION_POLL)

    def _report_wait(self, waited: float) -> None:
        """Log, throttled, that the connected controller has not answered step k for ``waited`` s (wall)."""
        now = time.monotonic()
        if waited < _WAIT_REPORT or now - self._last_wait_report < _WARN_PERIOD:
            return
        self._last_wait_report = now
        rospy.loginfo(
            f"lockstep: waiting for the controller's command of step {round(self._sim.time / self._sim.dt)} "
            f"(t = {self._sim.time:.3f} s), {waited:.0f} s "
            f"({(self._controller or {}).get('callerid', 'the controller')} is connected to /command)"
        )

    def _step_and_publish(self) -> None:
        """One step with the command in force (a hold after a loss) and its publication; lock held."""
        if self._source.lost():
            self._hold_after_loss()
        command = self._source.command
        state = self._sim.step(command.q_des, command.qd_des, command.tau_ffwd)
        if self._steps == 0:
            self._publisher.greet_with(None)
        self._steps += 1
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

    def _on_wire_command(self, message: _WireCommand) -> None:
        """A /command read from its wire format (the fast path); then its connection's next ones off the socket."""
        header = getattr(message, "_connection_header", None)
        self._accept_wire(message.raw, header)
        self._read_commands_directly(header)

    def _accept_wire(self, raw: bytes | bytearray, header: dict | None) -> None:
        """Decode and merge one wire-format /command: the same numbers as genpy's, without its objects."""
        try:
            wire_names, position, velocity, effort = ros_wire.decode_joint_values(raw)
        except ros_wire.WireError as exc:  # genpy refuses such bytes before any callback: so does this
            rospy.logerr_throttle(_WARN_PERIOD, f"/command dropped, not a sensor_msgs/JointState: {exc}")
            return
        if wire_names != self._wire_names:
            self._wire_names, self._names = wire_names, ros_wire.decode_names(wire_names)
        self._merge_command(header, stamp_ns(*ros_wire.header_stamp(raw)), self._names, position, velocity, effort)

    def _read_commands_directly(self, header: dict | None) -> None:
        """On rospy's receiving thread of /command: read its next commands off the socket, until it must stop.

        Only for a subscription with exactly one publisher (the controller),
        and one connection at a time; others stay with rospy's reading. The
        thread returns to rospy's loop, with the bytes read ahead, at
        shutdown or when the publisher leaves (rospy then closes the connection).
        """
        with self._lock:
            if self._direct_command is not None:
                return
            direct = DirectConnection.of(self._command_sub)
            if direct is None:
                return
            self._direct_command = direct
        rospy.loginfo("/command: read off its socket by its receiving thread (fast path)")
        try:
            while not rospy.is_shutdown():
                raw = direct.newest(_DIRECT_READ_WAIT, rospy.is_shutdown)
                if raw is not None:
                    self._accept_wire(raw, header)
        except (ConnectionError, OSError) as exc:
            rospy.logdebug(f"/command: {exc}: back to rospy's reading")
        finally:
            direct.give_back()
            with self._lock:
                self._direct_command = None

    def _on_command(self, message: JointState) -> None:
        """Merge a /command; in lockstep without pacing, step right here (subscriber thread)."""
        stamp = message.header.stamp
        self._merge_command(
            getattr(message, "_connection_header", None),
            stamp_ns(stamp.secs, stamp.nsecs),
            message.name,
            message.position,
            message.velocity,
            message.effort,
        )

    def _merge_command(
        self,
        header: dict | None,
        command_ns: int,
        names: list[str],
        position: Sequence[float],
        velocity: Sequence[float],
        effort: Sequence[float],
    ) -> None:
        with self._lock:
            self._controller = header
            if self._options.lockstep and self._answers_an_earlier_step(command_ns):
                return
            self._commands += 1
            try:
                resumed = self._source.accept(names, position, velocity, effort)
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

    def _answers_an_earlier_step(self, command_ns: int) -> bool:
        """True (and logged, throttled) when a command stamped ``command_ns`` (ns) answers a step before the current one.

        That happens to a controller that connects while the simulator steps
        without one (a restart after a crash): its answer to step k arrives
        after the lockstep timeout made step k + 1. Its answer to k + 1 drives
        the next step instead; from then on its connection is the controller's.
        """
        if not answers_an_earlier_step(command_ns, self._publisher.stamp_ns):
            return False
        self._late_answers += 1
        rospy.loginfo_throttle(
            _WARN_PERIOD,
            f"lockstep: a command answering t = {command_ns * 1e-9:.3f} s came after step t = "
            f"{self._publisher.stamp_ns * 1e-9:.3f} s: waiting for the answer to that step "
            f"({self._late_answers} such command(s) so far)",
        )
        return True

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

    def _set_payload_mass(self, mass: Any) -> str | None:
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
                    kp=[pid.p_value for pid in request.data],
                    kd=[pid.d_value for pid in request.data],
                    ki=[pid.i_value for pid in request.data],
                )
        except ValueError as exc:
            rospy.logerr(f"/set_pids refused, gains unchanged: {exc}")
            return set_pidsResponse(ack=False)
        return set_pidsResponse(ack=True)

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
        return SetModelConfigurationResponse(
            success=True, status_message="configuration set, held until the next command"
        )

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
    except (ParameterError, VideoError) as exc:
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
