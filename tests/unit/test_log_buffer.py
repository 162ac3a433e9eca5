"""LogBuffer against the plain record it stands for: a list of rows stacked at the end."""

from __future__ import annotations

import numpy as np
import pytest

from base_controllers.utils.log_buffer import LogBuffer


def test_rows_equal_the_stacked_appends_across_growth() -> None:
    """3 signals (scalar, vector, matrix) over 1,000 ticks into room for 7: growth loses and alters nothing."""
    rng = np.random.default_rng(0)
    log = LogBuffer(7)
    rows: dict[str, list] = {"t": [], "q": [], "M": []}
    for k in range(1_000):
        tick = {"t": k * 0.001, "q": rng.normal(size=6), "M": rng.normal(size=(2, 3))}
        log.append(**tick)
        for name, value in tick.items():
            rows[name].append(value)
    assert len(log) == 1_000
    for name, values in rows.items():
        np.testing.assert_array_equal(log[name], np.stack([np.asarray(v, dtype=float) for v in values]))
    assert log["t"].shape == (1_000,) and log["q"].shape == (1_000, 6) and log["M"].shape == (1_000, 2, 3)


def test_reading_gives_the_logged_rows_only() -> None:
    log = LogBuffer(100)
    log.append(x=1.0, v=[1.0, 2.0])
    log.append(x=2.0, v=[3.0, 4.0])
    np.testing.assert_array_equal(log["x"], [1.0, 2.0])
    np.testing.assert_array_equal(log["v"], [[1.0, 2.0], [3.0, 4.0]])
    assert "x" in log and "y" not in log
    assert log.names() == ["x", "v"]


def test_signal_left_out_of_a_tick_reads_nan_there() -> None:
    log = LogBuffer(2)
    log.append(a=1.0, b=10.0)
    log.append(a=2.0)
    log.append(a=3.0, b=30.0)
    np.testing.assert_array_equal(log["a"], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(log["b"], [10.0, np.nan, 30.0])


def test_signal_of_the_wrong_shape_is_refused() -> None:
    log = LogBuffer(4)
    log.append(q=np.zeros(6))
    with pytest.raises(ValueError):
        log.append(q=np.zeros(5))


@pytest.mark.parametrize("capacity", [0, -3])
def test_capacity_below_one_is_refused_naming_buffer_size(capacity: int) -> None:
    with pytest.raises(ValueError, match="buffer_size"):
        LogBuffer(capacity)
