"""ros_wire against genpy: the same bytes give the same numbers, the same fields the same bytes (no master)."""

from __future__ import annotations

import io
import math
import random
import struct

import numpy as np
import pytest

genpy = pytest.importorskip("genpy")
sensor_msgs = pytest.importorskip("sensor_msgs.msg")
geometry_msgs = pytest.importorskip("geometry_msgs.msg")
rospy_msg = pytest.importorskip("rospy.msg")

from ros_impedance_controller import ros_wire  # noqa: E402

ALPHABET = "abcdefghijklmnopqrstuvwxyz_0123456789/ éü→"


def _random_float(rng: random.Random) -> float:
    kind = rng.random()
    if kind < 0.05:
        return rng.choice([0.0, -0.0, math.inf, -math.inf, 5e-324, 1.7976931348623157e308])
    return rng.uniform(-1.0, 1.0) * 10.0 ** rng.randint(-300, 300)


def _random_joint_state(rng: random.Random) -> object:
    """Names of any length (none, empty strings, UTF-8), arrays of independent lengths (empty too)."""
    message = sensor_msgs.JointState()
    message.header.seq = rng.randrange(2**32)
    message.header.stamp = genpy.Time(rng.randrange(2**32), rng.randrange(10**9))
    message.header.frame_id = "".join(rng.choice(ALPHABET) for _ in range(rng.randint(0, 12)))
    message.name = ["".join(rng.choice(ALPHABET) for _ in range(rng.randint(0, 30))) for _ in range(rng.randint(0, 9))]
    message.position, message.velocity, message.effort = (
        [_random_float(rng) for _ in range(rng.randint(0, 9))] for _ in range(3)
    )
    return message


def _serialize(message: object) -> bytes:
    buff = io.BytesIO()
    message.serialize(buff)
    return buff.getvalue()


def test_joint_states_decode_as_genpy_reads_them() -> None:
    rng = random.Random(20)
    for _ in range(2000):
        raw = _serialize(_random_joint_state(rng))
        expected = sensor_msgs.JointState().deserialize(raw)
        wire = ros_wire.decode_joint_state(raw)
        assert (wire.secs, wire.nsecs) == (expected.header.stamp.secs, expected.header.stamp.nsecs)
        assert ros_wire.stamp_to_sec(wire.secs, wire.nsecs) == expected.header.stamp.to_sec()
        assert ros_wire.decode_names(wire.names) == expected.name
        assert ros_wire.encode_names(expected.name) == wire.names
        for ours, theirs in (
            (wire.position, expected.position),
            (wire.velocity, expected.velocity),
            (wire.effort, expected.effort),
        ):
            assert ours.tobytes() == struct.pack(f"<{len(theirs)}d", *theirs)  # bit for bit, -0.0 and inf too
            assert ours.flags.writeable
        names, *values = ros_wire.decode_joint_values(raw)
        assert names == wire.names
        for ours, theirs in zip(values, (expected.position, expected.velocity, expected.effort)):
            assert type(ours) is tuple and all(type(value) is float for value in ours)
            assert struct.pack(f"<{len(ours)}d", *ours) == struct.pack(f"<{len(theirs)}d", *theirs)


def test_names_that_are_not_utf8_decode_as_genpy_replaces_them() -> None:
    raw = _serialize(sensor_msgs.JointState(name=["ok"]))
    raw = raw.replace(b"ok", b"o\xff")
    assert (
        ros_wire.decode_names(ros_wire.decode_joint_state(raw).names) == sensor_msgs.JointState().deserialize(raw).name
    )


def test_commands_encode_as_genpy_writes_them() -> None:
    rng = random.Random(21)
    for _ in range(2000):
        message = _random_joint_state(rng)
        message.header.frame_id = ""
        n = rng.randint(0, 9)
        message.position, message.velocity, message.effort = ([_random_float(rng) for _ in range(n)] for _ in range(3))
        stamp = message.header.stamp
        ours = ros_wire.encode_joint_state(
            message.header.seq,
            stamp.secs,
            stamp.nsecs,
            ros_wire.encode_names(message.name),
            np.array(message.position),
            np.array(message.velocity),
            np.array(message.effort),
        )
        assert ours == _serialize(message)


def test_a_command_without_names_is_an_empty_name_list() -> None:
    ours = ros_wire.encode_joint_state(7, 3, 5, ros_wire.NO_NAMES, np.ones(2), np.zeros(2), np.full(2, -1.0))
    read = sensor_msgs.JointState().deserialize(ours)
    assert read.name == [] and list(read.position) == [1.0, 1.0] and list(read.effort) == [-1.0, -1.0]
    assert (read.header.seq, read.header.stamp.secs, read.header.stamp.nsecs, read.header.frame_id) == (7, 3, 5, "")


def test_wrenches_decode_as_genpy_reads_them() -> None:
    rng = random.Random(22)
    for _ in range(2000):
        message = geometry_msgs.WrenchStamped()
        message.header.seq = rng.randrange(2**32)
        message.header.stamp = genpy.Time(rng.randrange(2**32), rng.randrange(10**9))
        message.header.frame_id = "".join(rng.choice(ALPHABET) for _ in range(rng.randint(0, 20)))
        values = [_random_float(rng) for _ in range(6)]
        force, torque = message.wrench.force, message.wrench.torque
        force.x, force.y, force.z, torque.x, torque.y, torque.z = values
        raw = _serialize(message)
        expected = geometry_msgs.WrenchStamped().deserialize(raw)
        secs, nsecs, decoded = ros_wire.decode_wrench_stamped(raw)
        assert (secs, nsecs) == (expected.header.stamp.secs, expected.header.stamp.nsecs)
        f, t = expected.wrench.force, expected.wrench.torque
        assert struct.pack("<6d", *decoded) == struct.pack("<6d", f.x, f.y, f.z, t.x, t.y, t.z)


def _rospy_frame(seq: int, message: object) -> bytes:
    """What rospy writes on a connection: ``rospy.msg.serialize_message`` (length prefix, the header's seq)."""
    buff = io.BytesIO()
    rospy_msg.serialize_message(buff, seq, message)
    return buff.getvalue()


def test_frames_are_what_rospy_writes_on_a_connection() -> None:
    rng = random.Random(23)
    clock_msgs = pytest.importorskip("rosgraph_msgs.msg")
    for _ in range(1000):
        names = ["".join(rng.choice(ALPHABET) for _ in range(rng.randint(0, 30))) for _ in range(rng.randint(0, 9))]
        n = len(names)
        seq, secs, nsecs = rng.randrange(2**32), rng.randrange(2**32), rng.randrange(10**9)
        values = [np.array([_random_float(rng) for _ in range(n)]) for _ in range(3)]
        state = sensor_msgs.JointState(name=names, position=values[0].tolist(), velocity=values[1].tolist())
        state.effort = values[2].tolist()
        state.header.stamp = genpy.Time(secs, nsecs)
        assert ros_wire.JointStateFrames(names).frame(seq, secs, nsecs, *values) == _rospy_frame(seq, state)
        frame_id = "".join(rng.choice(ALPHABET) for _ in range(rng.randint(0, 20)))
        wrench = np.array([_random_float(rng) for _ in range(6)])
        message = geometry_msgs.WrenchStamped()
        message.header.stamp, message.header.frame_id = genpy.Time(secs, nsecs), frame_id
        force, torque = message.wrench.force, message.wrench.torque
        force.x, force.y, force.z, torque.x, torque.y, torque.z = wrench.tolist()
        assert ros_wire.WrenchStampedFrames(frame_id).frame(seq, secs, nsecs, wrench) == _rospy_frame(seq, message)
        clock = clock_msgs.Clock(clock=genpy.Time(secs, nsecs))
        assert ros_wire.clock_frame(secs, nsecs) == _rospy_frame(seq, clock)


def test_one_writer_gives_rospys_frame_every_time_and_keeps_none_of_them() -> None:
    """The writer reuses its frame: each result is rospy's bytes and stays so after later calls."""
    rng = random.Random(29)
    names = ["shoulder_pan_joint", "elbow_joint", "wrist_1_joint"]
    for writer_names in (names, ()):
        writer = ros_wire.JointStateFrames(writer_names, count=len(names))
        written = []
        for _ in range(200):
            seq, secs, nsecs = rng.randrange(2**32), rng.randrange(2**32), rng.randrange(10**9)
            values = [np.array([_random_float(rng) for _ in names]) for _ in range(3)]
            state = sensor_msgs.JointState(name=list(writer_names), position=values[0].tolist())
            state.velocity, state.effort = values[1].tolist(), values[2].tolist()
            state.header.stamp = genpy.Time(secs, nsecs)
            written.append((writer.frame(seq, secs, nsecs, *values), _rospy_frame(seq, state)))
        for ours, rospys in written:
            assert ours == rospys


def test_a_writer_without_names_needs_the_joint_count() -> None:
    with pytest.raises(ValueError, match="2 joint names for 3 joints"):
        ros_wire.JointStateFrames(["a", "b"], count=3)
    empty = sensor_msgs.JointState()
    empty.header.stamp = genpy.Time(2, 3)
    assert ros_wire.JointStateFrames((), count=0).frame(1, 2, 3, np.zeros(0), np.zeros(0), np.zeros(0)) == (
        _rospy_frame(1, empty)
    )


def test_a_frame_of_the_wrong_size_is_refused() -> None:
    with pytest.raises(ValueError, match="3 joints, got 3, 2 and 3 values"):
        ros_wire.JointStateFrames(["a", "b", "c"]).frame(1, 0, 0, np.zeros(3), np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="6 values, got 5"):
        ros_wire.WrenchStampedFrames("world").frame(1, 0, 0, np.zeros(5))


def test_malformed_bytes_are_refused_with_a_wire_error() -> None:
    raw = _serialize(_random_joint_state(random.Random(23)))
    for cut in range(len(raw)):
        for decode in (ros_wire.decode_joint_state, ros_wire.decode_joint_values):
            with pytest.raises(ros_wire.WireError):
                decode(raw[:cut])
    with pytest.raises(ros_wire.WireError, match="followed by"):
        ros_wire.decode_joint_state(raw + b"\0")
    wrench = _serialize(geometry_msgs.WrenchStamped())
    for cut in range(len(wrench)):
        with pytest.raises(ros_wire.WireError):
            ros_wire.decode_wrench_stamped(wrench[:cut])
    huge_count = raw[: 16 + struct.unpack_from("<I", raw, 12)[0]] + struct.pack("<I", 2**32 - 1)
    with pytest.raises(ros_wire.WireError):
        ros_wire.decode_joint_state(huge_count)
