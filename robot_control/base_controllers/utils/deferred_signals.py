"""Signal handlers run on a thread of their own, not inside the code the signal interrupted.

Python runs a signal handler in the main thread, between two bytecodes of
whatever that thread was doing. rospy's handler (SIGINT, SIGTERM) shuts the
node down right there: it closes every topic, and closing a queued
publisher's connection takes that connection's lock, a ``threading.Lock``
(not reentrant). When the signal comes while the main thread is inside that
publisher's ``publish``, holding the same lock, the thread waits for itself:
the node hangs until roslaunch kills it (SIGTERM 15 s after SIGINT, SIGKILL
2 s later) and the run's results are never written. Seen on Ctrl-C with
``record:=true`` (rosbag subscribes the lab's queued topics): the main
thread in rospy's ``QueuedConnection.write_data``, the handler in its
``_closed_connection_callback``.

``defer(signum)`` replaces the handler of ``signum`` with one that starts a
thread running the previous handler and returns at once: the main thread
leaves ``publish`` (releasing the lock), the shutdown goes on beside it,
taking each lock in turn. rospy's shutdown flag is then set a moment after
the signal instead of at once; the control loop looks at it every tick.
No rospy import here: any handler can be deferred.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from types import FrameType
from typing import Any


class _Deferred:
    """A signal handler that runs ``handler(signum, None)`` on a new daemon thread."""

    def __init__(self, handler: Callable[[int, FrameType | None], Any]) -> None:
        self.handler = handler

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        threading.Thread(target=self.handler, args=(signum, None), name=f"signal-{signum}", daemon=True).start()


def defer(signum: int) -> bool:
    """Run the handler now installed for ``signum`` on a thread of its own from now on (idempotent).

    Call it from the main thread (``signal.signal``'s rule), after the handler
    to defer is installed (for rospy: after ``rospy.init_node``). Returns
    False when there is nothing to defer: no Python handler (default,
    ignored), or already deferred.
    """
    handler = signal.getsignal(signum)
    if not callable(handler) or isinstance(handler, _Deferred):
        return False
    signal.signal(signum, _Deferred(handler))
    return True
