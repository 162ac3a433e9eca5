"""A progress line every few wall seconds: simulated time, duration, real-time factor (no rospy)."""
from __future__ import annotations

import math
import time
from collections.abc import Callable

#: Wall time between two progress lines, s.
PROGRESS_PERIOD = 5.0


class ProgressReport:
    """Calls ``log(line)`` at most once per ``period`` s of wall time, from ``update``.

    ``update(sim_time, phase, phase_start, duration)`` is cheap (one clock
    read) and is meant to be called every control tick. The line gives the
    phase, the simulated time since its start (s), its duration when known
    (> 0), and the real-time factor since the previous line (simulated s per
    wall s).
    """

    def __init__(self, log: Callable[[str], None], period: float = PROGRESS_PERIOD,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._log = log
        self._period = float(period)
        self._clock = clock
        self._last_wall: float | None = None
        self._last_sim = 0.0

    def update(self, sim_time: float, phase: str, phase_start: float = 0.0, duration: float = 0.0) -> None:
        """Note the simulated time ``sim_time`` (s); log a line when ``period`` has passed since the last one."""
        now = self._clock()
        if self._last_wall is None:
            self._last_wall, self._last_sim = now, sim_time
            return
        if now - self._last_wall < self._period:
            return
        rtf = (sim_time - self._last_sim) / (now - self._last_wall)
        self._last_wall, self._last_sim = now, sim_time
        self._log(progress_line(sim_time - phase_start, phase, duration, rtf))


def progress_line(sim_time: float, phase: str, duration: float, rtf: float) -> str:
    """``"2.3: t = 4.0 / 11.0 s simulated, 2.15x real time"`` (no ``/ duration`` when it is 0 or unknown)."""
    total = f" / {duration:.1f}" if duration > 0.0 and math.isfinite(duration) else ""
    return f"{phase}: t = {max(sim_time, 0.0):.1f}{total} s simulated, {rtf:.2f}x real time"
