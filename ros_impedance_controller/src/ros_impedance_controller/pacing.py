"""Caps simulated time against the wall clock (the ``max_rtf`` parameter; no rospy)."""

from __future__ import annotations

import time
from collections.abc import Callable


class RealTimePacer:
    """Sleeps so that simulated time runs at most ``max_rtf`` times as fast as the wall clock.

    ``max_rtf`` <= 0 means no cap. ``restart`` forgets the past (after a
    pause), so that the loop does not race to catch up.
    """

    def __init__(
        self,
        max_rtf: float,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if max_rtf != max_rtf:
            raise ValueError(f"max_rtf must be a number, got {max_rtf!r}")
        self._max_rtf = float(max_rtf)
        self._clock = clock
        self._sleep = sleep
        self._wall_origin: float | None = None
        self._sim_origin = 0.0

    @property
    def max_rtf(self) -> float:
        """Largest real-time factor allowed (<= 0: none)."""
        return self._max_rtf

    def restart(self, sim_time: float) -> None:
        """Take ``sim_time`` (s) and the wall clock now as the new common origin."""
        self._wall_origin = self._clock()
        self._sim_origin = sim_time

    def wait(self, sim_time: float) -> float:
        """Sleep until ``sim_time`` (s) is due on the wall clock; return the time slept, s."""
        if self._max_rtf <= 0.0:
            return 0.0
        if self._wall_origin is None:
            self.restart(sim_time)
            return 0.0
        due = self._wall_origin + (sim_time - self._sim_origin) / self._max_rtf
        delay = due - self._clock()
        if delay > 0.0:
            self._sleep(delay)
            return delay
        return 0.0
