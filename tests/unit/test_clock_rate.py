"""``ClockRateLimit``: at most the rate a wall second, every step of a real-time run, bad settings refused."""

from __future__ import annotations

import bisect
import math
import random

import pytest

from ros_impedance_controller.clock_rate import (
    DEFAULT_BURST,
    DEFAULT_MAX_RATE,
    UNPACED_MAX_RATE,
    ClockRateLimit,
    default_max_rate,
)


class WallClock:
    def __init__(self) -> None:
        self.now = 50.0

    def __call__(self) -> float:
        return self.now


def _allowed_times(limit: ClockRateLimit, clock: WallClock, intervals: list[float]) -> list[float]:
    """The wall times of the messages let through, one offered after each interval (s)."""
    times = []
    for interval in intervals:
        clock.now += interval
        if limit.allow():
            times.append(clock.now)
    return times


def test_a_real_time_run_keeps_every_step_despite_the_pacers_jitter() -> None:
    """1 ms steps on average (max_rtf 1), each up to 0.9 ms late or early: none is held back."""
    clock = WallClock()
    limit = ClockRateLimit(DEFAULT_MAX_RATE, clock=clock)
    rng = random.Random(7)
    lateness = [rng.uniform(-0.0009, 0.0009) for _ in range(20_000)]
    # Step k is due at k ms; it comes at k ms + its lateness (the pacer never runs ahead on average).
    due = [0.001 * (k + 1) + late for k, late in enumerate(lateness)]
    intervals = [due[0]] + [b - a for a, b in zip(due, due[1:])]
    assert len(_allowed_times(limit, clock, intervals)) == len(intervals)


def test_a_faster_run_gets_the_rate_of_wall_time_and_no_more() -> None:
    """3.5 steps a millisecond for 10 s: rate x 10 s messages (plus the burst), never more in any window."""
    clock = WallClock()
    rate, burst = 1000.0, 20
    limit = ClockRateLimit(rate, burst, clock=clock)
    times = _allowed_times(limit, clock, [0.001 / 3.5] * 35_000)
    assert rate * 10.0 - 1 <= len(times) <= rate * 10.0 + burst
    for window in (0.001, 0.01, 0.1, 1.0):
        # The most messages in a window of that length: the burst plus what the window earns.
        most = max(bisect.bisect_right(times, start + window) - i for i, start in enumerate(times))
        assert most <= burst + math.ceil(rate * window)


def test_after_a_pause_the_burst_goes_out_at_once_then_the_rate() -> None:
    clock = WallClock()
    limit = ClockRateLimit(100.0, 5, clock=clock)
    clock.now += 60.0
    assert [limit.allow() for _ in range(7)] == [True] * 5 + [False] * 2
    clock.now += 0.01
    assert limit.allow() and not limit.allow(), "10 ms at 100/s earn one message"


def test_without_a_limit_everything_goes_out() -> None:
    clock = WallClock()
    limit = ClockRateLimit(0.0, clock=clock)
    assert all(limit.allow() for _ in range(10_000))
    assert limit.max_rate == 0.0


@pytest.mark.parametrize(
    ("rate", "burst", "message"),
    [
        (-1.0, DEFAULT_BURST, "rate limit must be >= 0"),
        (float("nan"), DEFAULT_BURST, "rate limit must be >= 0"),
        (1000.0, 0, "burst must be at least 1"),
    ],
)
def test_bad_settings_are_refused(rate: float, burst: int, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ClockRateLimit(rate, burst)


def test_the_default_cap_keeps_every_step_when_paced_and_a_hundred_a_second_unpaced() -> None:
    assert default_max_rate(1.0) == DEFAULT_MAX_RATE == 1000.0
    assert default_max_rate(0.5) == default_max_rate(3.0) == DEFAULT_MAX_RATE
    assert default_max_rate(0.0) == UNPACED_MAX_RATE == 100.0
