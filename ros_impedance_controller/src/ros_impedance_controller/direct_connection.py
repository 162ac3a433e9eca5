"""The TCPROS connection of one subscription, read off its socket by the thread that uses the messages.

rospy reads every subscription on a receiving thread of its own: one
``recv``, then its framing, its buffer bookkeeping, its statistics and the
callback machinery, for each message. On a closed loop of one message each
way that is most of a message's cost. ``DirectConnection`` reads the same
connection, after the handshake rospy made, with one blocking ``recv`` and
the TCPROS framing (a little-endian uint32 length, then the message), and
keeps the newest complete message of what arrived, as ``queue_size=1``
does. Two ways to use it:

- hand-over (the lab's transport): rospy's receiving thread delivers the
  first message, builds the connection in the callback and ``park()``s
  there; another thread (the control loop) reads; ``release()`` lets the
  parked thread go on receiving with the bytes read ahead;
- borrowing (the simulator's /command): rospy's receiving thread itself,
  in the callback of the first message, reads the next ones and handles
  them, then ``give_back()``s the bytes read ahead before it returns to
  rospy's loop (on shutdown or when the publisher leaves).

It relies on two attributes of rospy's TCPROSTransport, ``socket`` and
``read_buff`` (rospy 1.15 of Debian 12 and Noetic's 1.16), and on
``Subscriber.impl.connections``; a subscription without them stays with
rospy (``of`` gives None). Messages read this way do not count in rospy's
connection statistics (``rosnode info``'s bytes and messages). No rospy
import: the tests drive it on a socket pair.
"""

from __future__ import annotations

import socket
import struct
import threading
import time
from collections.abc import Callable
from typing import Any

#: Longest blocking read of a socket between two looks at the caller's stop flag, s.
POLL = 0.05
#: Largest read, bytes.
_RECV_SIZE = 65536
_UINT32 = struct.Struct("<I")


def timeval(seconds: float) -> bytes:
    """A ``struct timeval`` for SO_RCVTIMEO (0: no timeout)."""
    return struct.pack("@ll", int(seconds), int(round((seconds % 1.0) * 1e6)))


class DirectConnection:
    """One subscription's TCPROS connection, read by the caller's thread (see the module's text).

    Args:
        connection: rospy's TCPROSTransport of the subscription (its
            ``socket`` and its ``read_buff``, the BytesIO of bytes rospy
            read ahead, which this takes over).
    """

    def __init__(self, connection: Any) -> None:
        self._connection = connection
        self._socket: socket.socket = connection.socket
        read_buff = connection.read_buff
        self._buffer = bytearray(read_buff.getvalue()[: read_buff.tell()])
        #: What one ``recv_into`` reads (allocated once: a ``recv`` would allocate its largest size each time).
        self._chunk = bytearray(_RECV_SIZE)
        self._chunk_view = memoryview(self._chunk)
        self._released = threading.Event()
        # Blocking reads that give up after POLL s: one system call a read (Python's own
        # timeouts poll() before every recv()).
        self._socket.settimeout(None)
        self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, timeval(POLL))

    @classmethod
    def of(cls, subscriber: Any) -> DirectConnection | None:
        """The direct connection of a rospy Subscriber with exactly one publisher; None otherwise."""
        impl = getattr(subscriber, "impl", None)
        connections = list(getattr(impl, "connections", ()))
        if len(connections) != 1 or None in (
            getattr(connections[0], "socket", None),
            getattr(connections[0], "read_buff", None),
        ):
            return None
        return cls(connections[0])

    def newest(self, timeout: float, stopping: Callable[[], bool]) -> bytearray | None:
        """The newest complete message of what has arrived (older ones dropped, as queue_size 1 does).

        Waits up to ``timeout`` s (wall) for one; None on timeout or once
        ``stopping()``. Both are looked at when a read has waited ``POLL`` s
        for nothing (so a wait may last up to ``POLL`` s longer than
        ``timeout``). ConnectionError when the publisher closed the
        connection, OSError when the socket failed.
        """
        deadline = time.monotonic() + timeout
        while True:
            if self._buffer:
                message = self._pop_newest()
                if message is not None:
                    return message
            try:
                size = self._socket.recv_into(self._chunk)
            except BlockingIOError:  # POLL elapsed
                if stopping() or time.monotonic() >= deadline:
                    return None
                continue
            if not size:
                raise ConnectionError("the publisher closed the connection")
            if self._one_frame(size):
                return self._chunk[4:size]  # a lockstep tick's: no copy through the buffer
            self._buffer += self._chunk_view[:size]

    def _one_frame(self, size: int) -> bool:
        """Whether the read of ``size`` bytes into the chunk is one whole frame, with nothing buffered before it."""
        return not self._buffer and size >= 4 and _UINT32.unpack_from(self._chunk)[0] == size - 4

    def whole_frame(self) -> memoryview | None:
        """One read, when nothing is buffered: the message of the one whole frame it brought, else None.

        The message is a view of this connection's read buffer, valid until
        the next read (copy what is kept; ``unread`` gives it back). None
        when something is buffered (nothing read), when the read waited
        ``POLL`` s for nothing, when the publisher closed the connection (the
        next ``newest`` says so) and when the read brought less or more than
        one frame (kept for ``newest``). The lab's loop reads a lockstep
        step this way: one system call, no copy of the frame.
        """
        if self._buffer:
            return None
        try:
            size = self._socket.recv_into(self._chunk)
        except BlockingIOError:  # POLL elapsed
            return None
        if self._one_frame(size):
            return self._chunk_view[4:size]
        self._buffer += self._chunk_view[:size]
        return None

    def unread(self, message: bytes | bytearray | memoryview) -> None:
        """Put a message taken with ``whole_frame`` back, framed, ahead of anything read since."""
        self._buffer[:0] = _UINT32.pack(len(message)) + bytes(message)

    def _pop_newest(self) -> bytearray | None:
        buffer, offset, newest = self._buffer, 0, None
        while len(buffer) - offset >= 4:
            (size,) = _UINT32.unpack_from(buffer, offset)
            end = offset + 4 + size
            if end > len(buffer):
                break
            newest = (offset + 4, end)
            offset = end
        if newest is None:
            return None
        message = buffer[newest[0] : newest[1]]
        del buffer[:offset]
        return message

    def give_back(self) -> None:
        """Return the connection to rospy's reading: blocking reads again, and the bytes read ahead.

        Called on rospy's receiving thread before it reads the socket again
        (nothing reads it meanwhile). Nothing to do once rospy closed the connection.
        """
        read_buff = self._connection.read_buff
        if read_buff is None:  # rospy closed the connection
            return
        try:
            self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, timeval(0.0))
        except OSError:  # closed meanwhile: rospy's thread reconnects
            pass
        read_buff.seek(0)
        read_buff.truncate(0)
        read_buff.write(bytes(self._buffer))
        self._buffer = bytearray()

    def park(self) -> None:
        """On rospy's receiving thread (hand-over): wait until ``release()``, then ``give_back()``."""
        self._released.wait()
        self.give_back()

    def release(self) -> None:
        """Let the parked thread go (from any thread); the reader must not read after this."""
        self._released.set()
