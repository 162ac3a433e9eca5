"""ProgressReport on a fake wall clock: when it logs, and the real-time factor it computes."""

from __future__ import annotations

import math

import pytest

from base_controllers.utils.progress import ProgressReport, progress_line


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_one_line_per_period_with_the_real_time_factor_since_the_last() -> None:
    """1 ms ticks, 0.4 ms of wall time each (2.5x real time), then 2 ms each (0.5x): a line every 5 wall s."""
    clock, lines = FakeClock(), []
    report = ProgressReport(lines.append, period=5.0, clock=clock)
    sim = 0.0
    for wall_per_tick in [0.0004] * 30_000 + [0.002] * 10_000:
        report.update(sim, "2.3", phase_start=1.0, duration=11.0)
        sim += 0.001
        clock.now += wall_per_tick
    # The first call starts the clock: 12 s + 20 s of wall time give lines at 5, 10 (2.5x), then 15 ... 30 s.
    assert len(lines) == 6
    assert lines[0] == progress_line(12.5 - 1.0, "2.3", 11.0, 2.5)
    assert lines[0] == "2.3: t = 11.5 / 11.0 s simulated, 2.50x real time"
    assert all(line.endswith("0.50x real time") for line in lines[3:])


def test_no_line_before_a_period_has_passed() -> None:
    clock, lines = FakeClock(), []
    report = ProgressReport(lines.append, period=5.0, clock=clock)
    for k in range(100):
        report.update(k * 0.01, "homing")
        clock.now += 0.04  # 3.96 s in all
    assert lines == []


@pytest.mark.parametrize(
    ("sim_time", "duration", "expected"),
    [
        (4.04, 11.0, "2.3: t = 4.0 / 11.0 s simulated, 2.15x real time"),
        (4.04, 0.0, "2.3: t = 4.0 s simulated, 2.15x real time"),
        (4.04, math.inf, "2.3: t = 4.0 s simulated, 2.15x real time"),
        (-0.2, 11.0, "2.3: t = 0.0 / 11.0 s simulated, 2.15x real time"),
    ],
)
def test_progress_line(sim_time: float, duration: float, expected: str) -> None:
    assert progress_line(sim_time, "2.3", duration, 2.154) == expected
