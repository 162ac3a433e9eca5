"""Attractive (eq. 3) and repulsive (eqs. 4-5) fields: values, continuity, f = -grad U."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from base_controllers.components.obstacle_avoidance.convex_obstacles import BoxObstacle, CylinderObstacle
from base_controllers.components.obstacle_avoidance.potential_fields import (
    FieldGains,
    attractive_force,
    attractive_potential,
    repulsive_forces,
    repulsive_magnitude,
    repulsive_potential,
)

GAINS = FieldGains()
CUBE = BoxObstacle.cube(0.25, np.array([0.125, 0.75, 0.975]))
CYLINDER = CylinderObstacle(center=np.array([0.6, 0.25, 1.0]), radius=0.125, height=0.3)
GOAL = np.array([0.7, 1.1, 1.2])


def repulsion(
    obstacle: BoxObstacle | CylinderObstacle, p: np.ndarray, gains: FieldGains = GAINS
) -> tuple[np.ndarray, float]:
    """(f_r, U_r) of one obstacle at one point."""
    proximity = obstacle.proximity(p)
    force = repulsive_forces(proximity.signed_distance, proximity.normal, gains)[0]
    return force, float(repulsive_potential(proximity.signed_distance, gains)[0])


def numerical_gradient(function, p: np.ndarray, step: float = 1e-6) -> np.ndarray:
    """Central differences of a scalar function of a 3-vector."""
    gradient = np.empty(3)
    for axis in range(3):
        offset = np.zeros(3)
        offset[axis] = step
        gradient[axis] = (function(p + offset) - function(p - offset)) / (2.0 * step)
    return gradient


def test_default_gains_are_the_labs() -> None:
    assert (GAINS.k_a, GAINS.d, GAINS.k_r, GAINS.d_0) == (8.0, 0.2, 0.1, 0.3)
    assert GAINS.attractive_slope == pytest.approx(GAINS.d * GAINS.k_a)
    assert dataclasses.replace(GAINS, k_b=3.0).attractive_slope == 3.0
    assert dataclasses.replace(GAINS, k_a=5.0).attractive_slope == pytest.approx(1.0)


@pytest.mark.parametrize(
    "changes",
    [{"k_a": 0.0}, {"d": -1.0}, {"k_r": np.nan}, {"d_0": 0.0}, {"rho_min": 0.3}, {"rho_min": 0.0}, {"k_b": -1.0}],
)
def test_invalid_gains_are_refused(changes: dict) -> None:
    with pytest.raises(ValueError):
        dataclasses.replace(GAINS, **changes)


def test_attractive_field_values_in_both_zones() -> None:
    near = GOAL - np.array([0.05, -0.02, 0.1])
    np.testing.assert_allclose(attractive_force(near, GOAL, GAINS), 8.0 * (GOAL - near), rtol=1e-15)
    far = GOAL - np.array([0.6, 0.0, -0.8])  # ||e|| = 1 m
    np.testing.assert_allclose(attractive_force(far, GOAL, GAINS), 1.6 * np.array([0.6, 0.0, -0.8]), rtol=1e-14)
    assert attractive_potential(near, GOAL, GAINS) == pytest.approx(4.0 * np.sum((GOAL - near) ** 2))
    assert attractive_potential(far, GOAL, GAINS) == pytest.approx(1.6 * 0.8 + 4.0 * 0.04)


def test_attractive_field_is_continuous_at_d() -> None:
    rng = np.random.default_rng(11)
    for _ in range(20):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        inner = GOAL - (GAINS.d - 1e-10) * direction
        outer = GOAL - (GAINS.d + 1e-10) * direction
        f_in, f_out = attractive_force(inner, GOAL, GAINS), attractive_force(outer, GOAL, GAINS)
        assert np.linalg.norm(f_in - f_out) < 1e-8
        assert np.linalg.norm(f_out) == pytest.approx(GAINS.k_a * GAINS.d, rel=1e-8)
        u_in, u_out = attractive_potential(inner, GOAL, GAINS), attractive_potential(outer, GOAL, GAINS)
        assert u_in == pytest.approx(u_out, abs=1e-9)


def test_attractive_force_is_minus_the_gradient() -> None:
    rng = np.random.default_rng(12)
    for radius in (0.05, 0.15, 0.5, 1.2):
        direction = rng.normal(size=3)
        p = GOAL - radius * direction / np.linalg.norm(direction)
        gradient = numerical_gradient(lambda x: attractive_potential(x, GOAL, GAINS), p)
        np.testing.assert_allclose(attractive_force(p, GOAL, GAINS), -gradient, atol=1e-7)


def test_repulsive_magnitude_follows_eq_4() -> None:
    rho = np.array([0.02, 0.1, 0.2, 0.29])
    expected = 0.1 / rho**2 * (1.0 / rho - 1.0 / 0.3)
    np.testing.assert_allclose(repulsive_magnitude(rho, GAINS), expected, rtol=1e-14)
    assert repulsive_magnitude(np.array([0.1]), GAINS)[0] == pytest.approx(200.0 / 3.0)


def test_repulsion_vanishes_at_d0_and_is_continuous_there() -> None:
    s = np.array([GAINS.d_0 - 1e-9, GAINS.d_0, GAINS.d_0 + 1e-9, 0.5, 10.0])
    magnitude = repulsive_magnitude(s, GAINS)
    potential = repulsive_potential(s, GAINS)
    np.testing.assert_array_equal(magnitude[1:], 0.0)
    np.testing.assert_array_equal(potential[1:], 0.0)
    assert 0.0 < magnitude[0] < 1e-5
    assert 0.0 < potential[0] < 1e-15


def test_repulsion_is_capped_and_continuous_at_rho_min() -> None:
    cap = GAINS.repulsive_force_cap
    assert cap == pytest.approx(0.1 / 0.01**2 * (100.0 - 1.0 / 0.3))
    s = np.array([GAINS.rho_min + 1e-12, GAINS.rho_min, GAINS.rho_min - 1e-12, 0.0, -0.05])
    np.testing.assert_allclose(repulsive_magnitude(s, GAINS), cap, rtol=1e-8)
    potential = repulsive_potential(s, GAINS)
    assert potential[0] == pytest.approx(potential[2], abs=1e-6)
    # Linear continuation: U(s) = U(rho_min) + cap (rho_min - s).
    np.testing.assert_allclose(potential[3:], GAINS.repulsive_potential_cap + cap * (GAINS.rho_min - s[3:]), rtol=1e-14)


@pytest.mark.parametrize("obstacle", (CUBE, CYLINDER), ids=lambda o: o.name)
def test_repulsive_force_is_minus_the_gradient_outside(obstacle: BoxObstacle | CylinderObstacle) -> None:
    """f_r = -grad U_r with grad rho = (p - y)/rho (eq. 5 is exact for convex obstacles)."""
    rng = np.random.default_rng(13)
    checked = 0
    while checked < 30:
        p = obstacle.center + rng.uniform(-0.45, 0.45, 3)
        distance = obstacle.proximity(p).distance[0]
        if not 0.03 < distance < GAINS.d_0 - 0.01:
            continue
        force, _ = repulsion(obstacle, p)
        gradient = numerical_gradient(lambda x: repulsion(obstacle, x)[1], p)
        np.testing.assert_allclose(force, -gradient, rtol=1e-6, atol=1e-6)
        checked += 1


@pytest.mark.parametrize("obstacle", (CUBE, CYLINDER), ids=lambda o: o.name)
def test_repulsive_force_is_minus_the_gradient_inside(obstacle: BoxObstacle | CylinderObstacle) -> None:
    """Inside, the continued field is -grad of U_r(signed distance) wherever the nearest face is unique."""
    rng = np.random.default_rng(14)
    for _ in range(20):
        p = obstacle.center + rng.uniform(-0.1, 0.1, 3)
        force, _ = repulsion(obstacle, p)
        gradient = numerical_gradient(lambda x: repulsion(obstacle, x)[1], p, step=1e-7)
        np.testing.assert_allclose(force, -gradient, rtol=1e-5)
        assert np.linalg.norm(force) == pytest.approx(GAINS.repulsive_force_cap)


@pytest.mark.parametrize(
    ("obstacle", "surface_point", "outward"),
    [
        (CUBE, np.array([0.2, 0.7, 1.1]), np.array([0.0, 0.0, 1.0])),
        (CUBE, np.array([0.0, 0.8, 1.0]), np.array([-1.0, 0.0, 0.0])),
        (CYLINDER, np.array([0.6, 0.375, 1.0]), np.array([0.0, 1.0, 0.0])),
        (CYLINDER, np.array([0.62, 0.23, 0.85]), np.array([0.0, 0.0, -1.0])),
    ],
)
def test_repulsive_force_is_continuous_across_a_face(
    obstacle: BoxObstacle | CylinderObstacle, surface_point: np.ndarray, outward: np.ndarray
) -> None:
    """Just outside, on, and just inside a face: the same capped force along the outward normal."""
    expected = GAINS.repulsive_force_cap * outward
    for offset in (1e-4, 1e-9, 0.0, -1e-9, -1e-4):
        force, _ = repulsion(obstacle, surface_point + offset * outward)
        np.testing.assert_allclose(force, expected, rtol=1e-9, atol=1e-9)
