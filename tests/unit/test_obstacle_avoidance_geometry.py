"""Closed-form closest points of the box and the vertical cylinder against independent solutions.

References: the lab's convex program (eq. 6) solved by cvxpy/Clarabel at tight
tolerances; scipy's bounded least squares (BVLS) for the box; a KKT
certificate (feasibility + normal-cone residual, which bounds the error of a
projection) for the cylinder; the variational inequality <p - y, z - y> <= 0
over sampled z in the obstacle.
"""

from __future__ import annotations

import numpy as np
import pytest
from convex_program import (  # tests/tools, on sys.path by tests/conftest.py
    TIGHT_CLARABEL,
    ParametricClosestPoint,
    solve_closest_point,
)
from scipy.optimize import lsq_linear, nnls

from base_controllers.components.obstacle_avoidance.convex_obstacles import (
    BoxObstacle,
    CylinderObstacle,
    Proximity,
)
from base_controllers.components.obstacle_avoidance.obstacle_collection import ObstacleCollection
from base_controllers.components.obstacle_avoidance.vertical_prisms import UNBOUNDED, VerticalPrisms

# The lab's obstacles, world frame (ERRATA: Locosim's values).
CUBE = BoxObstacle.cube(0.25, np.array([0.125, 0.75, 0.975]))
CYLINDER = CylinderObstacle(center=np.array([0.6, 0.25, 1.0]), radius=0.125, height=0.3)
# A non-cubic box and a tall thin cylinder exercise other face/side orderings.
SLAB = BoxObstacle(center=np.array([-0.2, 0.1, 0.4]), size=np.array([0.5, 0.1, 0.3]), name="slab")
POLE = CylinderObstacle(center=np.array([0.3, -0.4, 0.2]), radius=0.05, height=0.8, name="pole")

BOXES = (CUBE, SLAB)
CYLINDERS = (CYLINDER, POLE)


# ----------------------------------------------------------------------------- point sets


def box_points(box: BoxObstacle, rng: np.random.Generator, per_region: int = 8) -> dict[str, np.ndarray]:
    """Points outside (every one of the 26 face/edge/corner regions), on and inside the box."""
    lo, hi = box.lower, box.upper
    margin = 0.35
    outside = []
    for region in np.ndindex(3, 3, 3):
        if region == (1, 1, 1):
            continue
        for _ in range(per_region):
            point = np.empty(3)
            for axis, side in enumerate(region):
                if side == 0:
                    point[axis] = rng.uniform(lo[axis] - margin, lo[axis] - 1e-6)
                elif side == 2:
                    point[axis] = rng.uniform(hi[axis] + 1e-6, hi[axis] + margin)
                else:
                    point[axis] = rng.uniform(lo[axis], hi[axis])
            outside.append(point)
    inside = rng.uniform(lo + 1e-6, hi - 1e-6, size=(40, 3))
    surface = rng.uniform(lo, hi, size=(40, 3))
    axes = rng.integers(0, 3, size=40)
    upper = rng.integers(0, 2, size=40).astype(bool)
    surface[np.arange(40), axes] = np.where(upper, hi[axes], lo[axes])
    corners = np.array([[lo[0], hi[1], lo[2]], hi, lo])
    return {"outside": np.array(outside), "surface": np.vstack((surface, corners)), "inside": inside}


def cylinder_points(cyl: CylinderObstacle, rng: np.random.Generator, per_region: int = 20) -> dict[str, np.ndarray]:
    """Points outside (side, caps, rims, over and under the axis), on and inside the cylinder."""
    c, radius, half = cyl.center, cyl.radius, 0.5 * cyl.height
    margin = 0.35

    def at(r: np.ndarray, theta: np.ndarray, z: np.ndarray) -> np.ndarray:
        return c + np.column_stack((r * np.cos(theta), r * np.sin(theta), z))

    def angles(n: int) -> np.ndarray:
        return rng.uniform(-np.pi, np.pi, n)

    n = per_region
    above = rng.uniform(half + 1e-6, half + margin, n)
    below = rng.uniform(-half - margin, -half - 1e-6, n)
    outside = np.vstack(
        (
            at(rng.uniform(radius + 1e-6, radius + margin, n), angles(n), rng.uniform(-half, half, n)),  # side
            at(rng.uniform(0.0, radius, n), angles(n), above),  # over the top cap
            at(rng.uniform(0.0, radius, n), angles(n), below),  # under the bottom cap
            at(rng.uniform(radius + 1e-6, radius + margin, n), angles(n), above),  # top rim
            at(rng.uniform(radius + 1e-6, radius + margin, n), angles(n), below),  # bottom rim
            at(np.zeros(n), np.zeros(n), above),  # exactly over the axis
            at(np.zeros(n), np.zeros(n), below),  # exactly under the axis
        )
    )
    surface = np.vstack(
        (
            at(np.full(n, radius), angles(n), rng.uniform(-half, half, n)),
            at(rng.uniform(0.0, radius, n), angles(n), np.full(n, half)),
            at(rng.uniform(0.0, radius, n), angles(n), np.full(n, -half)),
            at(np.full(n, radius), angles(n), np.full(n, half)),
            c + np.array([[0.0, 0.0, half], [0.0, 0.0, -half]]),
        )
    )
    inside = at(
        radius * np.sqrt(rng.uniform(0.0, 0.999, 3 * n)), angles(3 * n), rng.uniform(-half + 1e-6, half - 1e-6, 3 * n)
    )
    inside = np.vstack((inside, c, c + np.array([0.0, 0.0, 0.5 * half])))
    return {"outside": outside, "surface": surface, "inside": inside}


def contains(obstacle: BoxObstacle | CylinderObstacle, p: np.ndarray, tol: float = 0.0) -> bool:
    """Membership from the lab's constraint form (eq. 6), not from the closed form."""
    if isinstance(obstacle, BoxObstacle):
        a, b = obstacle.halfspaces()
        return bool(np.all(a @ p <= b + tol))
    c, d, f = obstacle.second_order_cone()
    g, h = obstacle.halfspaces()
    return bool(np.linalg.norm(c @ p + d) <= f + tol and np.all(g @ p <= h + tol))


def all_points(obstacle: BoxObstacle | CylinderObstacle, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return box_points(obstacle, rng) if isinstance(obstacle, BoxObstacle) else cylinder_points(obstacle, rng)


# ----------------------------------------------------------------------------- references


def cylinder_kkt_error(cyl: CylinderObstacle, p: np.ndarray, y: np.ndarray) -> float:
    """Bound on ||y - proj(p)|| from a KKT certificate of the lab's constraint form.

    If y is feasible and p - y = n + e with n in the normal cone at y, then
    y = proj(y + n) and, projections being non-expansive, ||y - proj(p)|| <= ||e||.
    Returns ||e|| (plus any infeasibility).
    """
    c, d, f = cyl.second_order_cone()
    g, h = cyl.halfspaces()
    side = c @ y + d
    values = np.concatenate(([np.linalg.norm(side) - f], g @ y - h))
    infeasibility = max(float(values.max()), 0.0)
    normals = [c.T @ side / np.linalg.norm(side)] if values[0] >= -1e-10 else []
    normals += [g[i] for i in range(2) if values[1 + i] >= -1e-10]
    residual = p - y
    if not normals:
        return float(np.linalg.norm(residual)) + infeasibility
    _, error = nnls(np.column_stack(normals), residual)
    return float(error) + infeasibility


def sample_obstacle(obstacle: BoxObstacle | CylinderObstacle, rng: np.random.Generator, n: int) -> np.ndarray:
    """Points z of the obstacle: interior, boundary and extreme points."""
    if isinstance(obstacle, BoxObstacle):
        interior = rng.uniform(obstacle.lower, obstacle.upper, size=(n, 3))
        corners = np.ndindex(2, 2, 2)
        vertices = np.array([np.where(np.array(bits, dtype=bool), obstacle.upper, obstacle.lower) for bits in corners])
        return np.vstack((interior, vertices))
    theta = rng.uniform(-np.pi, np.pi, n)
    radius = obstacle.radius * np.sqrt(rng.uniform(0.0, 1.0, n))
    z = rng.uniform(-0.5, 0.5, n) * obstacle.height
    rim_theta = np.linspace(-np.pi, np.pi, 64, endpoint=False)
    rim = np.column_stack(
        (
            obstacle.radius * np.cos(np.tile(rim_theta, 2)),
            obstacle.radius * np.sin(np.tile(rim_theta, 2)),
            np.repeat([-0.5, 0.5], 64) * obstacle.height,
        )
    )
    return obstacle.center + np.vstack((np.column_stack((radius * np.cos(theta), radius * np.sin(theta), z)), rim))


# ----------------------------------------------------------------------------- tests


# On the surface the optimum of eq. 6 is 0: there the norm objective is the accurate
# form for an interior-point solver (see ParametricClosestPoint).
SURFACE_CLARABEL = {
    "solver": "CLARABEL",
    "tol_gap_abs": 1e-10,
    "tol_gap_rel": 1e-10,
    "tol_feas": 1e-10,
    "tol_ktratio": 1e-8,
}


@pytest.mark.parametrize("obstacle", BOXES + CYLINDERS, ids=lambda o: o.name)
def test_closed_form_matches_the_convex_program(obstacle: BoxObstacle | CylinderObstacle) -> None:
    """Eq. 6 by cvxpy (Clarabel at tight tolerances) agrees to 1e-8 m outside, on and inside."""
    programs = {
        "outside": ParametricClosestPoint(obstacle, **TIGHT_CLARABEL),
        "inside": ParametricClosestPoint(obstacle, **TIGHT_CLARABEL),
        "surface": ParametricClosestPoint(obstacle, objective="norm", **SURFACE_CLARABEL),
    }
    points = all_points(obstacle, seed=1)
    count = 0
    for kind, group in points.items():
        ours = obstacle.proximity(group)
        for p, y, d in zip(group, ours.closest_point, ours.distance):
            d_ref, y_ref = programs[kind].solve(p)
            assert np.max(np.abs(y - y_ref)) < 1e-8, (kind, p, y, y_ref)
            assert abs(d - d_ref) < 1e-8, (kind, p, d, d_ref)
            count += 1
    assert count > 200


def test_locosim_style_fresh_solve_agrees_at_default_tolerances() -> None:
    """A fresh cvxpy problem per point with the default solver (Locosim's way) agrees to ~1e-4 m."""
    rng = np.random.default_rng(2)
    for obstacle in (CUBE, CYLINDER):
        group = all_points(obstacle, seed=3)["outside"][rng.choice(100, size=5, replace=False)]
        ours = obstacle.proximity(group)
        for p, y in zip(group, ours.closest_point):
            _, y_ref = solve_closest_point(obstacle, p, objective="norm")
            assert np.max(np.abs(y - y_ref)) < 1e-4


@pytest.mark.parametrize("box", BOXES, ids=lambda o: o.name)
def test_box_matches_bounded_least_squares(box: BoxObstacle) -> None:
    """scipy's BVLS (an active-set solver) gives the same closest point to 1e-9 m."""
    for kind, group in all_points(box, seed=4).items():
        ours = box.proximity(group)
        for p, y in zip(group, ours.closest_point):
            reference = lsq_linear(np.eye(3), p, bounds=(box.lower, box.upper), method="bvls", tol=1e-15).x
            assert np.max(np.abs(y - reference)) < 1e-9, (kind, p)


@pytest.mark.parametrize("cyl", CYLINDERS, ids=lambda o: o.name)
def test_cylinder_kkt_certificate(cyl: CylinderObstacle) -> None:
    """The cylinder's closest points satisfy the KKT conditions of eq. 6 to 1e-9 m."""
    for kind, group in all_points(cyl, seed=5).items():
        ours = cyl.proximity(group)
        for p, y in zip(group, ours.closest_point):
            assert cylinder_kkt_error(cyl, p, y) < 1e-9, (kind, p, y)


@pytest.mark.parametrize("obstacle", BOXES + CYLINDERS, ids=lambda o: o.name)
def test_variational_inequality(obstacle: BoxObstacle | CylinderObstacle) -> None:
    """<p - y, z - y> <= 0 for sampled z in the obstacle: no point of it is closer than y."""
    rng = np.random.default_rng(6)
    samples = sample_obstacle(obstacle, rng, 2000)
    group = all_points(obstacle, seed=7)["outside"]
    ours = obstacle.proximity(group)
    for p, y, d in zip(group, ours.closest_point, ours.distance):
        assert contains(obstacle, y, tol=1e-12)
        assert np.max((samples - y) @ (p - y)) <= 1e-12
        assert np.min(np.linalg.norm(samples - p, axis=1)) >= d - 1e-12


@pytest.mark.parametrize("obstacle", BOXES + CYLINDERS, ids=lambda o: o.name)
def test_outside_distance_and_normal(obstacle: BoxObstacle | CylinderObstacle) -> None:
    group = all_points(obstacle, seed=8)["outside"]
    ours = obstacle.proximity(group)
    assert not any(contains(obstacle, p) for p in group)
    np.testing.assert_allclose(ours.distance, np.linalg.norm(group - ours.closest_point, axis=1), atol=1e-15)
    np.testing.assert_array_equal(ours.signed_distance, ours.distance)
    np.testing.assert_allclose(ours.normal * ours.distance[:, None], group - ours.closest_point, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(ours.normal, axis=1), 1.0, atol=1e-14)


def _independent_depth_and_normal(obstacle: BoxObstacle | CylinderObstacle, p: np.ndarray) -> tuple[float, np.ndarray]:
    """Depth below the nearest face and its outward normal, from the constraint form."""
    if isinstance(obstacle, BoxObstacle):
        a, b = obstacle.halfspaces()
        margins = b - a @ p
        return float(margins.min()), a[int(np.argmin(margins))]
    c, d, f = obstacle.second_order_cone()
    g, h = obstacle.halfspaces()
    side = c @ p + d
    margins = np.concatenate(([f - np.linalg.norm(side)], h - g @ p))
    nearest = int(np.argmin(margins))
    if nearest == 0:
        radial = np.linalg.norm(side)
        # On the axis every horizontal direction is nearest: the documented choice is +x.
        return float(margins[0]), c.T @ side / radial if radial > 0.0 else np.array([1.0, 0.0, 0.0])
    return float(margins[nearest]), g[nearest - 1]


@pytest.mark.parametrize("obstacle", BOXES + CYLINDERS, ids=lambda o: o.name)
def test_inside_and_on_the_surface(obstacle: BoxObstacle | CylinderObstacle) -> None:
    """Distance 0, y = p, signed distance = -depth and the nearest face's outward normal."""
    points = all_points(obstacle, seed=9)
    for kind in ("inside", "surface"):
        group = points[kind]
        ours = obstacle.proximity(group)
        np.testing.assert_array_equal(ours.distance, 0.0)
        np.testing.assert_array_equal(ours.closest_point, group)
        for p, normal, signed in zip(group, ours.normal, ours.signed_distance):
            depth, face_normal = _independent_depth_and_normal(obstacle, p)
            assert abs(signed + max(depth, 0.0)) < 1e-12, (kind, p)
            assert np.linalg.norm(normal) == pytest.approx(1.0, abs=1e-14)
            if kind == "inside":
                np.testing.assert_allclose(normal, face_normal, atol=1e-12)


def test_tie_breaks_are_documented_choices() -> None:
    """The centre of a cube is equally deep below all faces: +x wins; on the cylinder's axis, a cap or +x."""
    centre = CUBE.proximity(CUBE.center)
    np.testing.assert_array_equal(centre.normal[0], [1.0, 0.0, 0.0])
    assert centre.signed_distance[0] == pytest.approx(-0.125)
    pole_axis = POLE.proximity(POLE.center)  # side (0.05) nearer than the caps (0.4): +x
    np.testing.assert_array_equal(pole_axis.normal[0], [1.0, 0.0, 0.0])
    cylinder_axis = CYLINDER.proximity(CYLINDER.center + np.array([0.0, 0.0, 0.1]))  # upper cap nearest
    np.testing.assert_array_equal(cylinder_axis.normal[0], [0.0, 0.0, 1.0])


def test_single_point_and_batch_agree() -> None:
    group = all_points(CYLINDER, seed=10)["outside"][:20]
    batch = CYLINDER.proximity(group)
    for i, p in enumerate(group):
        single = CYLINDER.proximity(p)
        assert isinstance(single, Proximity)
        np.testing.assert_array_equal(single.closest_point[0], batch.closest_point[i])


@pytest.mark.parametrize(
    "build",
    [
        lambda: BoxObstacle.cube(-0.1, [0.0, 0.0, 0.0]),
        lambda: BoxObstacle(center=[0.0, 0.0], size=[1.0, 1.0, 1.0]),
        lambda: BoxObstacle(center=[0.0, 0.0, 0.0], size=[1.0, 0.0, 1.0]),
        lambda: CylinderObstacle(center=[0.0, 0.0, np.nan], radius=0.1, height=0.2),
        lambda: CylinderObstacle(center=[0.0, 0.0, 0.0], radius=0.0, height=0.2),
        lambda: CylinderObstacle(center=[0.0, 0.0, 0.0], radius=0.1, height=-1.0),
    ],
)
def test_invalid_obstacles_are_refused(build) -> None:
    with pytest.raises(ValueError):
        build()


def test_query_shape_is_checked() -> None:
    with pytest.raises(ValueError, match="shape"):
        CUBE.proximity(np.zeros((4, 2)))


def test_batched_prisms_equal_the_single_obstacle_queries() -> None:
    """One pass over several boxes and cylinders gives each obstacle's own result in its column."""
    obstacles = (CUBE, CYLINDER, SLAB, POLE)
    collection = ObstacleCollection(obstacles)
    rng = np.random.default_rng(11)
    points = np.vstack([np.vstack(list(all_points(o, seed=12).values())) for o in obstacles])
    points = np.vstack((points, rng.uniform(-1.0, 1.5, size=(200, 3))))
    batched = collection.proximity(points)
    assert batched.distance.shape == (points.shape[0], 4)
    for column, obstacle in enumerate(obstacles):
        single = obstacle.proximity(points)
        for batch_array, single_array in zip(batched, single):
            np.testing.assert_array_equal(batch_array[:, column], single_array)


def test_a_prism_needs_a_bounded_cross_section() -> None:
    with pytest.raises(ValueError, match="bounded cross-section"):
        VerticalPrisms([[0.0, 0.0, 0.0]], [[UNBOUNDED, UNBOUNDED]], [UNBOUNDED], [0.1])
    with pytest.raises(ValueError, match="positive"):
        VerticalPrisms([[0.0, 0.0, 0.0]], [[0.1, -0.1]], [UNBOUNDED], [0.1])
