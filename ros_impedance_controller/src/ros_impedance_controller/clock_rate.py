"""How often ``/clock`` may go out, against the wall clock (the ``clock_max_rate`` parameter; no rospy).

Every step publishes its joint state and wrench; ``/clock`` carries the
same time to nodes that have nothing else to read it from (``rosout``,
rosbag's receive times, ``rospy.Time.now()`` in a student's node). While
the simulation runs at or below real time every step's time goes out. Run
faster (headless, ``max_rtf`` 0: three to four steps a millisecond on a
laptop) one ``/clock`` a step would wake every such node thousands of times
a second of wall time, a rate no observer can use and that cost the
lockstep loop 12-22 % of its steps a second on a 2-core machine. ``ClockRateLimit``
lets out at most ``max_rate`` a wall second, with a burst allowance that
absorbs the pacer's jitter at real time, so that a real-time run keeps
every step's time.

The default depends on the pace (``default_max_rate``): a paced run
(``max_rtf`` > 0) gets ``DEFAULT_MAX_RATE``, 1,000 a wall second, every
step's time at real time; an unpaced one (headless, as fast as it goes)
gets ``UNPACED_MAX_RATE``, 100. Each ``/clock`` wakes its readers on the
other CPU than the lockstep pair's, and that costs the writing step 46-56 us
of its CPU against 10-21 us for the wrench or the joint state (the
wake-up of a halted virtual CPU): at 1,000 a second and 3,000 steps a
second, 14 us a step.
"""

from __future__ import annotations

import time
from collections.abc import Callable

#: Default cap of a paced run, messages per second of wall time: at real time and the 1 ms step, every step's /clock.
DEFAULT_MAX_RATE = 1000.0
#: Default cap of an unpaced run (max_rtf 0), messages per second of wall time: the time every 10 ms of wall time.
UNPACED_MAX_RATE = 100.0
#: Messages that may go out back to back after a quiet moment (a late step followed by the pacer's catch-up).
DEFAULT_BURST = 20


def default_max_rate(max_rtf: float) -> float:
    """The default cap for a run paced at ``max_rtf`` (0: unpaced), /clock messages per second of wall time."""
    return DEFAULT_MAX_RATE if max_rtf > 0.0 else UNPACED_MAX_RATE


class ClockRateLimit:
    """A token bucket: ``max_rate`` messages a second of wall time on average, ``burst`` at once.

    Args:
        max_rate: messages per second of wall time; 0 lets every message through.
        burst: how many may go out back to back (the bucket's size, >= 1).
        clock: the wall clock, s (``time.monotonic``; a test's own).

    Raises:
        ValueError: ``max_rate`` negative or not a number, ``burst`` below 1.
    """

    def __init__(
        self, max_rate: float, burst: int = DEFAULT_BURST, clock: Callable[[], float] = time.monotonic
    ) -> None:
        if not max_rate >= 0.0:
            raise ValueError(f"the /clock rate limit must be >= 0 messages/s (0: none), got {max_rate!r}")
        if burst < 1:
            raise ValueError(f"the /clock burst must be at least 1 message, got {burst!r}")
        self._rate = float(max_rate)
        self._burst = float(burst)
        self._clock = clock
        self._tokens = self._burst
        self._last = clock()

    @property
    def max_rate(self) -> float:
        """Messages per second of wall time (0: no limit)."""
        return self._rate

    def allow(self) -> bool:
        """Whether a message may go out now; True uses up one token."""
        if self._rate == 0.0:
            return True
        now = self._clock()
        self._tokens = min(self._burst, self._tokens + (now - self._last) * self._rate)
        self._last = now
        if self._tokens < 1.0:
            return False
        self._tokens -= 1.0
        return True
