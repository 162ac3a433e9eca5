"""RosTransport's joint-state callback: joints reordered by name into the controller's order (no master needed)."""

from __future__ import annotations

import io
import random
import socket
import struct
import threading
from collections.abc import Callable
from types import SimpleNamespace
from typing import ClassVar

import numpy as np
import pytest

rospy = pytest.importorskip("rospy")
sensor_msgs = pytest.importorskip("sensor_msgs.msg")

from base_controllers.transports import ros_transport  # noqa: E402
from base_controllers.transports.robot_transport import TransportError  # noqa: E402
from base_controllers.transports.ros_transport import RosTransport  # noqa: E402

NAMES = ["a", "b", "c"]


class _Publisher:
    """Stands in for rospy.Publisher and Subscriber: the transport is built without a master.

    ``publish`` serialises the message as rospy would and keeps what genpy reads back.
    """

    def __init__(self, *args: object, **kwargs: object) -> None:
        del args, kwargs
        self.sent: list = []
        self.impl = SimpleNamespace(connections=[])  # no publisher: nothing to read directly

    def publish(self, message: object) -> None:
        message.header.seq = len(self.sent)
        buff = io.BytesIO()
        message.serialize(buff)
        self.sent.append(sensor_msgs.JointState().deserialize(buff.getvalue()))

    def unregister(self) -> None:
        pass

    def get_num_connections(self) -> int:
        return 1  # the simulator is connected


@pytest.fixture(params=[False, True], ids=["plain", "fast"])
def transport(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> RosTransport:
    monkeypatch.setattr(rospy, "Publisher", _Publisher)
    monkeypatch.setattr(rospy, "Subscriber", _Publisher)
    monkeypatch.setattr(rospy, "on_shutdown", lambda hook: None)
    monkeypatch.setattr(rospy, "get_param", lambda name, default=None: default)
    return RosTransport(NAMES, "ur5", fast_path=request.param)


def _feed(transport: RosTransport, message: object) -> None:
    """Deliver a joint state as rospy's thread would, on the transport's path."""
    if not transport.fast_path:
        transport._on_state(message)
        return
    buff = io.BytesIO()
    message.serialize(buff)
    raw = ros_transport._RawJointState().deserialize(buff.getvalue())
    if hasattr(message, "_connection_header"):  # rospy sets it on each message it delivers
        raw._connection_header = message._connection_header
    transport._on_raw_state(raw)


def _state(names: list[str], position: list[float], effort: list[float], secs: int = 1) -> object:
    message = sensor_msgs.JointState(name=names, position=position, velocity=[10 * p for p in position], effort=effort)
    message.header.stamp = rospy.Time(secs, 500_000_000)
    return message


def test_states_in_any_joint_order_come_out_in_the_controllers(transport: RosTransport) -> None:
    cases = [
        (NAMES, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [4.0, 5.0, 6.0]),
        (["c", "a", "b"], [3.0, 1.0, 2.0], [6.0, 4.0, 5.0], [4.0, 5.0, 6.0]),
        (["c", "a", "b"], [3.0, 1.0, 2.0], [], [0.0, 0.0, 0.0]),
        (["b", "c", "a"], [2.0, 3.0, 1.0], [5.0, 6.0, 4.0], [4.0, 5.0, 6.0]),
        ([], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [4.0, 5.0, 6.0]),
    ]
    for k, (names, position, effort, tau) in enumerate(cases):
        _feed(transport, _state(names, position, effort, secs=k))
        sample = transport.wait_for_state(0.1)
        np.testing.assert_array_equal(sample.q, [1.0, 2.0, 3.0], err_msg=str(names))
        np.testing.assert_array_equal(sample.qd, [10.0, 20.0, 30.0], err_msg=str(names))
        np.testing.assert_array_equal(sample.tau, tau, err_msg=str(names))
        assert sample.time == k + 0.5


def test_a_state_without_a_controller_joint_is_refused_every_time(transport: RosTransport) -> None:
    for _ in range(2):
        with pytest.raises(TransportError, match="lacks a joint"):
            _feed(transport, _state(["a", "b", "x"], [1.0, 2.0, 3.0], []))
    _feed(transport, _state(NAMES, [1.0, 2.0, 3.0], []))
    np.testing.assert_array_equal(transport.wait_for_state(0.1).q, [1.0, 2.0, 3.0])


def test_a_command_carries_the_stamp_of_the_latest_state(transport: RosTransport) -> None:
    """Lockstep pairs the command of step k with its state: the command's stamp is that state's."""
    transport.send_command(np.zeros(3), np.zeros(3), np.zeros(3))  # before any state: time 0
    for secs in (3, 4):
        _feed(transport, _state(NAMES, [0.1, 0.2, 0.3], [1.0, 2.0, 3.0], secs=secs))
        transport.send_command(np.zeros(3), np.zeros(3), np.zeros(3))
    assert [message.header.stamp.to_sec() for message in transport._pub.sent] == [0.0, 3.5, 4.5]


SIMULATOR = "/ur5/ros_impedance_controller"


class _Connections:
    """rospy's publisher implementation, as far as connections go: the subscriber nodes connected so far.

    ``arrivals`` are the nodes that connect, one more at each query (the simulator may come after a recorder).
    """

    def __init__(self, arrivals: list[str]) -> None:
        self.connected: list[str] = []
        self._arrivals = list(arrivals)

    def has_connection(self, node: str) -> bool:
        if self._arrivals:
            self.connected.append(self._arrivals.pop(0))
        return node in self.connected


class _ConnectingPublisher(_Publisher):
    """A /command publisher whose subscribers connect one by one; each message records who was connected."""

    arrivals: ClassVar[list[str]] = []

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)
        self.impl = _Connections(self.arrivals)
        self.reached: list[list[str]] = []

    def publish(self, message: object) -> None:
        super().publish(message)
        self.reached.append(list(self.impl.connected))

    def get_num_connections(self) -> int:
        return len(self.impl.connected)


def _transport_seeing_the_simulator(monkeypatch: pytest.MonkeyPatch, fast_path: bool) -> RosTransport:
    """A transport whose /command subscribers connect as ``_ConnectingPublisher.arrivals`` say, fed one
    joint state from the simulator node (its connection header names it, as rospy's does)."""
    monkeypatch.setattr(rospy, "Publisher", _ConnectingPublisher)
    monkeypatch.setattr(rospy, "Subscriber", _Publisher)
    monkeypatch.setattr(rospy, "on_shutdown", lambda hook: None)
    monkeypatch.setattr(rospy, "get_param", lambda name, default=None: default)
    transport = RosTransport(NAMES, "ur5", fast_path=fast_path)
    state = _state(NAMES, [0.1, 0.2, 0.3], [1.0, 2.0, 3.0])
    state._connection_header = {"callerid": SIMULATOR, "topic": "/ur5/joint_states"}
    _feed(transport, state)
    return transport


@pytest.mark.parametrize(
    "arrivals",
    [
        [SIMULATOR],
        ["/record", SIMULATOR],
        ["/lab_restart_checker", "/record", "/rostopic_echo", SIMULATOR],
    ],
    ids=["simulator alone", "recorder first", "three others first"],
)
@pytest.mark.parametrize("fast_path", [False, True], ids=["plain", "fast"])
def test_the_first_command_waits_for_the_simulator_not_for_any_subscriber(
    monkeypatch: pytest.MonkeyPatch, arrivals: list[str], fast_path: bool
) -> None:
    """Whatever connects to /command first, the first command goes out once the simulator is connected.

    A recorder (rosbag, a test's checker) connected before the simulator made
    the connection count 1: the first command went out, the simulator never
    got it and, in lockstep, held the arm until the first /command forever.
    """
    monkeypatch.setattr(_ConnectingPublisher, "arrivals", arrivals)
    transport = _transport_seeing_the_simulator(monkeypatch, fast_path)
    transport.wait_for_state(0.1)
    for _ in range(3):
        transport.send_command(np.zeros(3), np.zeros(3), np.zeros(3))
    assert all(SIMULATOR in reached for reached in transport._pub.reached), transport._pub.reached
    assert len(transport._pub.reached) == 3


@pytest.mark.parametrize("fast_path", [False, True], ids=["plain", "fast"])
def test_a_simulator_that_never_connects_is_named(monkeypatch: pytest.MonkeyPatch, fast_path: bool) -> None:
    """Only a recorder on /command: the first command is not sent into the void; the error names the simulator."""
    monkeypatch.setattr(ros_transport, "CONNECT_WAIT", 0.0)
    monkeypatch.setattr(_ConnectingPublisher, "arrivals", ["/record"])
    transport = _transport_seeing_the_simulator(monkeypatch, fast_path)
    with pytest.raises(TransportError, match=f"{SIMULATOR} did not connect to /command"):
        transport.send_command(np.zeros(3), np.zeros(3), np.zeros(3))
    assert transport._pub.reached == []


def test_the_fast_path_names_the_joints_of_a_command_only_when_the_orders_differ(transport: RosTransport) -> None:
    """/command names are optional when in the simulator's order; the values are the same either way."""
    q, qd, tau = np.array([0.1, 0.2, 0.3]), np.array([1.0, 2.0, 3.0]), np.array([-1.0, -2.0, -3.0])
    for secs, names in enumerate((NAMES, ["c", "a", "b"], NAMES)):
        _feed(transport, _state(names, [0.0, 0.0, 0.0], [], secs=secs))
        transport.wait_for_state(0.1)
        transport.send_command(q, qd, tau)
        sent = transport._pub.sent[-1]
        expected_names = [] if transport.fast_path and names == NAMES else NAMES
        assert sent.name == expected_names
        assert (list(sent.position), list(sent.velocity), list(sent.effort)) == (q.tolist(), qd.tolist(), tau.tolist())


def test_a_malformed_joint_state_is_a_transport_error(transport: RosTransport) -> None:
    if not transport.fast_path:
        pytest.skip("genpy reads the messages of the plain path")
    with pytest.raises(TransportError, match="malformed"):
        transport._on_raw_state(ros_transport._RawJointState().deserialize(b"\x01\x02"))


def _wire(message: object) -> bytes:
    buff = io.BytesIO()
    message.serialize(buff)
    return struct.pack("<I", len(buff.getvalue())) + buff.getvalue()


def test_direct_reads_return_the_handed_over_state_first_then_read_the_socket(monkeypatch: pytest.MonkeyPatch) -> None:
    """rospy's thread delivers the first state and parks; the loop reads the rest off the socket, in order."""
    monkeypatch.setattr(rospy, "Publisher", _Publisher)
    monkeypatch.setattr(rospy, "on_shutdown", lambda hook: None)
    monkeypatch.setattr(rospy, "get_param", lambda name, default=None: default)
    ours, simulator = socket.socketpair()
    read_ahead = _wire(_state(NAMES, [0.2, 0.2, 0.2], [], secs=2))[:7]  # rospy had read part of the next one
    connection = SimpleNamespace(socket=ours, read_buff=io.BytesIO())
    connection.read_buff.write(read_ahead)
    subscriptions = []

    def subscriber(*args: object, **kwargs: object) -> _Publisher:
        sub = _Publisher()
        sub.impl.connections = [connection] if len(subscriptions) == 1 else []  # the joint states only
        sub.resolved_name = str(args[0])
        subscriptions.append(sub)
        return sub

    monkeypatch.setattr(rospy, "Subscriber", subscriber)
    transport = RosTransport(NAMES, "ur5", fast_path=True)
    first = _state(NAMES, [0.1, 0.1, 0.1], [], secs=1)
    first._connection_header = {"callerid": SIMULATOR}
    rospy_thread = threading.Thread(target=_feed, args=(transport, first), daemon=True)
    rospy_thread.start()
    handed_over = threading.Event()
    for _ in range(5000):
        if transport._state_direct is not None:
            handed_over.set()
            break
        handed_over.wait(0.001)
    assert handed_over.is_set(), "rospy's thread did not hand the connection over"
    assert transport.wait_for_state(5.0).time == 1.5  # delivered by rospy's thread before it handed over
    assert rospy_thread.is_alive()
    assert transport._robot_node == SIMULATOR  # from rospy's message: the direct reads have no connection header
    simulator.sendall(_wire(_state(NAMES, [0.2, 0.2, 0.2], [], secs=2))[7:])
    second = transport.wait_for_state(5.0)
    assert second.time == 2.5 and second.q.tolist() == [0.2, 0.2, 0.2]
    simulator.sendall(_wire(_state(NAMES, [0.4, 0.4, 0.4], [], secs=3)))
    simulator.sendall(_wire(_state(["c", "a", "b"], [0.3, 0.1, 0.2], [], secs=4)))
    newest = transport.wait_for_state(5.0)  # two arrived: the newest, as queue_size=1 gives
    assert newest.time == 4.5 and newest.q.tolist() == [0.1, 0.2, 0.3]
    with pytest.raises(TransportError, match="no joint state"):
        transport.wait_for_state(0.1)
    simulator.sendall(b"\x05\x00")  # half a length prefix: rospy's thread gets it back
    with pytest.raises(TransportError):
        transport.wait_for_state(0.1)
    transport.shutdown()
    rospy_thread.join(5.0)
    assert not rospy_thread.is_alive()
    assert connection.read_buff.getvalue() == b"\x05\x00"
    ours.close()
    simulator.close()


def _direct_transport(monkeypatch: pytest.MonkeyPatch, connections: list[list]) -> RosTransport:
    """A fast-path transport whose two subscriptions (the wrench's, then the joint state's) have these connections."""
    monkeypatch.setattr(rospy, "Publisher", _Publisher)
    monkeypatch.setattr(rospy, "on_shutdown", lambda hook: None)
    monkeypatch.setattr(rospy, "get_param", lambda name, default=None: default)
    subscriptions: list = []

    def subscriber(*args: object, **kwargs: object) -> _Publisher:
        sub = _Publisher()
        sub.impl.connections = connections[len(subscriptions)]
        sub.resolved_name = str(args[0])
        subscriptions.append(sub)
        return sub

    monkeypatch.setattr(rospy, "Subscriber", subscriber)
    return RosTransport(NAMES, "ur5", fast_path=True)


def _random_state(rng: random.Random, secs: int, names: list[str]) -> object:
    message = _state(names, [rng.uniform(-3, 3) for _ in names], [rng.uniform(-50, 50) for _ in names], secs)
    message.velocity = [rng.uniform(-1, 1) for _ in names]
    return message


def _handed_over(transport: RosTransport, slot: str, deliver: Callable[[], None]) -> threading.Thread:
    """rospy's thread delivering the first message of a subscription, which hands its connection over and parks."""
    thread = threading.Thread(target=deliver, daemon=True)
    thread.start()
    for _ in range(5000):
        if getattr(transport, slot) is not None:
            break
        threading.Event().wait(0.001)
    assert getattr(transport, slot) is not None, f"rospy's thread did not hand {slot} over"
    return thread


def _expect_sample(sample: object, message: object, names: list[str]) -> None:
    """``sample`` is genpy's numbers of ``message``, in the controller's order (``NAMES``)."""
    order = [names.index(n) for n in NAMES]
    assert sample.time == message.header.stamp.secs + 0.5
    for ours, theirs in ((sample.q, message.position), (sample.qd, message.velocity), (sample.tau, message.effort)):
        assert ours.tobytes() == struct.pack("<3d", *(theirs[i] for i in order))


def test_direct_reads_of_the_simulators_states_give_what_the_plain_path_gives(monkeypatch: pytest.MonkeyPatch) -> None:
    """States read directly without the wrench's connection (the general path): genpy's numbers, reordered."""
    ours, simulator = socket.socketpair()
    transport = _direct_transport(monkeypatch, [[], [SimpleNamespace(socket=ours, read_buff=io.BytesIO())]])
    rng = random.Random(31)
    first = _random_state(rng, 1, NAMES)
    first._connection_header = {"callerid": SIMULATOR}
    rospy_thread = _handed_over(transport, "_state_direct", lambda: _feed(transport, first))
    assert transport.wait_for_state(5.0).time == 1.5
    for secs in range(2, 200):
        names = ["c", "a", "b"] if 50 <= secs < 60 else NAMES  # another order for a while: reordered by name
        message = _random_state(rng, secs, names)
        simulator.sendall(_wire(message))
        if secs % 40 == 0:
            simulator.sendall(_wire(message))  # a repeat of the same step is no new step
        sample = transport.wait_for_state(5.0)
        _expect_sample(sample, message, names)
    with pytest.raises(TransportError, match="no joint state"):
        transport.wait_for_state(0.1)  # the last repeat was not handed out
    transport.shutdown()
    rospy_thread.join(5.0)
    ours.close()
    simulator.close()


def _wrench_wire(secs: int, force: float) -> bytes:
    message = pytest.importorskip("geometry_msgs.msg").WrenchStamped()
    message.header.stamp = rospy.Time(secs, 500_000_000)
    message.header.frame_id = "world"
    message.wrench.force.x, message.wrench.torque.z = force, -force
    return _wire(message)


def test_lockstep_steps_read_in_one_pass_give_what_the_general_path_gives(monkeypatch: pytest.MonkeyPatch) -> None:
    """Both connections read directly; the simulator's steps, and among them frames cut, doubled, late or unusual.

    Each sample must be genpy's numbers of the newest state, in the controller's order, with the wrench of its
    step: whether the steady step read it in one pass or the general path did (``_steady_step`` put it back).
    """
    monkeypatch.setattr(ros_transport, "WRENCH_IN_STEP_WAIT", 60.0)  # no wall-clock bound in the test
    sockets = [socket.socketpair(), socket.socketpair()]  # the wrench's, the joint state's
    transport = _direct_transport(
        monkeypatch, [[SimpleNamespace(socket=o, read_buff=io.BytesIO())] for o, _ in sockets]
    )
    wrench_sim, state_sim = (theirs for _, theirs in sockets)
    rng = random.Random(37)
    threads = [
        _handed_over(transport, "_wrench_direct", lambda: _feed_wrench(transport, 1, 1.0)),
        _handed_over(transport, "_state_direct", lambda: _feed(transport, _random_state(rng, 1, NAMES))),
    ]
    assert transport.wait_for_state(5.0).time == 1.5
    steady = 0
    real_steady = transport._steady_step

    def counting(direct: object) -> object:
        nonlocal steady
        sample = real_steady(direct)
        steady += sample is not None
        return sample

    monkeypatch.setattr(transport, "_steady_step", counting)
    for secs in range(2, 400):
        names = ["c", "a", "b"] if 100 <= secs < 110 else NAMES  # another order for a while
        message = _random_state(rng, secs, names)
        frame = _wire(message)
        kind = rng.random()
        if kind < 0.03:  # the wrench after the state (a late wrench thread)
            state_sim.sendall(frame)
            late = threading.Timer(0.01, wrench_sim.sendall, args=(_wrench_wire(secs, secs),))
            late.start()
        elif kind < 0.06:  # a stale wrench first, then the step's own
            wrench_sim.sendall(_wrench_wire(secs - 1, -1.0))
            wrench_sim.sendall(_wrench_wire(secs, secs))
            state_sim.sendall(frame)
        elif kind < 0.09:  # an older state, then this one, in one read
            wrench_sim.sendall(_wrench_wire(secs, secs))
            state_sim.sendall(_wire(_random_state(rng, secs, names)) + frame)
        elif kind < 0.12:  # the state in two pieces
            wrench_sim.sendall(_wrench_wire(secs, secs))
            cut = rng.randrange(1, len(frame))
            state_sim.sendall(frame[:cut])
            threading.Timer(0.01, state_sim.sendall, args=(frame[cut:],)).start()
        else:
            wrench_sim.sendall(_wrench_wire(secs, secs))
            state_sim.sendall(frame)
            if kind > 0.97:
                state_sim.sendall(frame)  # the same step again (a simulator repeats it): no new step
        sample = transport.wait_for_state(5.0)
        if kind < 0.03:
            late.join()
        _expect_sample(sample, message, names)
        assert sample.wrench.tolist() == [secs, 0.0, 0.0, 0.0, 0.0, -secs], f"step {secs}"
    assert 250 < steady < 398, f"{steady} steps read in one pass"  # about 330: a special frame every 8 steps
    transport.shutdown()
    for thread in threads:
        thread.join(5.0)
    for pair in sockets:
        for end in pair:
            end.close()


def test_a_repeated_state_is_not_a_new_step(transport: RosTransport) -> None:
    """A simulator repeats its first state until the first command: the repeat is not handed out again."""
    _feed(transport, _state(NAMES, [0.1, 0.2, 0.3], [], secs=1))
    assert transport.wait_for_state(0.1).time == 1.5
    _feed(transport, _state(NAMES, [0.1, 0.2, 0.3], [], secs=1))
    with pytest.raises(TransportError, match="no joint state"):
        transport.wait_for_state(0.05)
    _feed(transport, _state(NAMES, [0.4, 0.5, 0.6], [], secs=2))
    assert transport.wait_for_state(0.1).q.tolist() == [0.4, 0.5, 0.6]


@pytest.mark.parametrize("missing", ["socket", "read_buff"])
def test_a_connection_without_rospys_internals_stays_with_rospys_thread(
    monkeypatch: pytest.MonkeyPatch, missing: str
) -> None:
    """Direct reads rely on TCPROSTransport's ``socket`` and ``read_buff``: without either, rospy's thread reads on."""
    monkeypatch.setattr(rospy, "Publisher", _Publisher)
    monkeypatch.setattr(rospy, "on_shutdown", lambda hook: None)
    monkeypatch.setattr(rospy, "get_param", lambda name, default=None: default)
    ours, simulator = socket.socketpair()
    fields = {"socket": ours, "read_buff": io.BytesIO()}
    del fields[missing]
    connection = SimpleNamespace(**fields)

    def subscriber(*args: object, **kwargs: object) -> _Publisher:
        sub = _Publisher()
        sub.impl.connections = [connection]
        sub.resolved_name = str(args[0])
        return sub

    monkeypatch.setattr(rospy, "Subscriber", subscriber)
    transport = RosTransport(NAMES, "ur5", fast_path=True)
    for secs in (1, 2, 3):
        _feed(transport, _state(NAMES, [0.1 * secs] * 3, [], secs=secs))  # returns: no thread parks
        assert transport._state_direct is None
        assert transport.wait_for_state(0.1).time == secs + 0.5
    transport.shutdown()
    ours.close()
    simulator.close()


def _feed_wrench(transport: RosTransport, secs: int, force: float) -> None:
    """Deliver a wrench as rospy's wrench thread would, on the transport's path."""
    message = pytest.importorskip("geometry_msgs.msg").WrenchStamped()
    message.header.stamp = rospy.Time(secs, 500_000_000)
    message.wrench.force.x = force
    if not transport.fast_path:
        transport._on_wrench(message)
        return
    buff = io.BytesIO()
    message.serialize(buff)
    transport._on_raw_wrench(ros_transport._RawWrenchStamped().deserialize(buff.getvalue()))


def test_a_late_wrench_of_the_same_step_is_waited_for(transport: RosTransport, monkeypatch: pytest.MonkeyPatch) -> None:
    """Once wrenches have come with the states' stamps, a tick never takes the previous step's wrench.

    Under load rospy's wrench thread may deliver the wrench of step k after
    the joint state of step k: the whole-run comparison of the two paths
    parted when the transport waited only a few ms for it.
    """
    monkeypatch.setattr(ros_transport, "WRENCH_IN_STEP_WAIT", 60.0)  # no wall-clock bound in the test
    _feed_wrench(transport, 1, 1.0)
    _feed(transport, _state(NAMES, [0.1, 0.2, 0.3], [], secs=1))
    assert transport.wait_for_state(0.1).wrench[0] == 1.0
    _feed(transport, _state(NAMES, [0.1, 0.2, 0.3], [], secs=2))
    late = threading.Timer(0.05, _feed_wrench, args=(transport, 2, 2.0))
    late.start()
    state = transport.wait_for_state(0.1)
    late.join()
    assert state.time == 2.5 and state.wrench[0] == 2.0
