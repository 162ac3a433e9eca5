"""The lab's convex program (eq. 6) for a closest point, solved by a general solver (cvxpy).

    y* = argmin_y ||p - y||^2   s.t.   A y <= b           (box)
                                       ||C y + d|| <= f,  G y <= h   (vertical cylinder)

This is how Locosim computes closest points (a few ms per solve). The
planner uses the closed forms of ``convex_obstacles``; this module is the
reference they are tested and benchmarked against. cvxpy is imported when a
problem is built, so the planner itself does not need it. A tool of the tests
(``tests/tools``), also used by ``bench/bench_planner.py``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from base_controllers.components.obstacle_avoidance.convex_obstacles import (
    BoxObstacle,
    ConvexObstacle,
    CylinderObstacle,
)

#: Clarabel settings for closest points off the surface accurate to ~1e-9 m
#: (cvxpy's defaults give ~1e-9 .. 1e-4 m; much tighter ends "optimal_inaccurate").
TIGHT_CLARABEL: dict[str, Any] = {
    "solver": "CLARABEL",
    "tol_gap_abs": 1e-12,
    "tol_gap_rel": 1e-12,
    "tol_feas": 1e-12,
    "tol_ktratio": 1e-10,
    "max_iter": 400,
}


class ConvexProgramError(RuntimeError):
    """The solver did not return an optimal solution."""


def _cvxpy() -> Any:
    try:
        import cvxpy
    except ImportError as error:
        raise ImportError("the convex-program reference needs cvxpy (a test/benchmark dependency)") from error
    return cvxpy


def obstacle_constraints(obstacle: ConvexObstacle, y: Any) -> list[Any]:
    """cvxpy constraints 'y in obstacle' in the lab's form (eq. 6)."""
    cp = _cvxpy()
    if isinstance(obstacle, BoxObstacle):
        a, b = obstacle.halfspaces()
        return [a @ y <= b]
    if isinstance(obstacle, CylinderObstacle):
        c, d, f = obstacle.second_order_cone()
        g, h = obstacle.halfspaces()
        return [cp.norm(c @ y + d, 2) <= f, g @ y <= h]
    raise TypeError(f"no convex-program form for {type(obstacle).__name__}")


def solve_closest_point(
    obstacle: ConvexObstacle, point: np.ndarray, objective: str = "squared", **solve_options: Any
) -> tuple[float, np.ndarray]:
    """(distance, closest point) from a freshly built and solved eq. 6 (as Locosim does).

    Args:
        obstacle: a box or vertical cylinder.
        point: the query point p, (3,), m.
        objective: "squared" (||p - y||^2, a QP/SOCP) or "norm" (||p - y||, Locosim's form).
        solve_options: passed to ``cvxpy.Problem.solve`` (e.g. ``**TIGHT_CLARABEL``).
    """
    cp = _cvxpy()
    p = np.asarray(point, dtype=float).reshape(3)
    y = cp.Variable(3)
    problem = cp.Problem(cp.Minimize(_cost(cp, y, p, objective)), obstacle_constraints(obstacle, y))
    problem.solve(**solve_options)
    return _result(problem, y, p)


class ParametricClosestPoint:
    """Eq. 6 for one obstacle built once with p as a cvxpy Parameter; ``solve(p)`` re-solves it.

    ``objective`` as in ``solve_closest_point``. With an interior-point solver
    and a gap tolerance eps, the squared objective leaves ~sqrt(eps) in y for
    points on the surface (optimum 0) and is accurate elsewhere; the norm
    objective is accurate on the surface and less so away from it.
    """

    def __init__(self, obstacle: ConvexObstacle, objective: str = "squared", **solve_options: Any) -> None:
        cp = _cvxpy()
        self._point = cp.Parameter(3)
        self._y = cp.Variable(3)
        cost = cp.Minimize(_cost(cp, self._y, self._point, objective))
        self._problem = cp.Problem(cost, obstacle_constraints(obstacle, self._y))
        self._options = solve_options

    def solve(self, point: np.ndarray) -> tuple[float, np.ndarray]:
        """(distance, closest point) of the obstacle to ``point`` ((3,), m)."""
        p = np.asarray(point, dtype=float).reshape(3)
        self._point.value = p
        self._problem.solve(**self._options)
        return _result(self._problem, self._y, p)


def _cost(cp: Any, y: Any, p: Any, objective: str) -> Any:
    if objective == "squared":
        return cp.sum_squares(y - p)
    if objective == "norm":
        return cp.norm(y - p, 2)
    raise ValueError(f"objective must be 'squared' or 'norm', got {objective!r}")


def _result(problem: Any, y: Any, p: np.ndarray) -> tuple[float, np.ndarray]:
    if problem.status != "optimal" or y.value is None:
        raise ConvexProgramError(f"closest-point program for p={p.tolist()} ended with status {problem.status!r}")
    closest = np.asarray(y.value, dtype=float).copy()
    return float(np.linalg.norm(p - closest)), closest
