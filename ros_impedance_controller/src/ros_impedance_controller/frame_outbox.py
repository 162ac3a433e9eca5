"""TCPROS frames written to one subscriber without ever blocking the writer (no rospy).

rospy writes a message to a subscriber's connection with ``sendall``. A
subscriber that stops reading (a ``rostopic echo`` in a paused terminal, a
frozen plot, a stopped process) fills its socket's buffers, a few MB, and
the next ``sendall`` then blocks the publishing thread until it reads again.
rospy's queued publishers move that wait to a thread of their own, at the
cost of two thread switches per message; a node that writes its frames from
its control loop (the simulator's steps, the lab's ticks) cannot wait at all.

``FrameOutbox`` writes a frame with one non-blocking ``send``. From the
subscriber's side every frame arrives whole or not at all:

- a frame the kernel takes only part of keeps its rest, which goes first,
  before any later frame;
- a frame offered while an earlier one still has a rest is dropped (counted
  in ``dropped``), as a full rospy queue drops a message.

A subscriber that reads gets every frame in order; one that lags loses the
frames offered while its buffers are full and gets the later ones once it
reads again. The writer never waits.
"""

from __future__ import annotations

from collections.abc import Callable


class FrameOutbox:
    """The frames for one subscriber connection, written with a non-blocking ``send``.

    ``send(data)`` writes what the connection takes now and returns the
    number of bytes written; it raises ``BlockingIOError`` when the
    connection takes nothing (for a socket:
    ``lambda data: sock.send(data, socket.MSG_DONTWAIT)``). Any other
    ``OSError`` is the connection's end and is raised to the caller.
    """

    def __init__(self, send: Callable[[bytes | memoryview], int]) -> None:
        self._send = send
        self._rest = memoryview(b"")
        #: Frames offered while an earlier one was not yet written whole: not sent.
        self.dropped = 0
        #: Frames written whole or begun (their rest pending).
        self.sent = 0

    @property
    def pending(self) -> int:
        """Bytes of a begun frame still to write, 0 when every frame offered so far is written or dropped."""
        return len(self._rest)

    def offer(self, frame: bytes) -> bool:
        """Write ``frame`` (a whole TCPROS frame: length prefix and message) after the rest of the last one.

        Returns True when the frame is written or begun, False when it is
        dropped: the rest of an earlier frame could not be written now.
        """
        if self._rest and not self.flush():
            self.dropped += 1
            return False
        self.sent += 1
        try:
            written = self._send(frame)
        except (BlockingIOError, InterruptedError):
            written = 0
        # Usually one send takes the whole frame; only a rest needs a view of it.
        if written < len(frame):
            rest = memoryview(frame)[max(written, 0) :]
            self._rest = self._write(rest) if written > 0 else rest
        return True

    def flush(self) -> bool:
        """Write what the connection takes of the rest of a begun frame; True when nothing is left."""
        if self._rest:
            self._rest = self._write(self._rest)
        return not self._rest

    def _write(self, data: memoryview) -> memoryview:
        """The part of ``data`` the connection did not take now."""
        while data:
            try:
                written = self._send(data)
            except (BlockingIOError, InterruptedError):
                return data
            if written <= 0:
                return data
            data = data[written:]
        return data
