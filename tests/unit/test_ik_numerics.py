"""The IK's numerics (ik_numerics) against independent computations: finite differences, eigh, brute force."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from base_controllers.components.inverse_kinematics.ik_numerics import (
    backtrack,
    cap_step,
    damping,
    postural_lagrangian_hessian,
    solve_eigen,
    solve_floored,
    symmetric_eigen,
    wrap_to_limits,
)
from base_controllers.components.inverse_kinematics.ik_settings import IKSettings
from base_controllers.components.inverse_kinematics.postural_sqp import KKTFactorisation
from base_controllers.utils.robot_model import getRobotModel

SETTINGS = IKSettings()


def test_solve_floored_is_the_eigen_decomposition_with_raised_eigenvalues() -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        basis, _ = np.linalg.qr(rng.normal(size=(4, 4)))
        eigenvalues = rng.uniform(-2.0, 2.0, 4)
        matrix = basis @ np.diag(eigenvalues) @ basis.T
        matrix = 0.5 * (matrix + matrix.T)
        rhs = rng.normal(size=4)
        expected = basis @ ((basis.T @ rhs) / np.maximum(eigenvalues, 0.1))
        np.testing.assert_allclose(solve_floored(matrix, rhs, 0.1), expected, rtol=1e-10, atol=1e-12)
    spd = np.array([[4.0, 1.0], [1.0, 3.0]])
    np.testing.assert_allclose(solve_floored(spd, np.array([1.0, 2.0]), 1e-3), np.linalg.solve(spd, [1.0, 2.0]))


def test_a_kept_eigen_decomposition_solves_as_solve_floored() -> None:
    """The chord steps' solve with H's decomposition kept (KKTFactorisation.solve_reduced): the same numbers."""
    rng = np.random.default_rng(6)
    for _ in range(20):
        root = rng.normal(size=(3, 3))
        H = root @ root.T - 0.5 * np.eye(3)
        kkt = KKTFactorisation(*(np.zeros(1),) * 6, H, np.zeros(3))
        for _ in range(3):
            rhs = rng.normal(size=3)
            np.testing.assert_array_equal(kkt.solve_reduced(rhs, 0.1), solve_floored(H, rhs, 0.1))
            np.testing.assert_array_equal(solve_eigen(symmetric_eigen(H), rhs, 0.1), solve_floored(H, rhs, 0.1))


def _nearest_within(q: float, guess: float, lower: float, upper: float) -> float | None:
    """Brute force: of q + 2 pi k (|k| <= 6) within [lower, upper], the nearest to guess; None if none."""
    candidates = [q + 2 * math.pi * k for k in range(-6, 7) if lower <= q + 2 * math.pi * k <= upper]
    return min(candidates, key=lambda c: abs(c - guess)) if candidates else None


def test_wrap_to_limits_picks_the_nearest_equivalent_angle_within_the_limits() -> None:
    rng = np.random.default_rng(6)
    for _ in range(2_000):
        n = 6
        lower = rng.uniform(-2 * math.pi, 0.5, n)
        upper = lower + rng.uniform(0.5, 4 * math.pi, n)
        q, guess = rng.uniform(-8.0, 8.0, n), rng.uniform(-7.0, 7.0, n)
        wrapped, ok = wrap_to_limits(q, guess, lower, upper)
        expected = [_nearest_within(*args) for args in zip(q, guess, lower, upper)]
        assert ok == all(e is not None for e in expected)
        for value, e, lo, hi in zip(wrapped, expected, lower, upper):
            if e is None:
                assert lo <= value <= hi  # clipped
            else:
                assert value == pytest.approx(e, abs=1e-12)


def test_backtrack_returns_the_first_armijo_step_of_the_halving_sequence() -> None:
    """merit(alpha) = (1 - 4 alpha)^2, slope -8 at 0: alpha = 1 and 0.5 fail, 0.25 reaches the minimum."""
    assert backtrack(lambda a: (1.0 - 4.0 * a) ** 2, 1.0, -8.0, SETTINGS) == 0.25
    assert backtrack(lambda a: (1.0 - a) ** 2, 1.0, -2.0, SETTINGS) == 1.0
    assert backtrack(lambda a: (1.0 - 4.0 * a) ** 2, 1.0, -8.0, SETTINGS, first=0.2) == 0.2
    # No decrease anywhere: after max_line_search_steps halvings, 0.
    calls = []
    assert backtrack(lambda a: calls.append(a) or 1.0 + a, 1.0, -1.0, SETTINGS) == 0.0
    assert calls == [0.5**k for k in range(SETTINGS.max_line_search_steps)]


def test_cap_step_scales_in_place_to_the_bound_and_keeps_the_direction() -> None:
    dq = np.array([0.3, -0.4, 1.2])  # norm 1.3
    scale = cap_step(dq, 0.5)
    assert scale == pytest.approx(0.5 / 1.3, rel=1e-15)
    assert np.linalg.norm(dq) == pytest.approx(0.5, rel=1e-15)
    np.testing.assert_allclose(dq, np.array([0.3, -0.4, 1.2]) * 0.5 / 1.3, rtol=1e-15)
    short = np.array([0.1, 0.2])
    assert cap_step(short, 0.5) == 1.0
    np.testing.assert_array_equal(short, [0.1, 0.2])


def test_wrap_to_limits() -> None:
    lower = np.array([-2 * np.pi, -np.pi])
    upper = np.array([2 * np.pi, np.pi])
    q = np.array([-1.0, -0.2])
    wrapped, inside = wrap_to_limits(q, np.array([5.0, 3.0]), lower, upper)
    np.testing.assert_allclose(wrapped, [-1.0 + 2 * np.pi, -0.2])  # joint 2: -0.2 + 2 pi would leave [-pi, pi]
    assert inside
    wrapped, _ = wrap_to_limits(np.array([0.1, 0.2]), np.array([6.2, 0.0]), lower, upper)
    np.testing.assert_allclose(wrapped, [0.1, 0.2])  # 0.1 + 2 pi is beyond 2 pi: the guess side is out of reach
    wrapped, inside = wrap_to_limits(np.array([0.0, 4.0]), np.zeros(2), lower, np.array([2 * np.pi, 0.5]))
    np.testing.assert_allclose(wrapped, [0.0, 4.0 - 2 * np.pi])
    assert inside
    wrapped, inside = wrap_to_limits(np.array([0.0, 1.0]), np.zeros(2), lower, np.array([2 * np.pi, 0.5]))
    assert not inside and wrapped[1] == 0.5


def test_lagrangian_hessian_matches_finite_differences() -> None:
    """I + d2(nu . p)/dq2 of the UR5's tool0 against central differences of Jlin(q)^T nu."""
    robot = getRobotModel("ur5")
    model, data = robot.model, robot.data
    fid = model.getFrameId("tool0")
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    rng = np.random.default_rng(16)
    h = 1e-6
    for q, nu in zip(rng.uniform(-3, 3, (5, 6)), rng.normal(size=(5, 3))):
        H = postural_lagrangian_hessian(pin.computeFrameJacobian(model, data, q, fid, lwa), nu)
        fd = np.empty((6, 6))
        for j in range(6):
            step = np.zeros(6)
            step[j] = h
            Jp = pin.computeFrameJacobian(model, data, q + step, fid, lwa)[:3]
            Jm = pin.computeFrameJacobian(model, data, q - step, fid, lwa)[:3]
            fd[:, j] = nu @ (Jp - Jm) / (2 * h)
        np.testing.assert_allclose(H - np.eye(6), fd, atol=1e-8)


def test_damping_profile() -> None:
    st = IKSettings()
    thr, scale = st.singular_value_threshold, st.damping_error_scale
    assert damping(thr, 1.0, st, levenberg=False) == 0.0
    assert damping(0.0, 1.0, st, levenberg=False) == pytest.approx(st.max_damping)
    assert damping(0.5 * thr, 1.0, st, levenberg=False) == pytest.approx(0.75 * st.max_damping)
    assert damping(0.0, 0.5 * scale, st, levenberg=False) == pytest.approx(0.25 * st.max_damping)
    assert damping(thr, 0.3, st) == pytest.approx(st.error_damping * 0.09)
    assert damping(0.0, 0.3, st) == pytest.approx(st.error_damping * 0.09 + st.max_damping)
