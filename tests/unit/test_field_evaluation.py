"""FieldEvaluation's derived quantities on a hand-made snapshot: 2 control points, 2 obstacles."""

from __future__ import annotations

import numpy as np
import pytest

from base_controllers.components.obstacle_avoidance.field_evaluation import FieldEvaluation
from base_controllers.components.obstacle_avoidance.potential_fields import FieldGains


def _evaluation(distances: np.ndarray, signed: np.ndarray | None = None) -> FieldEvaluation:
    n, m = distances.shape
    rng = np.random.default_rng(8)
    return FieldEvaluation(
        control_point_frames=("wrist_3_link", "tool0")[:n],
        obstacle_names=("cube", "cylinder")[:m],
        ee_index=n - 1,
        goal=np.array([0.5, 0.4, 1.2]),
        positions=np.array([[0.4, 0.3, 1.1], [0.5, 0.4, 1.05]])[:n],
        distances=distances,
        signed_distances=distances if signed is None else signed,
        closest_points=rng.normal(size=(n, m, 3)),
        normals=rng.normal(size=(n, m, 3)),
        repulsive_forces=rng.normal(size=(n, m, 3)),
        attractive_force=np.array([0.0, 0.0, 1.2]),
        tau_field=rng.normal(size=6),
        tau_gravity=np.zeros(6),
        tau_damping=rng.normal(size=6),
        tau=rng.normal(size=6),
        gains=FieldGains(),
    )


def test_goal_error_and_potentials_follow_eqs_3_and_4() -> None:
    """End-effector 0.15 m below the goal (parabolic zone, d = 0.2 m); obstacles at 0.1, 0.25 and 0.4 m."""
    ev = _evaluation(np.array([[0.1, 0.4], [0.25, 0.4]]))
    assert ev.goal_error == pytest.approx(0.15, abs=1e-15)
    np.testing.assert_array_equal(ev.ee_position, [0.5, 0.4, 1.05])
    assert ev.attractive_potential == pytest.approx(0.5 * 8.0 * 0.15**2, rel=1e-12)
    # 0.5 k_r (1/rho - 1/d_0)^2 within d_0 = 0.3 m, 0 beyond.
    expected = np.array([[0.5 * 0.1 * (1 / 0.1 - 1 / 0.3) ** 2, 0.0], [0.5 * 0.1 * (1 / 0.25 - 1 / 0.3) ** 2, 0.0]])
    np.testing.assert_allclose(ev.repulsive_potentials, expected, rtol=1e-12)
    assert ev.total_potential == pytest.approx(0.5 * 8.0 * 0.15**2 + expected.sum(), rel=1e-12)


def test_closest_pair_and_forces_by_obstacle() -> None:
    ev = _evaluation(np.array([[0.3, 0.05], [0.2, 0.12]]))
    assert ev.min_distance == 0.05
    assert ev.closest_pair() == ("wrist_3_link", "cylinder", 0.05)
    assert ev.obstacle_index("cube") == 0
    np.testing.assert_array_equal(ev.forces_of("cylinder"), ev.repulsive_forces[:, 1])
    with pytest.raises(KeyError, match=r"'table'.*cube.*cylinder"):
        ev.obstacle_index("table")


def test_control_point_forces_add_the_attraction_on_the_end_effector_only() -> None:
    ev = _evaluation(np.array([[0.3, 0.05], [0.2, 0.12]]))
    before = ev.repulsive_forces.copy()
    forces = ev.control_point_forces
    np.testing.assert_allclose(forces[0], before[0, 0] + before[0, 1], rtol=1e-15)
    np.testing.assert_allclose(forces[1], before[1, 0] + before[1, 1] + [0.0, 0.0, 1.2], rtol=1e-15)
    np.testing.assert_array_equal(ev.repulsive_forces, before)  # the snapshot is not changed


def test_locosim_tuple_lists_one_force_per_control_point() -> None:
    ev = _evaluation(np.array([[0.3, 0.05], [0.2, 0.12]]))
    tau, cube, cylinder, attractive = ev.locosim_tuple()
    assert tau is ev.tau_field and attractive is ev.attractive_force
    assert len(cube) == len(cylinder) == 2
    for k in range(2):
        np.testing.assert_array_equal(cube[k], ev.repulsive_forces[k, 0])
        np.testing.assert_array_equal(cylinder[k], ev.repulsive_forces[k, 1])


def test_without_obstacles_the_distance_is_infinite_and_there_is_no_pair() -> None:
    ev = _evaluation(np.zeros((2, 0)))
    assert ev.min_distance == float("inf")
    with pytest.raises(ValueError, match="no obstacles"):
        ev.closest_pair()
