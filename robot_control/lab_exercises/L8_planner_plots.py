"""Plots of exercise 3 (potential fields): the tool path among the obstacles, distances to the obstacles."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from base_controllers.components.obstacle_avoidance.convex_obstacles import BoxObstacle, CylinderObstacle
from base_controllers.utils.plot_utils import _save

if TYPE_CHECKING:
    from mpl_toolkits.mplot3d.axes3d import Axes3D

    from base_controllers.components.obstacle_avoidance.obstacle_avoidance import ObstacleAvoidance


def _draw_box(ax: Axes3D, box: BoxObstacle) -> None:
    lower, upper = np.asarray(box.lower), np.asarray(box.upper)
    xs, ys, zs = ([lower[i], upper[i]] for i in range(3))
    for x in xs:
        for y in ys:
            ax.plot([x, x], [y, y], zs, "k", lw=0.8)
    for x in xs:
        for z in zs:
            ax.plot([x, x], ys, [z, z], "k", lw=0.8)
    for y in ys:
        for z in zs:
            ax.plot(xs, [y, y], [z, z], "k", lw=0.8)


def _draw_cylinder(ax: Axes3D, cylinder: CylinderObstacle) -> None:
    theta = np.linspace(0.0, 2.0 * np.pi, 40)
    center = np.asarray(cylinder.center)
    for z in (center[2] - cylinder.height / 2, center[2] + cylinder.height / 2):
        ax.plot(
            center[0] + cylinder.radius * np.cos(theta),
            center[1] + cylinder.radius * np.sin(theta),
            np.full_like(theta, z),
            "k",
            lw=0.8,
        )
    for angle in theta[::5]:
        x, y = center[0] + cylinder.radius * np.cos(angle), center[1] + cylinder.radius * np.sin(angle)
        ax.plot([x, x], [y, y], [center[2] - cylinder.height / 2, center[2] + cylinder.height / 2], "k", lw=0.5)


def plot_tool_path(path: np.ndarray, goal: np.ndarray, planner: ObstacleAvoidance, file: Path) -> Path:
    """Tool path (world frame, m) in 3D with the planner's obstacles, the start and the goal."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(path[:, 0], path[:, 1], path[:, 2], "b", lw=1.5, label="tool0")
    ax.scatter(*path[0], color="r", s=40, label="start")
    ax.scatter(*goal, color="g", s=60, label="goal")
    for obstacle in planner.obstacles:
        if isinstance(obstacle, BoxObstacle):
            _draw_box(ax, obstacle)
        elif isinstance(obstacle, CylinderObstacle):
            _draw_cylinder(ax, obstacle)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("tool path among the obstacles (world frame)")
    return _save(fig, file)


def plot_distances(t: np.ndarray, distances: np.ndarray, planner: ObstacleAvoidance, d_0: float, file: Path) -> Path:
    """Distance (m) of every control point to every obstacle of ``planner`` vs time ``t`` (s); ``distances``:
    (ticks, control points, obstacles), ``d_0``: the influence distance, m."""
    frames = planner.control_point_frames
    names = planner.obstacle_names
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for i, frame in enumerate(frames):
        for j, name in enumerate(names):
            ax.plot(t, distances[:, i, j], lw=1.0, label=f"{frame} - {name}")
    ax.axhline(d_0, color="k", ls="--", lw=0.8, label="d_0 (field vanishes)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("distance [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title("control point to obstacle distances")
    return _save(fig, file)
