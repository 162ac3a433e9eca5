"""SetPointLimiter against a plain numpy limiter, its settings, and feasible_acceleration.

The reference below is the limiter's documented semantics written the obvious
way, all joints at once in numpy: pass the request through when every joint
can reach it within one tick at the limits; otherwise aim each joint at the
braking speed (or at e / dt if slower), clip that to v_max, then clip the
change of speed to a_max dt. The fast limiter does the same IEEE operations
in the same order on Python floats (``math.sqrt`` and ``np.sqrt`` are both
correctly rounded, ``min(max())`` is ``np.clip``), so the set-points must be
equal bit for bit, not merely close.
"""

from __future__ import annotations

import numpy as np
import pytest

from base_controllers.utils.set_point_limiter import SetPointLimiter, feasible_acceleration

DT = 0.001
V_MAX = np.array([2.6, 2.6, 2.6, 3.2, 3.2, 3.2])


class NumpyLimiter:
    """The reference: the documented limiter, vectorised over the joints."""

    def __init__(self, v_max: np.ndarray, a_max: np.ndarray | float, dt: float) -> None:
        self.v_max = np.asarray(v_max, dtype=float)
        self.a_max = np.broadcast_to(np.asarray(a_max, dtype=float), self.v_max.shape)
        self.dt = dt
        self.q: np.ndarray | None = None
        self.v = np.zeros_like(self.v_max)

    def __call__(self, q_target: np.ndarray, qd_target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.q is None:
            self.q, self.v = q_target.copy(), qd_target.copy()
            return self.q.copy(), self.v.copy()
        dt, a = self.dt, self.a_max
        dv = a * dt
        error = q_target - self.q
        wanted = error / dt
        reaches = (np.abs(wanted) <= self.v_max) & (np.abs(wanted - self.v) <= dv) & (np.abs(qd_target - self.v) <= dv)
        if reaches.all():
            self.q, self.v = q_target.copy(), np.clip(qd_target, -self.v_max, self.v_max)
            return self.q.copy(), self.v.copy()
        # Fastest speed from which braking at a, one tick at a time, stops within |e|: v (v + a dt) / (2 a) <= |e|.
        braking = np.sign(error) * 0.5 * (np.sqrt(dv**2 + 8.0 * a * np.abs(error)) - dv)
        goal = np.clip(np.where(np.abs(braking) < np.abs(wanted), braking, wanted), -self.v_max, self.v_max)
        speed = np.where(reaches, wanted, np.clip(goal, self.v - dv, self.v + dv))
        self.q, self.v = self.q + speed * dt, speed
        return self.q.copy(), self.v.copy()


def _random_requests(rng: np.random.Generator, ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """Requests (rad, rad/s) in segments of 50 to 1000 ticks: smooth tracking, holds, jumps and too fast ramps."""
    q, qd = np.empty((ticks, V_MAX.size)), np.empty((ticks, V_MAX.size))
    k, offset = 0, rng.uniform(-1.0, 1.0, V_MAX.size)
    while k < ticks:
        n = min(int(rng.integers(50, 1000)), ticks - k)
        t = (k + np.arange(n))[:, None] * DT
        kind = rng.integers(4)
        if kind == 0:  # smooth: 0.3 rad at 1 rad/s, within any bound used (0.3 rad/s, 0.3 rad/s^2)
            phase = rng.uniform(0.0, 2.0 * np.pi, V_MAX.size)
            q[k : k + n], qd[k : k + n] = offset + 0.3 * np.sin(t + phase), 0.3 * np.cos(t + phase)
        elif kind == 1:  # hold
            q[k : k + n], qd[k : k + n] = offset, 0.0
        elif kind == 2:  # a jump of some joints, then hold
            offset = np.where(rng.random(V_MAX.size) < 0.5, rng.uniform(-0.5, 0.5, V_MAX.size) + offset, offset)
            q[k : k + n], qd[k : k + n] = offset, 0.0
        else:  # a ramp at up to 4 rad/s, beyond some speed limits
            rate = rng.uniform(-4.0, 4.0, V_MAX.size)
            q[k : k + n], qd[k : k + n] = offset + rate * (t - t[0]), rate
        offset = q[k + n - 1].copy()
        k += n
    return q, qd


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_same_set_points_bit_for_bit_as_the_numpy_limiter_over_random_ticks(seed: int) -> None:
    """4 x 10,000 ticks of 6 joints, with the acceleration bound changing every 10 ticks as in the controller."""
    rng = np.random.default_rng(seed)
    requests, rates = _random_requests(rng, 10_000)
    a_max = 15.0
    fast, reference = SetPointLimiter(V_MAX, a_max, DT), NumpyLimiter(V_MAX, a_max, DT)
    passed = limited = 0
    for k, (q_target, qd_target) in enumerate(zip(requests, rates)):
        if k % 10 == 0 and k > 0:
            a_max = rng.uniform(3.0, 15.0, V_MAX.size) if rng.random() < 0.7 else float(rng.uniform(3.0, 15.0))
            fast.set_acceleration(a_max)
            reference.a_max = np.broadcast_to(np.asarray(a_max, dtype=float), V_MAX.shape)
        q_fast, qd_fast = fast(q_target, qd_target)
        q_ref, qd_ref = reference(q_target, qd_target)
        np.testing.assert_array_equal(q_fast, q_ref, err_msg=f"tick {k}")
        np.testing.assert_array_equal(qd_fast, qd_ref, err_msg=f"tick {k}")
        if np.array_equal(q_fast, q_target):
            passed += 1
        else:
            limited += 1
    # Both branches are exercised in earnest.
    assert passed > 1_000 and limited > 1_000


def test_limiter_passes_feasible_references_and_bounds_jumps() -> None:
    dt = 0.001
    limiter = SetPointLimiter(np.full(2, 2.0), 10.0, dt)
    limiter.reset(np.zeros(2), np.array([0.1, 0.0]))
    t = np.arange(1, 200) * dt
    for ti in t:
        q, qd = limiter(np.array([0.1 * np.sin(ti), 0.0]), np.array([0.1 * np.cos(ti), 0.0]))
    np.testing.assert_allclose(q, [0.1 * np.sin(t[-1]), 0.0], atol=1e-15)
    limiter.reset(np.zeros(2))
    positions, speeds = [], []
    for _ in range(3000):
        q, qd = limiter(np.array([1.0, -0.5]), np.zeros(2))
        positions.append(q)
        speeds.append(qd)
    positions, speeds = np.array(positions), np.array(speeds)
    assert np.max(np.abs(speeds)) <= 2.0 + 1e-12
    assert np.max(np.abs(np.diff(speeds, axis=0))) <= 10.0 * dt + 1e-12
    assert np.max(positions[:, 0]) <= 1.0 + 1e-12 and np.min(positions[:, 1]) >= -0.5 - 1e-12
    np.testing.assert_allclose(positions[-1], [1.0, -0.5], atol=1e-12)
    # Rest to rest over 1 rad at 2 rad/s, 10 rad/s^2: 0.2 s accelerating, 0.3 s cruising, 0.2 s braking.
    arrival = np.argmax(np.abs(positions[:, 0] - 1.0) < 1e-9) * dt
    assert arrival == pytest.approx(0.7, abs=0.01)


def test_set_point_within_the_limits_is_passed_through_unchanged() -> None:
    """A request accelerating at 1 rad/s^2 (< a_max) up to 1 rad/s (< v_max) is passed through exactly."""
    limiter = SetPointLimiter(V_MAX, 15.0, DT)
    q0 = np.linspace(-1.0, 1.0, V_MAX.size)
    limiter.reset(q0)
    for k in range(1, 1000):
        speed = np.full(V_MAX.size, k * DT)
        q_target = q0 + 0.5 * (k * DT) ** 2  # 1 rad/s^2 from rest
        q, qd = limiter(q_target, speed)
        assert np.array_equal(q, q_target), f"tick {k}"
        assert np.array_equal(qd, speed), f"tick {k}"
    # A held target stays exactly where it is.
    held = limiter.q.copy()
    limiter.reset(held)
    for _ in range(10):
        q, qd = limiter(held, np.zeros(V_MAX.size))
        assert np.array_equal(q, held) and np.array_equal(qd, np.zeros(V_MAX.size))


def test_first_call_starts_from_the_request() -> None:
    limiter = SetPointLimiter(V_MAX, 15.0, DT)
    q, qd = limiter(np.full(6, 2.0), np.full(6, 0.1))
    np.testing.assert_array_equal(q, np.full(6, 2.0))
    np.testing.assert_array_equal(qd, np.full(6, 0.1))


def test_scalar_and_per_joint_acceleration_limits_agree() -> None:
    scalar, per_joint = SetPointLimiter(V_MAX, 7.0, DT), SetPointLimiter(V_MAX, np.full(6, 7.0), DT)
    np.testing.assert_array_equal(scalar.a_max, np.full(6, 7.0))
    for limiter in (scalar, per_joint):
        limiter.reset(np.zeros(6))
    for _ in range(500):
        np.testing.assert_array_equal(scalar(np.ones(6), np.zeros(6))[0], per_joint(np.ones(6), np.zeros(6))[0])


def test_per_joint_limits_bound_each_joint_by_its_own() -> None:
    """From rest toward a far target: joint j's speed grows by a_j dt a tick up to v_j."""
    v_max, a_max = np.array([0.5, 1.0, 2.0]), np.array([20.0, 10.0, 5.0])
    limiter = SetPointLimiter(v_max, a_max, DT)
    limiter.reset(np.zeros(3))
    speeds = np.array([limiter(np.full(3, 10.0), np.zeros(3))[1] for _ in range(1000)])
    np.testing.assert_allclose(speeds[0], a_max * DT, rtol=1e-12)
    np.testing.assert_allclose(speeds[-1], v_max, rtol=1e-12)
    np.testing.assert_allclose(np.max(np.diff(speeds, axis=0), axis=0), a_max * DT, rtol=1e-9)
    # Time to cruise speed v / a: 25 ms, 100 ms, 400 ms.
    reached = np.argmax(speeds >= v_max - 1e-12, axis=0) + 1
    np.testing.assert_array_equal(reached, np.round(v_max / a_max / DT).astype(int))


def test_set_acceleration_recomputes_the_tick_constants() -> None:
    """After set_acceleration the limiter behaves as one built with the new bound, from the same state."""
    changed = SetPointLimiter(V_MAX, 15.0, DT)
    changed.reset(np.zeros(6))
    for _ in range(50):
        changed(np.full(6, 2.0), np.zeros(6))
    changed.set_acceleration(3.0)
    fresh = SetPointLimiter(V_MAX, 3.0, DT)
    fresh.reset(changed.q, changed.v)
    for _ in range(300):
        q_changed, qd_changed = changed(np.full(6, -1.0), np.zeros(6))
        q_fresh, qd_fresh = fresh(np.full(6, -1.0), np.zeros(6))
        np.testing.assert_array_equal(q_changed, q_fresh)
        np.testing.assert_array_equal(qd_changed, qd_fresh)
    np.testing.assert_array_equal(changed.a_max, np.full(6, 3.0))


def test_settings_are_read_only() -> None:
    speeds, accelerations = V_MAX.copy(), np.full(6, 15.0)
    limiter = SetPointLimiter(speeds, accelerations, DT)
    for name in ("dt", "v_max", "a_max"):
        with pytest.raises(AttributeError):
            setattr(limiter, name, 1.0)
    for settings in (limiter.v_max, limiter.a_max):
        with pytest.raises(ValueError, match="read-only"):
            settings[0] = 1.0
    speeds[:] = 0.1  # the caller's arrays are copied
    accelerations[:] = 0.1
    np.testing.assert_array_equal(limiter.v_max, V_MAX)
    np.testing.assert_array_equal(limiter.a_max, np.full(6, 15.0))


@pytest.mark.parametrize(
    ("v_max", "a_max", "dt", "named"),
    [
        (np.array([1.0, 0.0]), 1.0, DT, "v_max"),
        (np.array([1.0, -2.0]), 1.0, DT, "v_max"),
        (np.array([1.0, np.nan]), 1.0, DT, "v_max"),
        (np.array([1.0, np.inf]), 1.0, DT, "v_max"),
        (2.0, 1.0, DT, "v_max"),
        (np.ones((2, 2)), 1.0, DT, "v_max"),
        (np.array([]), 1.0, DT, "v_max"),
        (np.ones(2), 0.0, DT, "a_max"),
        (np.ones(2), np.array([1.0, -1.0]), DT, "a_max"),
        (np.ones(2), np.nan, DT, "a_max"),
        (np.ones(2), np.ones(3), DT, "a_max"),
        (np.ones(2), 1.0, 0.0, "dt"),
        (np.ones(2), 1.0, -DT, "dt"),
        (np.ones(2), 1.0, np.nan, "dt"),
    ],
)
def test_bad_settings_are_refused_naming_the_setting(v_max, a_max, dt, named: str) -> None:
    with pytest.raises(ValueError, match=f"^{named} "):
        SetPointLimiter(v_max, a_max, dt)


def test_bad_acceleration_update_is_refused_and_changes_nothing() -> None:
    limiter = SetPointLimiter(V_MAX, 15.0, DT)
    for bad in (0.0, -1.0, np.nan, np.ones(5), np.full(6, -1.0)):
        with pytest.raises(ValueError, match=r"^a_max "):
            limiter.set_acceleration(bad)
    np.testing.assert_array_equal(limiter.a_max, np.full(6, 15.0))


def test_feasible_acceleration_leaves_the_effort_share_to_any_acceleration_within_it() -> None:
    """s a_nominal with sum_i |M_ji| s a_i + |b_j| = share tau_j on the tightest joint; the corners of the box fit."""
    mass = np.array([[3.0, -1.0], [-1.0, 0.5]])
    bias = np.array([40.0, -5.0])
    effort = np.array([150.0, 28.0])
    nominal = np.array([15.0, 15.0])
    bounds = feasible_acceleration(mass, bias, effort, nominal, share=0.6, floor=0.05)
    # Joint 0: (0.6 150 - 40) / (3 15 + 1 15) = 50 / 60; joint 1: (0.6 28 - 5) / (15 + 7.5) = 11.8 / 22.5.
    np.testing.assert_allclose(bounds, nominal * 11.8 / 22.5)
    corners = np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)]) * bounds
    assert np.all(np.abs(corners @ mass.T + bias) <= 0.6 * effort + 1e-12)
    np.testing.assert_allclose(feasible_acceleration(mass, np.zeros(2), effort, np.full(2, 0.1), 0.6, 0.05), 0.1)
    np.testing.assert_allclose(
        feasible_acceleration(mass, np.array([200.0, 0.0]), effort, nominal, 0.6, 0.05), 0.05 * nominal
    )
