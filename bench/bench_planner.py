#!/usr/bin/env python3
"""Potential-field planner tick: closed-form closest points against Locosim's per-point cvxpy solves.

Rows (``run() -> list[dict]``, printed as JSON by ``__main__``):

- ``planner_tick``: one full tick of ``ObstacleAvoidance`` at the lab's
  configuration (FK and Jacobians of the 5 control points, 10 closest points,
  forces, torques with gravity and damping), median and p99 over many ticks.
  Baseline: the same tick with each closest point solved as the lab's convex
  program (eq. 6) by cvxpy, a fresh problem per point with the default solver
  (as Locosim does). ratio = baseline / ours.
- ``planner_scaling``: tick time for 1, 5, 20, 50 control points x 1, 2, 10
  obstacles, and the least-squares fit t = c0 + c_p n_points + c_o n_obstacles
  + c_po n_points n_obstacles; ``ours_us`` is c_po, the cost per (point x obstacle).

Nothing here fails on a time.
"""

from __future__ import annotations

import gc
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

from base_controllers.components.obstacle_avoidance.convex_obstacles import BoxObstacle, CylinderObstacle
from base_controllers.components.obstacle_avoidance.obstacle_avoidance import ObstacleAvoidance
from base_controllers.components.obstacle_avoidance.potential_fields import attractive_force, repulsive_magnitude
from base_controllers.utils.robot_model import CONTROL_POINT_FRAMES, getRobotModel

# Locosim's convex program, the baseline, is the tests' reference (tests/tools).
sys.path.append(str(Path(__file__).resolve().parents[1] / "tests" / "tools"))
from convex_program import solve_closest_point

Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
GOAL = np.array([0.7, 1.1, 1.2])
OURS_REPEATS = 5000
BASELINE_REPEATS = 20
SCALING_REPEATS = 2000
SCALING_POINTS = (1, 5, 20, 50)
SCALING_OBSTACLES = (1, 2, 10)


def lab_obstacles() -> list[BoxObstacle | CylinderObstacle]:
    """The lab's cube and cylinder, world frame (ERRATA)."""
    return [
        BoxObstacle.cube(0.25, [0.125, 0.75, 0.975], name="cube"),
        CylinderObstacle(center=[0.6, 0.25, 1.0], radius=0.125, height=0.3, name="cylinder"),
    ]


def many_obstacles(count: int) -> list[BoxObstacle | CylinderObstacle]:
    """``count`` obstacles: the lab's two, then alternating boxes and cylinders around the arm."""
    obstacles = lab_obstacles()[:count]
    rng = np.random.default_rng(31)
    while len(obstacles) < count:
        center = np.array([0.5, 0.35, 1.2]) + rng.uniform(-0.6, 0.6, 3)
        index = len(obstacles)
        if index % 2 == 0:
            obstacles.append(BoxObstacle(center=center, size=rng.uniform(0.05, 0.3, 3), name=f"box{index}"))
        else:
            radius, height = rng.uniform(0.03, 0.15), rng.uniform(0.1, 0.4)
            obstacles.append(CylinderObstacle(center=center, radius=radius, height=height, name=f"cylinder{index}"))
    return obstacles


def robot_with_points(count: int) -> tuple[pin.RobotWrapper, tuple[str, ...]]:
    """The UR5 model with ``count`` control points: tool0 first, then the lab's, then extra frames on the links."""
    robot = getRobotModel("ur5")
    frames = list(CONTROL_POINT_FRAMES[:count])
    rng = np.random.default_rng(32)
    model = robot.model
    while len(frames) < count:
        joint = int(rng.integers(2, model.njoints))
        placement = pin.SE3(np.eye(3), rng.uniform(-0.2, 0.2, 3))
        name = f"extra_point_{len(frames)}"
        model.addFrame(pin.Frame(name, joint, model.getFrameId("base_link"), placement, pin.FrameType.OP_FRAME))
        frames.append(name)
    robot.rebuildData()
    return robot, tuple(frames)


def tick_configurations(count: int) -> list[np.ndarray]:
    """Joint states near q0 (a typical tick is never twice the same state)."""
    rng = np.random.default_rng(33)
    return [Q0 + rng.uniform(-0.05, 0.05, 6) for _ in range(count)]


def time_calls(call: Callable[[int], object], repeats: int, warmup: int = 2000) -> np.ndarray:
    """Wall time of ``call(i)`` for i in range(repeats), in us (garbage collector paused).

    ``warmup`` untimed calls first: the planner runs continuously at 1 kHz, so the
    steady state is the relevant figure (the first ticks of a process are slower).
    """
    for i in range(warmup):
        call(i % repeats)
    samples = np.empty(repeats)
    enabled = gc.isenabled()
    gc.disable()
    try:
        for i in range(repeats):
            start = time.perf_counter_ns()
            call(i)
            samples[i] = (time.perf_counter_ns() - start) * 1e-3
    finally:
        if enabled:
            gc.enable()
    return samples


class LocosimTick:
    """The tick as Locosim computes it: one freshly built cvxpy problem per closest point (eq. 6)."""

    def __init__(self, planner: ObstacleAvoidance) -> None:
        self._planner = planner
        self._model = planner.robot.model
        self._data = self._model.createData()

    def __call__(self, q: np.ndarray, qd: np.ndarray, goal: np.ndarray) -> np.ndarray:
        planner, gains = self._planner, self._planner.gains
        planner.setJointState(q, qd)
        positions = planner.control_point_positions
        jacobians = planner.control_point_jacobians
        tau = pin.computeGeneralizedGravity(self._model, self._data, q).copy() - planner.damping * qd
        for k, p in enumerate(positions):
            force = attractive_force(p, goal, gains) if k == 0 else np.zeros(3)
            for obstacle in planner.obstacles:
                distance, closest = solve_closest_point(obstacle, p, objective="norm")
                if distance < gains.d_0:
                    force += repulsive_magnitude(np.array([distance]), gains)[0] * (p - closest) / distance
            tau += jacobians[k].T @ force
        return tau


def planner_tick_row() -> dict:
    planner = ObstacleAvoidance(obstacles=lab_obstacles())
    configurations = tick_configurations(OURS_REPEATS)
    qd = np.full(6, 0.1)

    def ours(i: int) -> np.ndarray:
        planner.setJointState(configurations[i], qd)
        return planner.computeTorques(None, GOAL)

    ours_us = time_calls(ours, OURS_REPEATS)
    baseline = LocosimTick(planner)
    baseline_us = time_calls(lambda i: baseline(configurations[i], qd, GOAL), BASELINE_REPEATS, warmup=2)
    gap = max(float(np.max(np.abs(baseline(q, qd, GOAL) - ours(i)))) for i, q in enumerate(configurations[:5]))
    ours_median, baseline_median = float(np.median(ours_us)), float(np.median(baseline_us))
    block_medians = np.median(ours_us.reshape(10, -1), axis=1)
    return {
        "name": "planner_tick",
        "ours_us": ours_median,
        "baseline_us": baseline_median,
        "ratio": baseline_median / ours_median,
        "p99_us": float(np.percentile(ours_us, 99)),
        "n": OURS_REPEATS,
        "note": (
            f"5 control points x 2 obstacles, FK + Jacobians + 10 closest points + forces + g(q) - B qd; "
            f"baseline = fresh cvxpy problem per closest point, default solver, {BASELINE_REPEATS} ticks "
            f"(p99 {np.percentile(baseline_us, 99):,.0f} us); max |tau_ours - tau_baseline| = {gap:.1e} N m; "
            f"medians of 10 consecutive blocks {block_medians.min():.0f}-{block_medians.max():.0f} us (shared machine)"
        ),
        "baseline_p99_us": float(np.percentile(baseline_us, 99)),
        "baseline_n": BASELINE_REPEATS,
        "max_tau_gap_nm": gap,
    }


def planner_scaling_row() -> dict:
    configurations = tick_configurations(SCALING_REPEATS)
    qd = np.full(6, 0.1)
    grid: dict[str, float] = {}
    design, times = [], []
    for n_points in SCALING_POINTS:
        robot, frames = robot_with_points(n_points)
        for n_obstacles in SCALING_OBSTACLES:
            planner = ObstacleAvoidance(robot, control_points=frames, obstacles=many_obstacles(n_obstacles))

            def tick(i: int, planner: ObstacleAvoidance = planner) -> np.ndarray:
                planner.setJointState(configurations[i], qd)
                return planner.computeTorques(None, GOAL)

            median = float(np.median(time_calls(tick, SCALING_REPEATS)))
            grid[f"{n_points}x{n_obstacles}"] = median
            design.append([1.0, n_points, n_obstacles, n_points * n_obstacles])
            times.append(median)
    coefficients, *_ = np.linalg.lstsq(np.array(design), np.array(times), rcond=None)
    c0, c_point, c_obstacle, c_pair = (float(c) for c in coefficients)
    cells = ", ".join(f"{key}: {value:.0f}" for key, value in grid.items())
    return {
        "name": "planner_scaling",
        "ours_us": c_pair,
        "baseline_us": None,
        "ratio": None,
        "p99_us": None,
        "n": SCALING_REPEATS,
        "note": (
            f"median tick us (points x obstacles) {cells}; fit t = {c0:.1f} + {c_point:.2f} n_p + "
            f"{c_obstacle:.2f} n_o + {c_pair:.3f} n_p n_o us"
        ),
        "grid_us": grid,
        "fit_us": {"constant": c0, "per_point": c_point, "per_obstacle": c_obstacle, "per_point_obstacle": c_pair},
    }


def run() -> list[dict]:
    """The planner's benchmark rows."""
    return [planner_tick_row(), planner_scaling_row()]


if __name__ == "__main__":
    json.dump(run(), sys.stdout, indent=2)
    sys.stdout.write("\n")
