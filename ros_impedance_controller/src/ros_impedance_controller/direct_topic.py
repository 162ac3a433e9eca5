"""A rospy publisher's subscriber connections, written from the calling thread without ever blocking it.

rospy keeps the registration, the connections (a subscriber that connects is
greeted through rospy's own publish) and the numbering; ``DirectTopic``
writes each message's TCPROS frame to every connection's socket through a
``FrameOutbox``: one non-blocking ``send``, and a subscriber that does not
read loses messages instead of stopping the writer (rospy's ``sendall``
would block it, see ``frame_outbox``). A lagging subscriber is named in a
warning, once per ``WARN_PERIOD`` s per subscriber.

It relies on two attributes of rospy's publisher implementation (rospy 1.15
of Debian 12 and Noetic's 1.16): ``seq``, the number of the last message
published (rospy writes it into the header), and ``connections``, the TCPROS
transports of the subscribers, each with its ``socket``; a publisher without
them gets None from ``of`` (publish it through rospy). A connection without
a socket is written with its own ``write_data``. Calls on one topic must not
overlap (one thread, or the caller's lock).
"""

from __future__ import annotations

import io
import socket
import warnings
from collections.abc import Callable
from typing import Any

import rospy
import rospy.msg

from ros_impedance_controller.frame_outbox import FrameOutbox
from ros_impedance_controller.throttle import KeyedThrottle

#: Wall seconds between two warnings about the same lagging subscriber.
WARN_PERIOD = 10.0


def synchronous_publisher(
    topic: str, message_class: type, *, latch: bool = False, listener: rospy.SubscribeListener | None = None
) -> rospy.Publisher:
    """A rospy publisher that writes from the publishing thread, Nagle off.

    Without ``queue_size`` rospy sends from the caller's thread instead of
    handing each message to a queue thread: one thread switch less per
    message on a loop, and nothing dropped. rospy warns about the missing
    queue size (a SyntaxWarning); that is the point here, so it is silenced.
    ``publish_function`` of such a publisher never waits for a subscriber
    that does not read.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SyntaxWarning)
        return rospy.Publisher(
            topic, message_class, tcp_nodelay=True, queue_size=None, latch=latch, subscriber_listener=listener
        )


def _socket_send(sock: socket.socket) -> Callable[[bytes | memoryview], int]:
    def send(data: bytes | memoryview) -> int:
        return sock.send(data, socket.MSG_DONTWAIT)

    return send


class DirectTopic:
    """The subscriber connections of one rospy publisher, written without blocking (see the module)."""

    def __init__(self, impl: Any, topic: str) -> None:
        self._impl = impl
        self._topic = topic
        self._outboxes: dict[Any, FrameOutbox] = {}
        self._reports = KeyedThrottle(WARN_PERIOD)

    @classmethod
    def of(cls, publisher: rospy.Publisher) -> DirectTopic | None:
        """The connections of ``publisher``; None when its rospy lacks the two attributes."""
        impl = getattr(publisher, "impl", None)
        if type(getattr(impl, "seq", None)) is not int or type(getattr(impl, "connections", None)) is not list:
            return None
        return cls(impl, str(getattr(publisher, "resolved_name", "") or getattr(publisher, "name", "?")))

    @property
    def dropped(self) -> int:
        """Messages not sent to a subscriber of a connection still open because it was not reading."""
        return sum(outbox.dropped for outbox in self._outboxes.values())

    def publish(self, frame: Callable[[int], bytes]) -> None:
        """``frame(seq)`` (length prefix and message) to every subscriber, numbered as rospy numbers them.

        As rospy: with no subscriber nothing is counted (nor built); a
        connection that fails is closed.
        """
        impl = self._impl
        connections = impl.connections
        if not connections:
            return
        impl.seq += 1
        data = frame(impl.seq)
        for connection in connections:
            self._write(connection, data)
        if len(self._outboxes) > len(connections):
            self._forget_closed(connections)

    def publish_message(self, message: Any) -> None:
        """A genpy message, serialised as rospy's publish serialises it (its header's seq set)."""

        def frame(seq: int) -> bytes:
            buff = io.BytesIO()
            rospy.msg.serialize_message(buff, seq, message)
            return buff.getvalue()

        self.publish(frame)

    def _write(self, connection: Any, data: bytes) -> None:
        sock = getattr(connection, "socket", None)
        try:
            if sock is None:
                connection.write_data(data)
                return
            if getattr(connection, "done", False):
                return
            outbox = self._outboxes.get(connection) or self._new_outbox(connection, sock)
            if outbox.offer(data):
                connection.stat_bytes = getattr(connection, "stat_bytes", 0) + len(data)
                connection.stat_num_msg = getattr(connection, "stat_num_msg", 0) + 1
            else:
                self._report_lag(connection, outbox)
        except (rospy.exceptions.TransportException, OSError) as exc:
            rospy.logdebug(f"closing the connection to {getattr(connection, 'endpoint_id', '?')}: {exc}")
            connection.close()

    def _new_outbox(self, connection: Any, sock: socket.socket) -> FrameOutbox:
        outbox = self._outboxes[connection] = FrameOutbox(_socket_send(sock))
        return outbox

    def _forget_closed(self, connections: list) -> None:
        for connection in [c for c in self._outboxes if c not in connections]:
            del self._outboxes[connection]

    def _report_lag(self, connection: Any, outbox: FrameOutbox) -> None:
        subscriber = getattr(connection, "endpoint_id", None) or "a subscriber"
        if self._reports.allow(subscriber) is None:
            return
        rospy.logwarn(
            f"{self._topic}: {subscriber} is not reading: {outbox.dropped} message(s) not sent to it so far "
            "(this node does not wait for it; it gets the later messages once it reads again)"
        )


def publish_function(publisher: rospy.Publisher) -> Callable[[Any], None]:
    """``publisher``'s publish, written through a ``DirectTopic``; rospy's own where rospy lacks what that needs."""
    direct = DirectTopic.of(publisher)
    return direct.publish_message if direct is not None else publisher.publish
