"""Transport over the ROS topics and services of ``ros_impedance_controller``.

Topics and services (ros_impedance_controller/README.md): ``/command`` (sensor_msgs/JointState out),
``/<robot>/joint_states`` and ``/<robot>/wrench`` (in), ``/set_pids``,
``/pybullet/apply_body_wrench``. The controller ticks on each arriving joint
state: in lockstep the simulator publishes the state of step k, waits for the
command of step k, then steps. Nothing here waits on ``/clock``.

Shutdown (Ctrl-C, ``rosnode kill``): rospy's hook only raises a flag and wakes
a waiting ``wait_for_state``; the topics stay registered, because the hook
runs at any point of the control loop (in the signal handler, possibly in the
middle of a ``publish``). Commands are dropped from then on (the simulator
holds the arm on command loss) and ``shutdown()``, called once the loop has
ended, releases the topics.

Fast path (parameter ``/ros_transport/fast_path``, default true; false gives
the plain rospy path, the reference the tests compare it with):

- Messages are read and written in their wire format (``ros_wire``), not
  through genpy's objects. /command goes without joint names when the
  simulator's order is the controller's (names are optional in /command), written
  to each subscriber's socket without waiting for one that does not read
  (``direct_topic``: a paused ``rostopic echo /command`` loses commands
  instead of stopping the loop; rospy's publish, the plain path, waits).
- In lockstep (the simulator's ``~lockstep``, default true) the control
  loop's thread reads the joint states and the wrench off their sockets
  itself: rospy's receiving thread of each subscription delivers the first
  message, then parks in the callback and hands its connection over (the
  bytes it had read ahead included; ``ros_impedance_controller.direct_connection``). No message is handed between threads
  after that. In lockstep one state is in flight at a time, so reading it
  where it is used changes nothing but the cost; without lockstep the
  simulator runs free and rospy's threads keep draining the sockets.

CPU placement (parameter ``ros_pair_placement.CPU_PARAM``, ``auto`` from the
lab's launch by default): in lockstep the first state starts a
``PairPlacement``, which puts this node and the simulator node on one CPU
on a thread of its own; ``shutdown()`` undoes it.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import rospy
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from base_controllers.transports import ros_pair_placement
from base_controllers.transports.robot_transport import JointStateSample, RobotTransport, TransportError, WrenchRequest
from base_controllers.transports.ros_connections import is_connected_to, publisher_node
from base_controllers.transports.ros_messages import TopicsRelease, apply_body_wrench_request
from ros_impedance_controller import ros_wire
from ros_impedance_controller.direct_connection import DirectConnection
from ros_impedance_controller.direct_topic import DirectTopic, synchronous_publisher

#: Longest wait, before the first command, for the simulator to connect to /command, s (wall; a hang, not load).
CONNECT_WAIT = 30.0
#: Longest wait for the wrench of a step after its joint state, s (wall).
WRENCH_WAIT = 0.002
#: The same wait once the wrenches have come with the stamps of the states (the simulator), s (wall):
#: on a loaded machine the wrench's thread may run late, and a tick must not take the previous one.
WRENCH_IN_STEP_WAIT = 1.0
#: Boolean parameter: false sends every message through genpy and rospy's threads (the reference path).
FAST_PATH_PARAM = "/ros_transport/fast_path"
#: The simulator's lockstep parameter, under the robot's namespace.
LOCKSTEP_PARAM = "/{robot}/ros_impedance_controller/lockstep"


def _flag(name: str) -> bool:
    """A boolean parameter, true when not set (or no master answers: nothing is running yet)."""
    try:
        return bool(rospy.get_param(name, True))
    except OSError:
        return True


class _RawJointState(JointState):
    """sensor_msgs/JointState as received: rospy stores the bytes, ``ros_wire`` decodes them."""

    def __init__(self) -> None:
        self.raw = b""

    def deserialize(self, str: bytes) -> _RawJointState:
        self.raw = str
        return self


class _RawWrenchStamped(WrenchStamped):
    """geometry_msgs/WrenchStamped as received, decoded by ``ros_wire``."""

    def __init__(self) -> None:
        self.raw = b""

    def deserialize(self, str: bytes) -> _RawWrenchStamped:
        self.raw = str
        return self


class _WireCommand(JointState):
    """A /command serialised from the frame ``send_command`` built (rospy sets the seq and the length).

    For a publisher whose connections cannot be written directly (``DirectTopic.of`` gives None).
    """

    def __init__(self) -> None:
        super().__init__()
        self.frame: Callable[[int], bytes] = lambda seq: b""

    def serialize(self, buff: Any) -> None:
        buff.write(self.frame(self.header.seq)[4:])


#: float64, little-endian, as a dtype object (numpy parses a dtype given as text on every call).
_FLOAT64 = np.dtype("<f8")


class _StateDecoder:
    """Decodes the joint states of a publisher, reusing the layout of the previous one.

    The simulator sends every state with the same frame_id, joint names and
    array sizes: the fields sit at the same offsets each time. A message of
    the learnt length, with the learnt bytes from the frame_id's length to the
    end of the names and the learnt three array counts, has exactly the learnt
    layout (nothing else decides it): its stamp and arrays are read at the
    learnt offsets. Any other goes through ``ros_wire.decode_joint_state``,
    which checks it (WireError when it is malformed), and its layout is learnt.
    Both give the same values (tests compare them on random messages).
    """

    def __init__(self) -> None:
        self._size = -1
        self._fixed = b""
        self._counts_at = 0
        self._counts = struct.Struct("<")
        self._expected: tuple[int, ...] = ()
        self._arrays: tuple[tuple[int, int], ...] = ()
        self._names = ros_wire.NO_NAMES
        self._rows: tuple[int, int] | None = None

    def decode(self, raw: bytes | bytearray) -> ros_wire.JointStateWire:
        """A serialised sensor_msgs/JointState; its arrays are views into ``raw`` when it is a bytearray (owned)."""
        data = raw if isinstance(raw, bytearray) else bytearray(raw)
        if (
            len(data) != self._size
            or not data.startswith(self._fixed, 12)
            or self._counts.unpack_from(data, self._counts_at) != self._expected
        ):
            return self._learn(data)
        secs, nsecs = ros_wire.header_stamp(data)
        if self._rows is not None:  # one value per joint in each array: the three as rows of one view
            (count, at), _, _ = self._arrays
            position, velocity, effort = np.ndarray((3, count), _FLOAT64, data, at, self._rows)
        else:
            (n_q, at_q), (n_qd, at_qd), (n_tau, at_tau) = self._arrays
            position = np.frombuffer(data, _FLOAT64, n_q, at_q)
            velocity = np.frombuffer(data, _FLOAT64, n_qd, at_qd)
            effort = np.frombuffer(data, _FLOAT64, n_tau, at_tau)
        return ros_wire.JointStateWire(secs, nsecs, self._names, position, velocity, effort)

    def joint_values(self, data: bytearray | memoryview) -> tuple[int, int, np.ndarray] | None:
        """(secs, nsecs, values) of a state of the learnt layout with one value per joint in each array, else None.

        ``values`` is a (3, joints) array of its own, aligned, copied out of
        ``data``: position, velocity and effort as its rows (the arrays of
        ``decode`` are views into ``data``, at the offsets of the message).
        """
        if (
            self._rows is None
            or len(data) != self._size
            or bytes(data[12 : self._counts_at]) != self._fixed
            or self._counts.unpack_from(data, self._counts_at) != self._expected
        ):
            return None
        secs, nsecs = ros_wire.header_stamp(data)
        (count, at), _, _ = self._arrays
        return secs, nsecs, np.ndarray((3, count), _FLOAT64, data, at, self._rows).copy()

    def _learn(self, data: bytearray) -> ros_wire.JointStateWire:
        """Decode and check ``data`` in full (WireError when malformed); remember where its fields are."""
        wire = ros_wire.decode_joint_state(data)
        (frame_length,) = ros_wire.UINT32.unpack_from(data, 12)
        names_end = 16 + frame_length + len(wire.names)
        counts = tuple(len(values) for values in (wire.position, wire.velocity, wire.effort))
        arrays, offset = [], names_end
        for count in counts:
            arrays.append((count, offset + 4))
            offset += 4 + 8 * count
        self._size, self._fixed, self._counts_at = len(data), bytes(data[12:names_end]), names_end
        # The three counts in one read: each count, then its floats skipped.
        self._counts = struct.Struct("<" + "".join(f"I{8 * count}x" for count in counts[:-1]) + "I")
        self._expected, self._arrays, self._names = counts, tuple(arrays), wire.names
        #: Strides of the three arrays as the rows of one (3, count) view, when they have the same count (> 0).
        equal = counts[0] == counts[1] == counts[2] > 0
        self._rows = (4 + 8 * counts[0], _FLOAT64.itemsize) if equal else None
        return wire


class RosTransport(RobotTransport):
    """Joint states in, joint commands out, Locosim's services.

    Args:
        joint_names: the controller's joint order.
        robot_name: namespace of the state topics (``/ur5/joint_states``).
        fast_path: wire-format messages and, in lockstep, direct reads (see
            the module's text); None reads ``FAST_PATH_PARAM`` (default true).
    """

    def __init__(self, joint_names: list[str], robot_name: str = "ur5", fast_path: bool | None = None) -> None:
        self.joint_names = list(joint_names)
        self.robot_name = robot_name
        self.fast_path = _flag(FAST_PATH_PARAM) if fast_path is None else fast_path
        lockstep = _flag(LOCKSTEP_PARAM.format(robot=robot_name))
        self._direct_reads = self.fast_path and lockstep
        #: cpu:=auto in lockstep: the pair's CPU placement, started on the first state (its node known).
        self._placement_wanted = lockstep and ros_pair_placement.wanted()
        self._placement: ros_pair_placement.PairPlacement | None = None
        self._cond = threading.Condition()
        self._state: JointStateSample | None = None
        self._seq = 0
        self._returned_seq = 0
        #: Joint names of the last state message (as received: a list, or its wire bytes) and their
        #: indices in ``joint_names`` order (None: the message is already in that order, or unnamed).
        self._names: list[str] | bytes | None = None
        self._order: np.ndarray | None = None
        self._wrench = np.zeros(6)
        self._wrench_time = -1.0
        self._wrench_in_step = False
        self._stamp = rospy.Time(0)
        self._stamp_wire = (0, 0)
        self._decoder = _StateDecoder()
        self._state_direct: DirectConnection | None = None
        self._wrench_direct: DirectConnection | None = None
        self._release = TopicsRelease(self._cond)
        self._connected = False
        #: The node that publishes the joint states (the simulator): the first command waits for its connection.
        self._robot_node: str | None = None
        if self.fast_path:
            self._command: JointState = _WireCommand()
            state_class, on_state, wrench_class, on_wrench = (
                _RawJointState,
                self._on_raw_state,
                _RawWrenchStamped,
                self._on_raw_wrench,
            )
        else:
            self._command = JointState()
            self._command.name = list(self.joint_names)
            state_class, on_state, wrench_class, on_wrench = JointState, self._on_state, WrenchStamped, self._on_wrench
        self._pub = synchronous_publisher("/command", JointState)
        #: Fast path: /command's frames, named until the simulator's order is known to be the controller's,
        #: written to the subscribers' sockets, never waiting for one that does not read.
        self._command_frames = ros_wire.JointStateFrames(self.joint_names)
        self._command_topic = DirectTopic.of(self._pub) if self.fast_path else None
        self._sub_wrench = rospy.Subscriber(
            f"/{robot_name}/wrench", wrench_class, on_wrench, queue_size=1, tcp_nodelay=True
        )
        self._sub_state = rospy.Subscriber(
            f"/{robot_name}/joint_states", state_class, on_state, queue_size=1, tcp_nodelay=True
        )
        rospy.on_shutdown(self._on_ros_shutdown)

    def _on_ros_shutdown(self) -> None:
        """rospy's shutdown hook: stop the loop (flag, wake the waiter), release nothing yet."""
        self._release.stop()
        self._release_direct()

    # ------------------------------------------------------------------ plain path (genpy messages)
    def _on_wrench(self, msg: WrenchStamped) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        wrench = np.array([f.x, f.y, f.z, t.x, t.y, t.z])
        with self._cond:
            self._wrench = wrench
            self._wrench_time = msg.header.stamp.to_sec()
            self._cond.notify()

    def _joint_order(self, names: list[str]) -> np.ndarray:
        try:
            return np.array([names.index(n) for n in self.joint_names])
        except ValueError as exc:
            raise TransportError(f"joint state lacks a joint of the controller: {exc}") from exc

    def _learn_order(self, names: list[str]) -> None:
        """The order of a state's joints (raises TransportError when one of ours is missing)."""
        self._order = None if not names or list(names) == self.joint_names else self._joint_order(list(names))

    def _sample(self, time_s: float, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> JointStateSample:
        """A state in the controller's joint order (no effort: zeros)."""
        order = self._order
        if not len(tau):
            tau = np.zeros(len(self.joint_names))
        elif order is not None:
            tau = tau[order]
        if order is not None:
            q, qd = q[order], qd[order]
        return JointStateSample(time=time_s, q=q, qd=qd, tau=tau)

    def _on_state(self, msg: JointState) -> None:
        names = msg.name
        if self._names != names:
            self._learn_order(names)
            self._names = names
        q, qd = np.array(msg.position, dtype=float), np.array(msg.velocity, dtype=float)
        tau = np.array(msg.effort, dtype=float)
        stamp = msg.header.stamp
        if self._seq and stamp == self._stamp:
            return  # the same step again: a simulator repeats its state until the first command
        if self._robot_node is None:
            self._found_robot(publisher_node(msg))
        sample = self._sample(stamp.to_sec(), q, qd, tau)
        with self._cond:
            self._store(sample)
            self._stamp = stamp
            self._cond.notify()

    def _found_robot(self, node: str | None) -> None:
        """The node that publishes the joint states is known: with cpu:=auto, place the pair (its own thread)."""
        self._robot_node = node
        if node is not None and self._placement_wanted and self._placement is None and not self._release.stopping:
            self._placement = ros_pair_placement.PairPlacement(node)
            self._placement.start()

    def _store(self, sample: JointStateSample) -> None:
        """The newest state (lock held, or on the loop's thread while it reads directly)."""
        self._state = sample
        self._seq += 1

    # ------------------------------------------------------------------ fast path (wire format)
    def _decode_state(self, raw: bytes | bytearray) -> JointStateSample | None:
        """A wire-format joint state as a sample, the stamp kept for the next command; None: a repeat."""
        try:
            wire = self._decoder.decode(raw)
            if self._seq and (wire.secs, wire.nsecs) == self._stamp_wire:
                return None  # the same step again: a simulator repeats its state until the first command
            names = ros_wire.decode_names(wire.names) if self._names != wire.names else None
        except ros_wire.WireError as exc:
            raise TransportError(f"malformed joint state on /{self.robot_name}/joint_states: {exc}") from exc
        if names is not None:
            self._learn_order(names)
            self._names = wire.names
            named_alike = self._order is None and wire.names != ros_wire.NO_NAMES
            names_sent = () if named_alike else self.joint_names
            self._command_frames = ros_wire.JointStateFrames(names_sent, count=len(self.joint_names))
        self._stamp_wire = (wire.secs, wire.nsecs)
        return self._sample(ros_wire.stamp_to_sec(wire.secs, wire.nsecs), wire.position, wire.velocity, wire.effort)

    def _on_raw_state(self, msg: _RawJointState) -> None:
        """rospy's thread: the first state (or every one, without direct reads); then it hands over."""
        if self._state_direct is not None:
            rospy.logwarn_throttle(10.0, f"a second publisher of /{self.robot_name}/joint_states: ignored")
            return
        sample = self._decode_state(msg.raw)
        if sample is None:
            return
        if self._robot_node is None:  # rospy's first message: the direct reads after it have no connection header
            self._found_robot(publisher_node(msg))
        with self._cond:
            self._store(sample)
            handed = self._take_over("_state_direct", self._sub_state)
            self._cond.notify()
        if handed is not None:
            handed.park()

    def _on_raw_wrench(self, msg: _RawWrenchStamped) -> None:
        if self._wrench_direct is not None:
            return
        with self._cond:
            self._store_wrench(msg.raw)
            handed = self._take_over("_wrench_direct", self._sub_wrench)
            self._cond.notify()
        if handed is not None:
            handed.park()

    def _store_wrench(self, raw: bytes | bytearray) -> None:
        secs, nsecs, self._wrench = ros_wire.decode_wrench_stamped(raw)
        self._wrench_time = ros_wire.stamp_to_sec(secs, nsecs)

    def _take_over(self, slot: str, subscriber: rospy.Subscriber) -> DirectConnection | None:
        """The subscription's connection for the loop's thread (lock held); None when it stays with rospy."""
        if not self._direct_reads or self._release.stopping or getattr(self, slot) is not None:
            return None
        direct = DirectConnection.of(subscriber)
        setattr(self, slot, direct)
        if direct is not None:
            rospy.loginfo(f"{subscriber.resolved_name}: read by the control loop (fast path)")
        return direct

    def _release_direct(self) -> None:
        """Give the connections back to rospy's threads (idempotent)."""
        with self._cond:
            handed = [self._state_direct, self._wrench_direct]
            self._state_direct = self._wrench_direct = None
        for direct in handed:
            if direct is not None:
                direct.release()

    def _read(self, direct: DirectConnection, timeout: float) -> bytearray | None:
        """The newest message of a direct connection; back to rospy's thread if the publisher left."""
        try:
            return direct.newest(timeout, self.is_shutdown)
        except (ConnectionError, OSError) as exc:
            rospy.logwarn(f"{exc}: reading through rospy again")
            self._release_direct()
            return None

    def _next_state_direct(self, direct: DirectConnection, timeout: float) -> JointStateSample | None:
        """The next state off the socket; None when the connection went back to rospy."""
        deadline = time.monotonic() + timeout
        sample = None
        while sample is None:
            raw = self._read(direct, deadline - time.monotonic())
            if raw is None:
                if self.is_shutdown() and self._state is not None:
                    return self._state
                if self._state_direct is None:
                    return None
                raise TransportError(
                    f"no joint state on /{self.robot_name}/joint_states for {timeout:.1f} s: is the simulator running?"
                )
            sample = self._decode_state(raw)
        # No lock: once the connection is handed over only this thread stores states (rospy's thread of
        # the subscription is parked, and ignores a second publisher) until _release_direct, on this thread.
        self._store(sample)
        self._returned_seq = self._seq
        return sample

    def _wrench_direct_until(self, direct: DirectConnection, time_s: float, wait: float) -> None:
        """Read wrenches until the one stamped ``time_s`` (or newer) or ``wait`` s (wall) elapsed."""
        deadline = time.monotonic() + wait
        while self._wrench_time < time_s:
            raw = self._read(direct, deadline - time.monotonic())
            if raw is None:
                return
            self._store_wrench(raw)

    def _steady_step(self, direct: DirectConnection) -> JointStateSample | None:
        """The next step as the simulator sends it in lockstep, read in one pass; None: the general path reads it.

        Each step the simulator writes the wrench's frame, then the joint
        state's, then waits for the command: the loop finds one whole frame on
        each socket (``DirectConnection.whole_frame``). In the steady case the
        state has the learnt layout (``_StateDecoder.joint_values``), the
        controller's order and a new stamp, and the wrench the same stamp:
        both are decoded here, with the calls of the general path
        (``_next_state_direct``, ``_wrench_of``) left out. Any other frame is
        put back (``unread``) and the general path reads it; both give the
        same numbers (``tests/unit/test_ros_transport.py``, and the whole
        runs of ``tests/fault/test_lab_fast_path.py``).
        """
        wrenches = self._wrench_direct
        if wrenches is None or self._order is not None or not self._wrench_in_step:
            return None
        message = direct.whole_frame()
        if message is None:
            return None
        values = self._decoder.joint_values(message)
        if values is None or values[:2] == self._stamp_wire:
            direct.unread(message)
            return None
        secs, nsecs, (q, qd, tau) = values
        self._stamp_wire = (secs, nsecs)
        time_s = ros_wire.stamp_to_sec(secs, nsecs)
        # The wrench is the previous one until this step's is read (no array made for it).
        sample = JointStateSample(time_s, q, qd, tau, self._wrench)
        self._store(sample)  # no lock: see _next_state_direct
        self._returned_seq = self._seq
        frame = wrenches.whole_frame()
        if frame is not None:
            wrench_secs, wrench_nsecs, wrench = ros_wire.decode_wrench_stamped(frame)
            if (wrench_secs, wrench_nsecs) == (secs, nsecs):
                self._wrench, self._wrench_time = wrench, time_s
                sample.wrench = wrench
                return sample
            wrenches.unread(frame)
        sample.wrench = self._wrench_of(time_s)
        return sample

    # ------------------------------------------------------------------ the interface
    def wait_for_state(self, timeout: float) -> JointStateSample:
        direct = self._state_direct
        # The state rospy's thread delivered before it handed the connection over comes first.
        unread = self._seq > self._returned_seq
        state = None
        if direct is not None and not unread:
            steady = self._steady_step(direct)
            if steady is not None:
                return steady
            state = self._next_state_direct(direct, timeout)
        if state is None:
            state = self._wait_for_state_plain(timeout)
        state.wrench = self._wrench_of(state.time)
        return state

    def _wait_for_state_plain(self, timeout: float) -> JointStateSample:
        with self._cond:
            if not self._cond.wait_for(lambda: self._seq > self._returned_seq or self.is_shutdown(), timeout):
                raise TransportError(
                    f"no joint state on /{self.robot_name}/joint_states for {timeout:.1f} s: is the simulator running?"
                )
            if self._state is None:
                raise TransportError("shut down before the first joint state")
            self._returned_seq = self._seq
            return self._state

    def _wrench_of(self, time_s: float) -> np.ndarray:
        """The wrench of the step stamped ``time_s``.

        The simulator publishes it just before the joint state, on another
        connection: wait briefly for it (not at all when no wrench was ever
        received: a robot without the sensor), up to WRENCH_IN_STEP_WAIT once
        the wrenches have come with the stamps of the states.
        """
        if 0.0 <= self._wrench_time < time_s:
            wait = WRENCH_IN_STEP_WAIT if self._wrench_in_step else WRENCH_WAIT
            direct = self._wrench_direct
            if direct is not None:
                self._wrench_direct_until(direct, time_s, wait)
            else:
                with self._cond:
                    self._cond.wait_for(lambda: self._wrench_time >= time_s or self.is_shutdown(), wait)
        self._wrench_in_step = self._wrench_time == time_s
        return self._wrench

    def latest_state(self) -> JointStateSample | None:
        return self._state

    def send_command(self, q_des: np.ndarray, qd_des: np.ndarray, tau_ffwd: np.ndarray) -> None:
        """Publish one /command; dropped once shutting down (no exception from a closing node)."""
        if self._release.stopping:
            return
        if not self._connected:
            self._wait_for_subscriber()
        if self.fast_path:
            frames, (secs, nsecs) = self._command_frames, self._stamp_wire

            def frame(seq: int) -> bytes:
                return frames.frame(seq, secs, nsecs, q_des, qd_des, tau_ffwd)

            if self._command_topic is not None:
                self._command_topic.publish(frame)
                return
            self._command.frame = frame
        else:
            msg = self._command
            msg.header.stamp = self._stamp  # the stamp of the latest joint state, as received
            msg.position = q_des.tolist()
            msg.velocity = qd_des.tolist()
            msg.effort = tau_ffwd.tolist()
        self._pub.publish(self._command)

    def _wait_for_subscriber(self) -> None:
        """Before the first command: wait until the simulator is connected to /command.

        A command published before that connection is up is lost, and in
        lockstep the simulator would then wait for it. The simulator is the
        node that publishes the joint states: another subscriber of /command
        (rosbag, a test's recorder) may connect first and does not count.
        Before any joint state (the simulator's name unknown) any subscriber
        counts, and the check is made again at the next command.

        Raises:
            TransportError: the simulator did not connect within ``CONNECT_WAIT`` s.
        """
        node = self._robot_node
        deadline = time.monotonic() + CONNECT_WAIT
        while not is_connected_to(self._pub, node) and not self.is_shutdown():
            if time.monotonic() > deadline:
                raise TransportError(
                    f"{node or 'the simulator'} did not connect to /command within {CONNECT_WAIT:g} s: "
                    "is the simulator running?"
                )
            time.sleep(0.001)
        self._connected = node is not None

    def set_pids(self, *, kp: np.ndarray, kd: np.ndarray, ki: np.ndarray) -> bool:
        from ros_impedance_controller.msg import pid
        from ros_impedance_controller.srv import set_pids

        try:
            rospy.wait_for_service("/set_pids", timeout=10.0)
            proxy = rospy.ServiceProxy("/set_pids", set_pids)
            data = [
                pid(joint_name=name, p_value=float(p), i_value=float(i), d_value=float(d))
                for name, p, i, d in zip(self.joint_names, kp, ki, kd)
            ]
            return bool(proxy(data).ack)
        except (rospy.ROSException, rospy.ServiceException) as exc:
            rospy.logerr(f"/set_pids failed: {exc}")
            return False

    def push(self, request: WrenchRequest) -> bool:
        """Apply ``request`` through the simulator's ``/pybullet/apply_body_wrench``; False when refused."""
        from ros_impedance_controller.srv import ApplyBodyWrench

        try:
            rospy.wait_for_service("/pybullet/apply_body_wrench", timeout=5.0)
            response = rospy.ServiceProxy("/pybullet/apply_body_wrench", ApplyBodyWrench)(
                apply_body_wrench_request(request)
            )
        except (rospy.ROSException, rospy.ServiceException) as exc:
            rospy.logerr(f"/pybullet/apply_body_wrench failed: {exc}")
            return False
        if not response.success:
            rospy.logerr(f"/pybullet/apply_body_wrench refused: {response.status_message}")
        return bool(response.success)

    def is_shutdown(self) -> bool:
        return self._release.stopping or rospy.is_shutdown()

    def shutdown(self) -> None:
        """Stop and release the topics (idempotent); call it from the control loop's thread, after the loop."""
        self._release.stop()
        self._release_direct()
        if self._placement is not None:
            self._placement.stop()
        self._release.release((self._sub_state, self._sub_wrench, self._pub))
