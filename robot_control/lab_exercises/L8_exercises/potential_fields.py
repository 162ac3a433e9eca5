"""Exercise 3: potential-field planning of tool0 to ``des_ee_goal`` around the world's obstacles (torque mode).

The obstacles are those of the world the simulator runs (``obstacle: true``
in ``ros_impedance_controller/worlds/<world>.yaml``; tavolo_obstacles by
default): the planner reads the same file. The goal and the obstacles are in
the world frame, m; the planner's joint torques go out as ``tau_ffwd`` with
the PD gains zeroed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lab_exercises.L8_exercises.exercise import Exercise

if TYPE_CHECKING:
    from base_controllers.components.obstacle_avoidance.convex_obstacles import ConvexObstacle
    from lab_exercises.L8_admittance import LabAdmittanceController
    from lab_exercises.L8_plots import Plot
    from ros_impedance_controller.world_description import World


def planner_obstacles(world: World) -> list[ConvexObstacle]:
    """The planner's obstacles (world frame, m) of the objects ``world`` marks ``obstacle: true``, in its order.

    Raises:
        WorldError: an obstacle that is neither a box nor a cylinder.
    """
    from base_controllers.components.obstacle_avoidance.convex_obstacles import BoxObstacle, CylinderObstacle
    from ros_impedance_controller.world_description import WorldError

    obstacles: list[ConvexObstacle] = []
    for obj in world.obstacles:
        if obj.shape == "box":
            obstacles.append(BoxObstacle(center=np.array(obj.position), size=np.array(obj.size), name=obj.name))
        elif obj.shape == "cylinder":
            obstacles.append(
                CylinderObstacle(center=np.array(obj.position), radius=obj.radius, height=obj.height, name=obj.name)
            )
        else:
            raise WorldError(
                f"world {world.name!r}, object {obj.name!r}: a {obj.shape} cannot be an obstacle of "
                "the planner (box or cylinder only)"
            )
    return obstacles


class PotentialFields(Exercise):
    """3: tau = sum_k J_k^T f_k + g(q) - B qd (``ObstacleAvoidance``), the PD gains zeroed."""

    title = "potential fields"
    default_world = "tavolo_obstacles"
    control_types = ("torque",)
    real_robot_refusal = "it commands joint torques, and ur_robot_driver takes joint positions only"

    def __init__(self, controller: LabAdmittanceController) -> None:
        super().__init__(controller)
        #: Smallest distance of a control point to an obstacle over the run, m.
        self.min_distance = math.nan
        #: Distance of the goal to the nearest obstacle, m (<= 0: inside one).
        self.goal_clearance = math.nan
        self._obstacle_markers: list | None = None

    def load(self) -> None:
        """The planner, with the obstacles of the world the lab runs in (``controller.world_name``)."""
        from base_controllers.components.obstacle_avoidance.obstacle_avoidance import ObstacleAvoidance
        from ros_impedance_controller.world_description import load_world

        c = self.controller
        lab = c.lab
        self.world = load_world(c.world_name)
        self.planner = ObstacleAvoidance(
            robot=c.robot,
            k_a=lab["k_a"],
            d=lab["d_attr"],
            k_r=lab["k_r"],
            d0=lab["d_0"],
            damping=lab["planner_damping"],
            base_offset=c.base_offset,
        )
        for obstacle in planner_obstacles(self.world):
            self.planner.setObstacle(obstacle)
        c.obstacle_distances = np.full((len(self.planner.control_point_frames), len(self.planner.obstacles)), math.nan)

    def setup(self) -> None:
        """The goal's distance to the obstacles (m); a warning when it lies in one (unreachable)."""
        goal = self.controller.lab["des_ee_goal"]
        clearances = {name: self.planner.getDistance(name, goal)[0] for name in self.planner.obstacle_names}
        self.goal_clearance = min(clearances.values(), default=math.inf)
        inside = [name for name, distance in clearances.items() if distance <= 0.0]
        if inside:
            self.controller.warn(
                f"des_ee_goal {goal.tolist()} is inside obstacle {', '.join(inside)}: tool0 cannot "
                "reach it, the fields hold it outside (goal_error stays > 0)"
            )

    def prepare(self) -> None:
        zeros = np.zeros(len(self.controller.joint_names))
        self.controller.setPdGains(zeros, zeros, zeros)

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.controller
        goal = c.lab["des_ee_goal"]
        self.planner.setJointState(c.q, c.qd)
        tau = self.planner.computeTorques(c.world(c.x_ee), goal)
        c.goal_error = float(np.linalg.norm(goal - c.world(c.x_ee)))
        distances = self.planner.distances()
        if distances.shape == c.obstacle_distances.shape:
            c.obstacle_distances = distances
        if distances.size:
            tick_min = float(np.min(distances))
            self.min_distance = tick_min if math.isnan(self.min_distance) else min(self.min_distance, tick_min)
        return c.q.copy(), np.zeros(len(c.joint_names)), tau

    # ------------------------------------------------------------------ results
    def figures(self) -> dict[str, Any]:
        c = self.controller
        x_ee, _ = c.fk(c.q)
        return {
            "goal_error": float(np.linalg.norm(c.lab["des_ee_goal"] - c.world(x_ee))),
            "min_obstacle_distance": self.min_distance,
            "goal_clearance": self.goal_clearance,
            "goal": c.lab["des_ee_goal"],
        }

    @classmethod
    def headline(cls, summary: dict) -> list[str]:
        distance = summary["min_obstacle_distance"]
        if distance is None or math.isnan(distance):
            obstacles = "no obstacle in the world"
        else:
            obstacles = f"never closer than {distance * 1000:.1f} mm to an obstacle"
        return [f"{summary['exercise']}: tool0 {summary['goal_error'] * 1000:.1f} mm from the goal, {obstacles}"]

    def plots(self, view: LabAdmittanceController, t: np.ndarray, folder: Path) -> list[Plot]:
        from base_controllers.utils.plot_utils import plotSignals
        from lab_exercises.L8_planner_plots import plot_distances, plot_tool_path

        log = view.log
        return [
            lambda: plotSignals(
                "distance of tool0 to the goal",
                t,
                {"goal error": log["goal_error"]},
                "distance [m]",
                folder / "goal_error.png",
            ),
            lambda: plot_tool_path(
                view.world(log["x_ee"]), view.lab["des_ee_goal"], self.planner, folder / "tool_path_3d.png"
            ),
            lambda: plot_distances(
                t, log["obstacle_distances"], self.planner, view.lab["d_0"], folder / "obstacle_distances.png"
            ),
        ]

    # ------------------------------------------------------------------ ROS topics
    def markers(self) -> list:
        """Obstacles, goal, control-point-to-obstacle segments and repulsive forces of the last tick."""
        from lab_exercises.L8_ros_io import GREEN, GREY, ORANGE, RED, rm

        if self._obstacle_markers is None:
            self._obstacle_markers = [_obstacle_marker(rm, i, obj, GREY) for i, obj in enumerate(self.world.obstacles)]
        markers = [*self._obstacle_markers, rm.sphere("goal", 0, self.controller.lab["des_ee_goal"], 0.05, GREEN)]
        evaluation = self.planner.last_evaluation
        if evaluation is None:
            return markers
        segments = [
            (evaluation.positions[k], evaluation.closest_points[k, i])
            for k in range(evaluation.positions.shape[0])
            for i in range(evaluation.closest_points.shape[1])
        ]
        markers.append(rm.line_list("closest_points", 0, segments, ORANGE))
        for k, force in enumerate(evaluation.control_point_forces):
            markers.append(rm.arrow("repulsive_forces", k, evaluation.positions[k], 0.2 * force, RED))
        return markers


def _obstacle_marker(rm: Any, index: int, obj: Any, color: tuple[float, float, float, float]) -> Any:
    """The rviz marker of one world obstacle (``world_description.WorldObject``), world frame."""
    center = np.array(obj.position)
    if obj.shape == "box":
        return rm.box("obstacles", index, center, np.array(obj.size), color)
    return rm.cylinder("obstacles", index, center, obj.radius, obj.height, color)
