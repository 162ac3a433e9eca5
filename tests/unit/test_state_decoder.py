"""The lab transport's joint-state decoder (layout learnt from the previous message) against genpy (no master)."""

from __future__ import annotations

import copy
import io
import random
import struct

import numpy as np
import pytest

genpy = pytest.importorskip("genpy")
sensor_msgs = pytest.importorskip("sensor_msgs.msg")

from base_controllers.transports.ros_transport import _StateDecoder  # noqa: E402
from ros_impedance_controller import ros_wire  # noqa: E402

ALPHABET = "abcdefghijklmnopqrstuvwxyz_0123456789/ éü→"


def _serialize(message: object) -> bytes:
    buff = io.BytesIO()
    message.serialize(buff)
    return buff.getvalue()


def _word(rng: random.Random, length: int) -> str:
    return "".join(rng.choice(ALPHABET) for _ in range(length))


def _values(rng: random.Random, count: int) -> list[float]:
    return [
        rng.choice([0.0, -0.0, float("inf")]) if rng.random() < 0.05 else rng.uniform(-1e3, 1e3) for _ in range(count)
    ]


def _random_joint_state(rng: random.Random) -> object:
    message = sensor_msgs.JointState()
    message.header.frame_id = _word(rng, rng.randint(0, 6))
    message.name = [_word(rng, rng.randint(0, 12)) for _ in range(rng.randint(0, 7))]
    message.position, message.velocity, message.effort = (_values(rng, rng.randint(0, 7)) for _ in range(3))
    return message


def _next_of(rng: random.Random, message: object) -> object:
    """The next message of a stream: mostly the same layout with new numbers; sometimes a layout change
    that keeps the length (the same-sized names or frame_id, counts moved between arrays) or not."""
    step = copy.deepcopy(message)
    step.header.seq = rng.randrange(2**32)
    step.header.stamp = genpy.Time(rng.randrange(2**32), rng.randrange(10**9))
    arrays = [len(step.position), len(step.velocity), len(step.effort)]
    kind = rng.random()
    if kind < 0.1 and step.name:
        i = rng.randrange(len(step.name))
        step.name[i] = _word(rng, len(step.name[i].encode()))[: len(step.name[i])]
    elif kind < 0.2 and step.header.frame_id:
        step.header.frame_id = _word(rng, len(step.header.frame_id))
    elif kind < 0.3:
        src, dst = rng.sample(range(3), 2)
        if arrays[src]:
            arrays[src] -= 1
            arrays[dst] += 1
    elif kind < 0.35:
        return _random_joint_state(rng)
    step.position, step.velocity, step.effort = (_values(rng, count) for count in arrays)
    return step


def _assert_as_genpy(wire: ros_wire.JointStateWire, raw: bytes) -> None:
    expected = sensor_msgs.JointState().deserialize(raw)
    assert (wire.secs, wire.nsecs) == (expected.header.stamp.secs, expected.header.stamp.nsecs)
    assert ros_wire.decode_names(wire.names) == expected.name
    for ours, theirs in (
        (wire.position, expected.position),
        (wire.velocity, expected.velocity),
        (wire.effort, expected.effort),
    ):
        assert ours.dtype == np.float64 and ours.flags.writeable
        assert ours.tobytes() == struct.pack(f"<{len(theirs)}d", *theirs)  # bit for bit


@pytest.mark.parametrize("as_bytearray", [True, False])
def test_a_stream_of_states_decodes_as_genpy_reads_each(as_bytearray: bool) -> None:
    rng = random.Random(15)
    for _ in range(40):
        decoder, message = _StateDecoder(), _random_joint_state(rng)
        for _ in range(50):
            raw = _serialize(message)
            _assert_as_genpy(decoder.decode(bytearray(raw) if as_bytearray else raw), raw)
            message = _next_of(rng, message)


def test_a_simulators_stream_one_value_per_joint_in_each_array_decodes_as_genpy() -> None:
    """The simulator's layout (three arrays of one count: read as the rows of one view), then a change of count."""
    rng = random.Random(17)
    for count in (0, 1, 6, 7):
        decoder, message = _StateDecoder(), _random_joint_state(rng)
        for step in range(60):
            n = count if step < 40 else count + 1
            message.position, message.velocity, message.effort = (_values(rng, n) for _ in range(3))
            message.header.stamp = genpy.Time(rng.randrange(2**32), rng.randrange(10**9))
            raw = _serialize(message)
            _assert_as_genpy(decoder.decode(bytearray(raw)), raw)
            _assert_as_genpy(decoder.decode(raw), raw)


def test_joint_values_are_the_decoded_arrays_in_an_aligned_array_of_their_own() -> None:
    """The transport's steady case: the same numbers as ``decode``, or None where the layout is not the learnt one."""
    rng = random.Random(18)
    given = 0

    def counts(state: object) -> list[int]:
        return [len(state.position), len(state.velocity), len(state.effort)]

    for _ in range(30):
        decoder, message = _StateDecoder(), _random_joint_state(rng)
        count = rng.randint(0, 7)
        message.position, message.velocity, message.effort = (_values(rng, count) for _ in range(3))
        decoder.decode(_serialize(message))
        for _ in range(40):
            following = _next_of(rng, message)
            raw = bytearray(_serialize(following))
            learnt = counts(message)
            steady = (
                following.header.frame_id == message.header.frame_id
                and following.name == message.name
                and counts(following) == learnt == [learnt[0]] * 3
                and learnt[0] > 0
            )
            values = decoder.joint_values(raw)
            assert (values is not None) == steady
            if values is not None:
                given += 1
                wire = ros_wire.decode_joint_state(raw)
                secs, nsecs, array = values
                assert (secs, nsecs) == (wire.secs, wire.nsecs)
                assert array.shape == (3, learnt[0]) and array.flags.aligned and array.flags.owndata
                assert not np.shares_memory(array, np.frombuffer(raw, np.uint8))
                for row, theirs in zip(array, (wire.position, wire.velocity, wire.effort)):
                    assert row.tobytes() == theirs.tobytes()
            decoder.decode(raw)  # learnt anew where the layout changed
            message = following
    assert given > 100  # the steady case is exercised


def test_the_arrays_of_a_bytearray_are_views_into_it_and_of_bytes_a_private_copy() -> None:
    raw = _serialize(sensor_msgs.JointState(position=[1.0, 2.0], velocity=[3.0], effort=[]))
    decoder = _StateDecoder()
    for _ in range(2):  # learnt, then reused
        data = bytearray(raw)
        wire = decoder.decode(data)
        assert wire.position.base is not None and np.shares_memory(wire.position, np.frombuffer(data, np.uint8))
        copied = decoder.decode(raw)
        copied.position[0] = 9.0  # writable, and not the caller's bytes
        assert sensor_msgs.JointState().deserialize(raw).position[0] == 1.0


def test_malformed_bytes_after_a_learnt_layout_are_refused_and_the_next_good_one_decodes() -> None:
    rng = random.Random(16)
    message = _random_joint_state(rng)
    message.position = _values(rng, 6)
    raw = _serialize(message)
    decoder = _StateDecoder()
    decoder.decode(raw)
    broken = [raw[:cut] for cut in range(len(raw))] + [raw + b"\0"]
    # the same length as the learnt one, but the first count says one float more: overruns
    first_count = 16 + len(message.header.frame_id.encode()) + len(ros_wire.encode_names(message.name))
    broken.append(raw[:first_count] + struct.pack("<I", 7) + raw[first_count + 4 :])
    for bad in broken:
        with pytest.raises(ros_wire.WireError):
            decoder.decode(bad)
        _assert_as_genpy(decoder.decode(raw), raw)
