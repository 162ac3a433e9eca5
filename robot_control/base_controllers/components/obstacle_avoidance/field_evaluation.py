"""What one planner tick computed: distances, closest points, forces, potentials, torques.

All positions, closest points and forces are in the world frame (m, N);
torques in N m in the model's joint order. Index k runs over control points
(``control_point_frames``), index i over obstacles (``obstacle_names``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .potential_fields import FieldGains, attractive_potential, repulsive_potential


@dataclass(frozen=True, eq=False)
class FieldEvaluation:
    """Snapshot of one evaluation of the potential fields (fresh arrays, owned by the snapshot).

    Attributes:
        control_point_frames: names of the control-point frames, (n,).
        obstacle_names: names of the obstacles, (m,).
        ee_index: index of the end-effector (attracted) control point.
        goal: goal position, (3,).
        positions: control-point positions p_k, (n, 3).
        distances: rho_ki, distance of p_k to obstacle i (0 inside or on it), (n, m).
        signed_distances: rho_ki outside, minus the penetration depth inside, (n, m).
        closest_points: y_ki, closest point of obstacle i to p_k (= p_k inside), (n, m, 3).
        normals: unit direction of the repulsion of obstacle i on p_k, (n, m, 3).
        repulsive_forces: f_r,ki, (n, m, 3).
        attractive_force: f_a on the end-effector, (3,).
        tau_field: sum_k J_k^T f_k, the fields' joint torques, (6,).
        tau_gravity: g(q) added for gravity compensation (zeros when off), (6,).
        tau_damping: -B qd, (6,).
        tau: tau_field + tau_gravity + tau_damping, the feed-forward torque, (6,).
        gains: the field gains used.
    """

    control_point_frames: tuple[str, ...]
    obstacle_names: tuple[str, ...]
    ee_index: int
    goal: np.ndarray
    positions: np.ndarray
    distances: np.ndarray
    signed_distances: np.ndarray
    closest_points: np.ndarray
    normals: np.ndarray
    repulsive_forces: np.ndarray
    attractive_force: np.ndarray
    tau_field: np.ndarray
    tau_gravity: np.ndarray
    tau_damping: np.ndarray
    tau: np.ndarray
    gains: FieldGains

    @property
    def ee_position(self) -> np.ndarray:
        """End-effector position (m), (3,)."""
        return self.positions[self.ee_index]

    @property
    def goal_error(self) -> float:
        """Distance of the end-effector to the goal, m."""
        return float(np.linalg.norm(self.goal - self.ee_position))

    @property
    def attractive_potential(self) -> float:
        """U_a at the end-effector, J."""
        return attractive_potential(self.ee_position, self.goal, self.gains)

    @property
    def repulsive_potentials(self) -> np.ndarray:
        """U_r,ki of every obstacle at every control point, J, (n, m)."""
        return repulsive_potential(self.signed_distances, self.gains)

    @property
    def total_potential(self) -> float:
        """U_a + sum_ki U_r,ki, J."""
        return self.attractive_potential + float(np.sum(self.repulsive_potentials))

    @property
    def control_point_forces(self) -> np.ndarray:
        """Total field force on each control point (repulsive, plus attractive on the end-effector), (n, 3)."""
        forces = self.repulsive_forces.sum(axis=1)
        forces[self.ee_index] += self.attractive_force
        return forces

    @property
    def min_distance(self) -> float:
        """Smallest distance between any control point and any obstacle, m (inf without obstacles)."""
        return float(self.distances.min()) if self.distances.size else float("inf")

    def closest_pair(self) -> tuple[str, str, float]:
        """(control-point frame, obstacle name, distance in m) of the closest pair."""
        if not self.distances.size:
            raise ValueError("no obstacles: there is no closest pair")
        k, i = np.unravel_index(int(np.argmin(self.distances)), self.distances.shape)
        return self.control_point_frames[k], self.obstacle_names[i], float(self.distances[k, i])

    def obstacle_index(self, name: str) -> int:
        """Index of the obstacle called ``name``."""
        try:
            return self.obstacle_names.index(name)
        except ValueError:
            raise KeyError(f"no obstacle named {name!r}; obstacles: {list(self.obstacle_names)}") from None

    def forces_of(self, name: str) -> np.ndarray:
        """Repulsive forces of obstacle ``name`` on every control point, (n, 3)."""
        return self.repulsive_forces[:, self.obstacle_index(name)]

    def locosim_tuple(
        self, cube: str = "cube", cylinder: str = "cylinder"
    ) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray], np.ndarray]:
        """Locosim's ``evaluatePotentials`` result: (tau_field, f_repulsive_cube, f_repulsive_cyl, f_attractive).

        The two middle entries are lists with one (3,) force per control point.
        """
        cube_forces = self.forces_of(cube)
        cylinder_forces = self.forces_of(cylinder)
        return (
            self.tau_field,
            list(cube_forces),
            list(cylinder_forces),
            self.attractive_force,
        )
