"""FrameOutbox and DirectTopic: frames to a subscriber that does not read never block the writer, and arrive whole.

The outbox against a scripted connection (how many bytes it takes at each
``send``) and against a real socket whose reader stops and then reads
again; DirectTopic against rospy's numbering and serialisation, with one
subscriber that reads and one that does not.
"""

from __future__ import annotations

import io
import random
import socket
import struct
import threading

import pytest
import rospy
import rospy.msg
from geometry_msgs.msg import Pose

from ros_impedance_controller import direct_topic
from ros_impedance_controller.direct_topic import DirectTopic
from ros_impedance_controller.frame_outbox import FrameOutbox

#: Hang detection only (a write that blocks never returns): far beyond what the writes take on a loaded machine.
HANG = 120.0


def _frame(index: int, size: int) -> bytes:
    """A TCPROS frame: its length, then ``size`` bytes that tell the frame's index."""
    body = struct.pack("<I", index) + bytes((index + k) % 251 for k in range(size - 4))
    return struct.pack("<I", len(body)) + body


def _frames_in(stream: bytes) -> list[bytes]:
    """The whole frames of ``stream``; fails on a torn last frame."""
    frames, offset = [], 0
    while offset < len(stream):
        (length,) = struct.unpack_from("<I", stream, offset)
        end = offset + 4 + length
        assert end <= len(stream), "a frame was cut"
        frames.append(stream[offset:end])
        offset = end
    return frames


class _ScriptedConnection:
    """A connection that takes, at each send, as many bytes as its script says (0: would block)."""

    def __init__(self, rng: random.Random) -> None:
        self.rng = rng
        self.received = bytearray()
        self.capacity = 0

    def send(self, data: memoryview) -> int:
        if self.capacity <= 0:
            raise BlockingIOError
        taken = min(len(data), self.capacity)
        self.received += data[:taken]
        self.capacity -= taken
        return taken


def test_every_frame_arrives_whole_or_not_at_all_in_order() -> None:
    rng = random.Random(7)
    connection = _ScriptedConnection(rng)
    outbox = FrameOutbox(connection.send)
    offered, accepted = [], []
    for index in range(5000):
        # Room for a few frames, a part of one, or nothing (a subscriber that lags), as the kernel gives it.
        connection.capacity = rng.choice([0, 0, rng.randrange(1, 60), rng.randrange(60, 2000), 10**6])
        frame = _frame(index, rng.randrange(4, 400))
        offered.append(frame)
        if outbox.offer(frame):
            accepted.append(frame)
    connection.capacity = 10**9
    assert outbox.flush() and outbox.pending == 0
    assert _frames_in(bytes(connection.received)) == accepted
    assert outbox.sent == len(accepted) and outbox.dropped == len(offered) - len(accepted)
    assert 0 < outbox.dropped < len(offered) // 2


def test_a_frame_is_dropped_only_while_an_earlier_one_is_unfinished() -> None:
    connection = _ScriptedConnection(random.Random(1))
    outbox = FrameOutbox(connection.send)
    connection.capacity = 6
    assert outbox.offer(_frame(0, 20)) and outbox.pending == 18
    assert not outbox.offer(_frame(1, 20)) and outbox.dropped == 1  # the connection takes nothing now
    connection.capacity = 18 + 24
    assert outbox.offer(_frame(2, 20)) and outbox.pending == 0
    assert _frames_in(bytes(connection.received)) == [_frame(0, 20), _frame(2, 20)]


def test_an_error_other_than_a_full_buffer_is_the_callers() -> None:
    def closed(data: memoryview) -> int:
        raise BrokenPipeError(32, "Broken pipe")

    with pytest.raises(BrokenPipeError):
        FrameOutbox(closed).offer(_frame(0, 8))


def _drain(sock: socket.socket) -> bytes:
    data = bytearray()
    sock.setblocking(False)
    while True:
        try:
            chunk = sock.recv(1 << 16)
        except BlockingIOError:
            return bytes(data)
        if not chunk:
            return bytes(data)
        data += chunk


def test_a_socket_whose_reader_stopped_never_blocks_the_writer() -> None:
    """10,000 frames to a reader that reads nothing: the writer goes on; once it reads, whole frames in order."""
    writer, reader = socket.socketpair()
    writer.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)
    outbox = FrameOutbox(lambda data: writer.send(data, socket.MSG_DONTWAIT))
    frames = [_frame(i, 300) for i in range(10_000)]
    accepted: list[bytes] = []

    def write() -> None:
        accepted.extend(frame for frame in frames if outbox.offer(frame))

    thread = threading.Thread(target=write, daemon=True)
    thread.start()
    thread.join(HANG)
    assert not thread.is_alive(), "the writer blocked on a subscriber that does not read"
    assert outbox.dropped > 9000
    received = _drain(reader)
    assert outbox.flush()
    received += _drain(reader)
    late = _frame(10_000, 300)
    assert outbox.offer(late)
    received += _drain(reader)
    assert _frames_in(received) == [*accepted, late]
    writer.close()
    reader.close()


class _Connection:
    """rospy's TCPROSTransport as DirectTopic uses it: its socket, name, state and close."""

    def __init__(self, name: str) -> None:
        self.socket, self.peer = socket.socketpair()
        self.socket.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)
        self.endpoint_id = name
        self.done = False
        self.stat_bytes = 0
        self.stat_num_msg = 0

    def close(self) -> None:
        self.done = True
        self.socket.close()


class _PublisherImpl:
    def __init__(self, connections: list) -> None:
        self.seq = 0
        self.connections = connections


class _Publisher:
    resolved_name = "/ur5/ee_pose"

    def __init__(self, connections: list) -> None:
        self.impl = _PublisherImpl(connections)


def _rospy_frame(seq: int, message: Pose) -> bytes:
    buff = io.BytesIO()
    rospy.msg.serialize_message(buff, seq, message)
    return buff.getvalue()


def test_a_subscriber_that_does_not_read_costs_the_others_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    """One subscriber reads, one does not: the first gets every message as rospy frames it; the other is named."""
    warnings: list[str] = []
    monkeypatch.setattr(direct_topic.rospy, "logwarn", warnings.append)
    reading, lagging = _Connection("/plot"), _Connection("/paused_echo")
    publisher = _Publisher([reading, lagging])
    topic = DirectTopic.of(publisher)
    assert topic is not None
    received = bytearray()
    messages = []
    for i in range(3000):
        message = Pose()
        message.position.x, message.orientation.w = 0.001 * i, 1.0
        messages.append(message)
        topic.publish_message(message)
        received += _drain(reading.peer)
    assert publisher.impl.seq == 3000
    assert _frames_in(bytes(received)) == [_rospy_frame(i + 1, m) for i, m in enumerate(messages)]
    assert reading.stat_num_msg == 3000 and reading.stat_bytes == len(received)
    assert topic.dropped > 2000 and not lagging.done
    assert len(warnings) == 1 and "/ur5/ee_pose: /paused_echo is not reading" in warnings[0]


def test_a_closed_subscriber_is_closed_and_the_others_still_get_the_message() -> None:
    reading, gone = _Connection("/plot"), _Connection("/gone")
    gone.peer.close()
    topic = DirectTopic.of(_Publisher([gone, reading]))
    assert topic is not None
    topic.publish(lambda seq: _frame(seq, 16))
    topic.publish(lambda seq: _frame(seq, 16))
    assert gone.done
    assert _frames_in(_drain(reading.peer)) == [_frame(1, 16), _frame(2, 16)]


def test_without_rospys_attributes_there_is_no_direct_topic() -> None:
    class _Other:
        impl = None

    assert DirectTopic.of(_Other()) is None  # type: ignore[arg-type]
