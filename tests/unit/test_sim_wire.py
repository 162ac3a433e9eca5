"""The simulator node's fast path (wire-format messages) against genpy's path: bit for bit.

Published states: random states published by a ``StatePublisher`` on each
path give the same bytes on every topic. Received commands: random commands (every joint in order, reordered, some, none named, unknown
or repeated names, missing and wrongly sized vectors, non-finite values)
go as bytes through both of the node's handlers, then through a
``CommandSource`` each: every merged command is the same to the bit, every
refusal the same refusal (no master needed).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import io
import math
import queue
import random
import socket
import struct
import threading
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

rospy = pytest.importorskip("rospy")

genpy = pytest.importorskip("genpy")
sensor_msgs = pytest.importorskip("sensor_msgs.msg")

from ros_impedance_controller.joint_command import CommandError, CommandSource, JointCommand  # noqa: E402
from ros_impedance_controller.sim_state import SimState  # noqa: E402

NODE = Path(__file__).resolve().parents[2] / "ros_impedance_controller" / "scripts" / "ros_impedance_controller_node.py"
JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]


@pytest.fixture(scope="module")
def node_module() -> object:
    spec = importlib.util.spec_from_file_location("ros_impedance_controller_node", NODE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _value(rng: random.Random) -> float:
    if rng.random() < 0.02:
        return rng.choice([math.nan, math.inf, -math.inf, -0.0, 1e308])
    return rng.uniform(-3.0, 3.0)


def _names(rng: random.Random) -> list[str]:
    kind = rng.random()
    if kind < 0.4:
        return list(JOINTS)
    if kind < 0.6:
        return []
    if kind < 0.75:
        return rng.sample(JOINTS, len(JOINTS))
    if kind < 0.9:
        return rng.sample(JOINTS, rng.randint(1, 5))
    return rng.choice([["elbow_joint", "elbow_joint"], ["gripper"], [*JOINTS[:5], "wrist_3"]])


def _command(rng: random.Random) -> bytes:
    names = _names(rng)
    count = len(names) or len(JOINTS)

    def vector(optional: bool) -> list[float]:
        size = rng.choice([count] * 8 + ([0] if optional else []) + [count + 1, max(count - 1, 0)])
        return [_value(rng) for _ in range(size)]

    message = sensor_msgs.JointState(name=names, position=vector(False), velocity=vector(True), effort=vector(True))
    message.header.stamp = genpy.Time(rng.randrange(100), rng.randrange(10**9))
    buff = io.BytesIO()
    message.serialize(buff)
    return buff.getvalue()


def _bare_node(node_module: object, connections: list | None = None) -> object:
    """A SimulatorNode with only what its /command handlers use; ``connections``: its subscription's."""
    node = object.__new__(node_module.SimulatorNode)
    node._wire_names, node._names = node_module.ros_wire.NO_NAMES, []
    node._lock = threading.Condition()
    node._direct_command = None
    node._command_sub = SimpleNamespace(impl=SimpleNamespace(connections=list(connections or [])))
    return node


def _handled(node_module: object, handler: str, raw: bytes, node: object) -> tuple:
    """The fields a handler of the node merges (what it gives ``CommandSource.accept``)."""
    calls: list[tuple] = []
    node._merge_command = lambda message, *fields: calls.append(fields)
    if handler == "wire":
        node._on_wire_command(node_module._WireCommand().deserialize(raw))
    else:
        node._on_command(sensor_msgs.JointState().deserialize(raw))
    (fields,) = calls
    return fields


def _outcome(source: CommandSource, fields: tuple) -> tuple:
    """What merging ``fields`` (the stamp in ns, then what ``CommandSource.accept`` takes) gives: the stamp too."""
    command_ns, *accepted = fields
    try:
        resumed = source.accept(*accepted)
    except CommandError as exc:
        return ("refused", command_ns, exc.reason, exc.field, str(exc))
    command = source.command
    return (
        "merged",
        command_ns,
        resumed,
        command.q_des.tobytes(),
        command.qd_des.tobytes(),
        command.tau_ffwd.tobytes(),
    )


def test_the_wire_path_merges_the_commands_of_genpys_path_bit_for_bit(node_module: object) -> None:
    rng = random.Random(2020)
    nodes = {handler: _bare_node(node_module) for handler in ("wire", "genpy")}
    initial = JointCommand.hold(np.linspace(-1.0, 1.0, len(JOINTS)))
    sources = {handler: CommandSource(JOINTS, initial, 1.0, clock=lambda: 0.0) for handler in nodes}
    kinds = set()
    for k in range(3000):
        raw = _command(rng)
        outcomes = {
            handler: _outcome(sources[handler], _handled(node_module, handler, raw, node))
            for handler, node in nodes.items()
        }
        assert outcomes["wire"] == outcomes["genpy"], f"command {k}"
        kinds.add(outcomes["wire"][0] if outcomes["wire"][0] == "merged" else outcomes["wire"][2])
    assert kinds == {"merged", *CommandError.REASONS}


def test_bytes_that_are_not_a_joint_state_are_dropped_as_genpy_drops_them(
    node_module: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    logged: list[str] = []
    monkeypatch.setattr(node_module.rospy, "logerr_throttle", lambda period, text: logged.append(text))
    node = _bare_node(node_module)
    calls: list[tuple] = []
    node._merge_command = lambda message, *fields: calls.append(fields)
    raw = _command(random.Random(1))
    for cut in (0, 3, 17, len(raw) - 1):
        with pytest.raises(genpy.DeserializationError):
            sensor_msgs.JointState().deserialize(raw[:cut])
        node._on_wire_command(node_module._WireCommand().deserialize(raw[:cut]))
    assert calls == []
    assert len(logged) == 4 and all("/command dropped, not a sensor_msgs/JointState" in text for text in logged)


def test_commands_read_off_the_socket_merge_as_rospys_deliveries_do(
    node_module: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Fast path: after the first /command, rospy's receiving thread reads the next ones off the socket itself.

    Random commands (malformed ones too), one at a time, merge exactly as
    the same handler merges them delivered by rospy (repr: NaN and -0.0 too), each with the first message's connection
    header; the bytes read ahead by rospy come first; when the publisher
    closes, the thread returns to rospy's loop with the partial frame it read ahead.
    """
    monkeypatch.setattr(node_module.rospy, "is_shutdown", lambda: False)
    monkeypatch.setattr(node_module.rospy, "logerr_throttle", lambda period, text: None)
    rng = random.Random(7)
    raws = [_command(rng) for _ in range(400)]
    raws[50] = raws[50][: len(raws[50]) // 2]  # a malformed one: dropped, the next ones still read
    frames = [struct.pack("<I", len(raw)) + raw for raw in raws]
    ours, controller = socket.socketpair()
    connection = SimpleNamespace(socket=ours, read_buff=io.BytesIO())
    connection.read_buff.write(frames[1][:5])  # rospy had read part of the second command
    node = _bare_node(node_module, [connection])
    merged: queue.Queue = queue.Queue()
    node._merge_command = lambda header, *fields: merged.put((header, fields))
    header = {"callerid": "/L8_admittance", "topic": "/command"}
    first = node_module._WireCommand().deserialize(raws[0])
    first._connection_header = header
    rospy_thread = threading.Thread(target=node._on_wire_command, args=(first,), daemon=True)
    rospy_thread.start()
    reference = _bare_node(node_module)
    for k, frame in enumerate(frames):
        if k >= 1:
            controller.sendall(frame[5:] if k == 1 else frame)
        if k == 50:
            continue
        got_header, fields = merged.get(timeout=10.0)
        assert got_header is header
        assert repr(fields) == repr(_handled(node_module, "wire", raws[k], reference)), f"command {k}"
    assert node._direct_command is not None and rospy_thread.is_alive()
    controller.sendall(frames[0][:3])
    controller.close()
    rospy_thread.join(10.0)
    assert not rospy_thread.is_alive(), "the thread did not return to rospy's loop when the publisher left"
    assert node._direct_command is None and merged.empty()
    assert connection.read_buff.getvalue() == frames[0][:3]
    ours.close()


def test_a_second_publisher_of_command_stays_with_rospys_reading(node_module: object) -> None:
    """Direct reads take one connection at a time, and only while the subscription has exactly one."""
    ours, controller = socket.socketpair()
    connections = [SimpleNamespace(socket=ours, read_buff=io.BytesIO()) for _ in range(2)]
    node = _bare_node(node_module, connections)
    merged: list[tuple] = []
    node._merge_command = lambda header, *fields: merged.append(fields)
    node._on_wire_command(node_module._WireCommand().deserialize(_command(random.Random(3))))  # returns at once
    assert len(merged) == 1 and node._direct_command is None
    ours.close()
    controller.close()


class _Wire:
    """Stands in for the node's publishers: what rospy would write, per topic."""

    def __init__(self) -> None:
        self.sent: dict[str, list[bytes]] = {}

    def publisher(self, topic: str, message_class: type, listener: object = None) -> object:
        sent = self.sent.setdefault(topic, [])

        class _Publisher:
            def publish(self, message: object) -> None:
                buff = io.BytesIO()
                rospy.msg.serialize_message(buff, len(sent) + 1, message)
                sent.append(buff.getvalue())

        return _Publisher()


def test_published_states_are_genpys_bytes(node_module: object, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = random.Random(2021)
    wires = {fast: _Wire() for fast in (True, False)}
    publishers = {}
    for fast, wire in wires.items():
        monkeypatch.setattr(node_module, "synchronous_publisher", wire.publisher)
        publishers[fast] = node_module.StatePublisher("ur5", tuple(JOINTS), None, fast_path=fast)
    for _ in range(500):
        state = SimState(
            time=rng.uniform(0.0, 4e3),
            q=np.array([_value(rng) for _ in JOINTS]),
            qd=np.array([_value(rng) for _ in JOINTS]),
            tau=np.array([_value(rng) for _ in JOINTS]),
            wrench=np.array([_value(rng) for _ in range(6)]),
        )
        for publisher in publishers.values():
            publisher.publish(state)
    assert set(wires[True].sent) == {"/clock", "/ur5/wrench", "/ur5/joint_states"}
    for topic, sent in wires[False].sent.items():
        assert len(sent) == 500 and wires[True].sent[topic] == sent, topic


class _Connection:
    """A subscriber's TCPROS connection as the publishers write it: the frames it received."""

    def __init__(self, fails: bool = False) -> None:
        self.frames: list[bytes] = []
        self.fails = fails
        self.closed = False

    def write_data(self, data: bytes) -> None:
        if self.fails:
            raise rospy.exceptions.TransportTerminated("connection closed")
        self.frames.append(data)

    def close(self) -> None:
        self.closed = True


class _RospyTopic:
    """rospy's Publisher and its implementation as far as the node uses them: the numbering, the connections."""

    def __init__(self, topic: str, message_class: type, listener: object = None) -> None:
        self.impl = self
        self.seq = 0
        self.connections = [_Connection()]

    def publish(self, message: object) -> None:
        if not self.connections:  # rospy neither counts nor writes a message nobody subscribes to
            return
        self.seq += 1
        buff = io.BytesIO()
        rospy.msg.serialize_message(buff, self.seq, message)
        for connection in self.connections:
            connection.write_data(buff.getvalue())


def _random_state(rng: random.Random) -> SimState:
    return SimState(
        time=rng.uniform(0.0, 4e3),
        q=np.array([_value(rng) for _ in JOINTS]),
        qd=np.array([_value(rng) for _ in JOINTS]),
        tau=np.array([_value(rng) for _ in JOINTS]),
        wrench=np.array([_value(rng) for _ in range(6)]),
    )


def test_states_written_to_the_connections_are_rospys_frames(
    node_module: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The fast path writes each subscriber's connection itself: the frames rospy writes, numbered as rospy does."""
    monkeypatch.setattr(node_module, "synchronous_publisher", _RospyTopic)
    monkeypatch.setattr(rospy, "is_shutdown", lambda: False)
    rng = random.Random(2022)
    publishers = {
        fast: node_module.StatePublisher("ur5", tuple(JOINTS), None, fast_path=fast) for fast in (True, False)
    }
    assert publishers[True]._direct is not None and publishers[False]._direct is None
    subscribers = {path: publisher._clock_pub.connections.pop() for path, publisher in publishers.items()}
    for step in range(300):
        state = _random_state(rng)
        for path, publisher in publishers.items():
            if step == 10:  # a greeting, through rospy's publish, counts in the same numbering
                publisher._state_pub.publish(sensor_msgs.JointState(name=list(JOINTS)))
            if step == 20:  # /clock's first subscriber: the steps before were not counted
                publisher._clock_pub.connections.append(subscribers[path])
            publisher.publish(state)
    for name in ("_wrench_pub", "_state_pub", "_clock_pub"):
        fast, plain = (getattr(publishers[path], name) for path in (True, False))
        assert fast.seq == plain.seq == {"_state_pub": 301, "_clock_pub": 280}.get(name, 300)
        assert fast.connections[0].frames == plain.connections[0].frames, name


def test_a_connection_that_fails_is_closed_and_the_others_still_get_the_state(
    node_module: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(node_module, "synchronous_publisher", _RospyTopic)
    monkeypatch.setattr(rospy, "is_shutdown", lambda: False)
    publisher = node_module.StatePublisher("ur5", tuple(JOINTS), None, fast_path=True)
    broken, good = _Connection(fails=True), _Connection()
    publisher._state_pub.connections = [broken, good]
    publisher.publish(_random_state(random.Random(3)))
    assert broken.closed and len(good.frames) == 1 and not good.closed


def test_without_rospys_numbering_the_fast_path_publishes_through_rospy(
    node_module: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A rospy whose publisher lacks ``seq`` (or ``connections``): rospy's publish, the same frames."""

    class _OtherRospy(_RospyTopic):
        def __init__(self, *args: object, **kwargs: object) -> None:
            super().__init__(*args, **kwargs)
            self.impl = None

    monkeypatch.setattr(rospy, "is_shutdown", lambda: False)
    frames = {}
    for kind in (_RospyTopic, _OtherRospy):
        monkeypatch.setattr(node_module, "synchronous_publisher", kind)
        publisher = node_module.StatePublisher("ur5", tuple(JOINTS), None, fast_path=True)
        assert (publisher._direct is None) == (kind is _OtherRospy)
        rng = random.Random(5)
        for _ in range(20):
            publisher.publish(_random_state(rng))
        frames[kind] = [
            getattr(publisher, name).connections[0].frames for name in ("_wrench_pub", "_state_pub", "_clock_pub")
        ]
    assert frames[_RospyTopic] == frames[_OtherRospy]


def test_the_clock_limit_holds_back_clock_only_and_the_newest_goes_out_when_flushed(
    node_module: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Four steps a wall millisecond against 1000 /clock a second: every state, the rate of /clock, the same on both paths.

    The /clock frames are the stamps of the steps the limit let through, in
    order; once the simulator waits, ``flush_clock`` sends the newest step's
    time, and a second flush sends nothing.
    """
    from ros_impedance_controller.clock_rate import ClockRateLimit

    monkeypatch.setattr(node_module, "synchronous_publisher", _RospyTopic)
    monkeypatch.setattr(rospy, "is_shutdown", lambda: False)
    wall = [0.0]
    publishers = {
        fast: node_module.StatePublisher(
            "ur5", tuple(JOINTS), None, fast_path=fast, clock_limit=ClockRateLimit(1000.0, 20, clock=lambda: wall[0])
        )
        for fast in (True, False)
    }
    rng = random.Random(11)
    states = [dataclasses.replace(_random_state(rng), time=0.001 * (k + 1)) for k in range(400)]
    for state in states:
        wall[0] += 0.00025
        for publisher in publishers.values():
            publisher.publish(state)
    for publisher in publishers.values():
        assert publisher.clock_pending
        publisher.flush_clock()
        assert not publisher.clock_pending
        publisher.flush_clock()
    for path, publisher in publishers.items():
        assert len(publisher._state_pub.connections[0].frames) == 400, path
        assert len(publisher._wrench_pub.connections[0].frames) == 400, path
        clocks = [genpy_clock(frame) for frame in publisher._clock_pub.connections[0].frames]
        # 0.1 s of wall time at 1000/s plus the burst of 20, then the flush.
        assert 100 + 20 - 1 <= len(clocks) - 1 <= 100 + 20, path
        assert clocks == sorted(set(clocks)), "in order, none twice"
        assert clocks[-1] == round(states[-1].time * 1e9), "the flush sends the newest step's time"
        assert set(clocks) <= {round(state.time * 1e9) for state in states}
    fast, plain = (publishers[path]._clock_pub.connections[0].frames for path in (True, False))
    assert fast == plain


def genpy_clock(frame: bytes) -> int:
    """The time of a TCPROS frame of rosgraph_msgs/Clock, ns (genpy's reading)."""
    from rosgraph_msgs.msg import Clock

    message = Clock()
    message.deserialize(frame[4:])
    return message.clock.to_nsec()
