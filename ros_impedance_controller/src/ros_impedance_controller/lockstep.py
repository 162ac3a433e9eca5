"""Hand-over of commands from a subscriber thread to the stepping loop (no rospy).

Lockstep: after publishing the state of step k the loop waits for the
command of step k (the first one posted since it last took one), up to a
timeout; without one it steps with the last command and counts a miss.
"""
from __future__ import annotations

import threading
from typing import Generic, TypeVar

T = TypeVar("T")


class CommandMailbox(Generic[T]):
    """Holds the newest posted item; ``take`` hands it out at most once."""

    def __init__(self) -> None:
        self._condition = threading.Condition()
        self._item: T | None = None
        self._fresh = False
        self._posted = 0

    def post(self, item: T) -> None:
        """Store ``item`` (replacing an untaken one) and wake a waiting ``take``."""
        with self._condition:
            self._item = item
            self._fresh = True
            self._posted += 1
            self._condition.notify_all()

    def take(self, timeout: float) -> T | None:
        """The item posted since the last take, waiting up to ``timeout`` s; None if none came."""
        with self._condition:
            if not self._fresh and timeout > 0.0:
                self._condition.wait_for(lambda: self._fresh, timeout=timeout)
            if not self._fresh:
                return None
            self._fresh = False
            return self._item

    def wake(self) -> None:
        """Wake a waiting ``take`` without posting (it then returns what it has, maybe None)."""
        with self._condition:
            self._condition.notify_all()

    @property
    def posted(self) -> int:
        """How many items were posted so far."""
        with self._condition:
            return self._posted
