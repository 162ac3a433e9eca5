"""Throttling of repeated reports, per kind of report (no rospy).

rospy's ``log*_throttle`` keys on the calling line: two different faults
reported from the same line would hide each other. ``KeyedThrottle`` lets
each kind through once per period and counts what it held back.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable


class KeyedThrottle:
    """Allows one report per ``period`` s of wall time (``clock``, s) for each key."""

    def __init__(self, period: float, clock: Callable[[], float] = time.monotonic) -> None:
        if not period >= 0.0:
            raise ValueError(f"throttle period must be >= 0 s, got {period!r}")
        self._period = float(period)
        self._clock = clock
        self._last: dict[Hashable, float] = {}
        self._held: dict[Hashable, int] = {}

    def allow(self, key: Hashable) -> int | None:
        """None when a report of ``key`` is due later; else how many were held back since the last one."""
        now = self._clock()
        last = self._last.get(key)
        if last is not None and now - last < self._period:
            self._held[key] = self._held.get(key, 0) + 1
            return None
        self._last[key] = now
        return self._held.pop(key, 0)
