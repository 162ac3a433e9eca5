"""DirectConnection on a socket pair: what arrives, however it is cut, gives the newest whole message (no rospy)."""

from __future__ import annotations

import io
import random
import socket
import struct
from collections.abc import Iterator
from types import SimpleNamespace

import pytest

from ros_impedance_controller.direct_connection import DirectConnection


def _frame(message: bytes) -> bytes:
    return struct.pack("<I", len(message)) + message


@pytest.fixture
def pair() -> Iterator[tuple[socket.socket, socket.socket]]:
    ours, theirs = socket.socketpair()
    yield ours, theirs
    ours.close()
    theirs.close()


def _connection(ours: socket.socket, read_ahead: bytes = b"") -> DirectConnection:
    read_buff = io.BytesIO()
    read_buff.write(read_ahead)
    return DirectConnection(SimpleNamespace(socket=ours, read_buff=read_buff))


def _never() -> bool:
    return False


def test_one_whole_message_a_read_comes_out_as_sent(pair: tuple[socket.socket, socket.socket]) -> None:
    ours, theirs = pair
    direct = _connection(ours)
    for message in (b"\x01" * 300, b"", b"abc", bytes(range(256)) * 3):
        theirs.sendall(_frame(message))
        got = direct.newest(1.0, _never)
        assert got == message and isinstance(got, bytearray)
    theirs.sendall(_frame(b"kept"))
    kept = direct.newest(1.0, _never)  # the caller's own: a later read does not change it
    theirs.sendall(_frame(b"next"))
    assert direct.newest(1.0, _never) == b"next" and kept == b"kept"


def test_messages_cut_anywhere_give_the_newest_whole_one(pair: tuple[socket.socket, socket.socket]) -> None:
    """A stream of frames sent in random pieces: each read gives the newest message complete so far."""
    ours, theirs = pair
    rng = random.Random(5)
    messages = [bytes(rng.randrange(256) for _ in range(rng.randint(0, 200))) for _ in range(300)]
    stream = b"".join(_frame(m) for m in messages)
    ends, total = [], 0
    for m in messages:
        total += 4 + len(m)
        ends.append(total)
    direct = _connection(ours, read_ahead=stream[:3])  # rospy had read part of the first length
    sent = 3
    while sent < len(stream):
        piece = rng.randint(1, 400)
        theirs.sendall(stream[sent : sent + piece])
        sent = min(sent + piece, len(stream))
        complete = [k for k, end in enumerate(ends) if end <= sent]
        got = direct.newest(0.01, _never)
        if not complete or got is None:
            continue  # nothing whole yet, or the newest was already taken
        assert got == messages[complete[-1]]


def test_the_read_ahead_comes_first(pair: tuple[socket.socket, socket.socket]) -> None:
    ours, theirs = pair
    direct = _connection(ours, read_ahead=_frame(b"old") + _frame(b"ahead"))
    assert direct.newest(1.0, _never) == b"ahead"
    theirs.sendall(_frame(b"then"))
    assert direct.newest(1.0, _never) == b"then"


def test_a_timeout_a_stop_and_a_closed_publisher(pair: tuple[socket.socket, socket.socket]) -> None:
    ours, theirs = pair
    direct = _connection(ours)
    assert direct.newest(0.01, _never) is None
    assert direct.newest(10.0, lambda: True) is None
    theirs.sendall(_frame(b"last")[:5])
    theirs.close()
    with pytest.raises(ConnectionError, match="closed the connection"):
        direct.newest(1.0, _never)


def test_a_whole_frame_is_the_message_of_exactly_one_frame_and_unread_gives_it_back(
    pair: tuple[socket.socket, socket.socket],
) -> None:
    ours, theirs = pair
    direct = _connection(ours)
    theirs.sendall(_frame(b"one"))
    message = direct.whole_frame()
    assert message is not None and bytes(message) == b"one"
    direct.unread(message)  # put back: the next read gives it first
    assert direct.whole_frame() is None  # something buffered: nothing read
    assert direct.newest(1.0, _never) == b"one"
    theirs.sendall(_frame(b"first") + _frame(b"second"))
    assert direct.whole_frame() is None  # two frames: kept for newest
    assert direct.newest(1.0, _never) == b"second"
    theirs.sendall(_frame(b"cut in two")[:6])
    assert direct.whole_frame() is None
    theirs.sendall(_frame(b"cut in two")[6:])
    assert direct.newest(1.0, _never) == b"cut in two"
    assert direct.whole_frame() is None  # POLL elapsed with nothing
    theirs.close()
    assert direct.whole_frame() is None  # the end: newest says so
    with pytest.raises(ConnectionError):
        direct.newest(1.0, _never)
