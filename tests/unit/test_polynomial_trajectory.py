"""Polynomial trajectories: boundary conditions, peak speeds, derivatives vs finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from base_controllers.components.polynomial_trajectory import (
    EulerOrientationTrajectory,
    PolynomialTrajectory,
    time_scaling,
)
from base_controllers.utils.math_tools import computeOrientationError, eul2Rot

P0 = np.array([0.1, -0.4, -0.3])
P1 = np.array([-0.3, 0.5, -0.5])
T = 2.5
T0 = 1.2


@pytest.mark.parametrize("poly_type", ["cubic", "quintic"])
def test_boundary_conditions(poly_type: str) -> None:
    traj = PolynomialTrajectory(P0, P1, T, poly_type, t0=T0)
    p, v, _a = traj.evaluate(T0)
    np.testing.assert_allclose(p, P0, atol=1e-15)
    np.testing.assert_allclose(v, 0.0, atol=1e-15)
    p, v, _a_end = traj.evaluate(T0 + T)
    np.testing.assert_allclose(p, P1, atol=1e-15)
    np.testing.assert_allclose(v, 0.0, atol=1e-15)
    # Just inside the interval: the quintic starts and ends with zero acceleration, the cubic does not.
    eps = 1e-9
    a_in_start = traj.evaluate(T0 + eps)[2]
    a_in_end = traj.evaluate(T0 + T - eps)[2]
    if poly_type == "quintic":
        np.testing.assert_allclose(a_in_start, 0.0, atol=1e-6)
        np.testing.assert_allclose(a_in_end, 0.0, atol=1e-6)
    else:
        np.testing.assert_allclose(a_in_start, 6.0 * (P1 - P0) / T**2, rtol=1e-6)
        np.testing.assert_allclose(a_in_end, -6.0 * (P1 - P0) / T**2, rtol=1e-6)


@pytest.mark.parametrize("poly_type", ["cubic", "quintic"])
def test_clamped_outside_the_interval(poly_type: str) -> None:
    traj = PolynomialTrajectory(P0, P1, T, poly_type, t0=T0)
    for t, expected in ((T0 - 5.0, P0), (T0 + T + 5.0, P1)):
        p, v, a = traj(t)
        np.testing.assert_array_equal(p, expected)
        np.testing.assert_array_equal(v, np.zeros(3))
        np.testing.assert_array_equal(a, np.zeros(3))


@pytest.mark.parametrize(("poly_type", "factor"), [("cubic", 1.5), ("quintic", 1.875)])
def test_peak_speed(poly_type: str, factor: float) -> None:
    traj = PolynomialTrajectory(P0, P1, T, poly_type, t0=T0)
    L = np.abs(P1 - P0)
    res = minimize_scalar(
        lambda t: -np.abs(traj.evaluate(t)[1][1]), bounds=(T0, T0 + T), method="bounded", options={"xatol": 1e-10}
    )
    assert res.x == pytest.approx(T0 + T / 2, abs=1e-6)
    np.testing.assert_allclose(np.abs(traj.evaluate(T0 + T / 2)[1]), factor * L / T, rtol=1e-12)


@pytest.mark.parametrize("poly_type", ["cubic", "quintic"])
def test_derivatives_match_finite_differences(poly_type: str) -> None:
    traj = PolynomialTrajectory(P0, P1, T, poly_type, t0=T0)
    h = 1e-6
    for t in np.linspace(T0 + 0.01, T0 + T - 0.01, 37):
        p_plus, v_plus, _ = traj.evaluate(t + h)
        p_minus, v_minus, _ = traj.evaluate(t - h)
        _, v, a = traj.evaluate(t)
        np.testing.assert_allclose(v, (p_plus - p_minus) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(a, (v_plus - v_minus) / (2 * h), atol=1e-7)


def test_profiles_are_the_closed_forms() -> None:
    for tau in np.linspace(0.0, 1.0, 11):
        s, _ds, _dds = time_scaling("cubic", tau)
        assert s == pytest.approx(3 * tau**2 - 2 * tau**3, abs=1e-14)
        s, _ds, _dds = time_scaling("quintic", tau)
        assert s == pytest.approx(10 * tau**3 - 15 * tau**4 + 6 * tau**5, abs=1e-14)


def test_invalid_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="poly_type"):
        PolynomialTrajectory(P0, P1, T, "linear")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="duration"):
        PolynomialTrajectory(P0, P1, 0.0)
    with pytest.raises(ValueError, match="same length"):
        PolynomialTrajectory(P0, P1[:2], T)
    with pytest.raises(ValueError, match="poly_type"):
        time_scaling("septic", 0.5)


@pytest.mark.parametrize("poly_type", ["cubic", "quintic"])
def test_orientation_trajectory(poly_type: str) -> None:
    """Ends on the goal rotation; omega integrates the rotation (finite differences of R)."""
    rpy0 = np.array([0.2, -0.3, 2.9])
    rpy1 = np.array([-1.9, -0.5, -0.1])
    traj = EulerOrientationTrajectory(rpy0, rpy1, T, poly_type, t0=T0)
    R_end = traj.evaluate(T0 + T)[0]
    np.testing.assert_allclose(R_end, eul2Rot(rpy1), atol=1e-12)
    np.testing.assert_allclose(traj.evaluate(T0)[0], eul2Rot(rpy0), atol=1e-12)
    h = 1e-6
    for t in np.linspace(T0 + 0.05, T0 + T - 0.05, 9):
        R_minus, R_plus = traj.evaluate(t - h)[0], traj.evaluate(t + h)[0]
        _, omega, omega_dot, _ = traj.evaluate(t)
        omega_fd = computeOrientationError(R_minus, R_plus) / (2 * h)
        np.testing.assert_allclose(omega, omega_fd, atol=1e-6)
        omega_plus, omega_minus = traj.evaluate(t + h)[1], traj.evaluate(t - h)[1]
        np.testing.assert_allclose(omega_dot, (omega_plus - omega_minus) / (2 * h), atol=1e-6)


def test_orientation_takes_the_short_way_round() -> None:
    traj = EulerOrientationTrajectory([0.0, 0.0, 3.0], [0.0, 0.0, -3.0], T)
    rpy_end = traj.evaluate(T)[3]
    assert rpy_end[2] == pytest.approx(-3.0 + 2 * np.pi)
    np.testing.assert_allclose(traj.evaluate(T)[0], eul2Rot([0.0, 0.0, -3.0]), atol=1e-12)
