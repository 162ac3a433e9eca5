"""Potential-field obstacle-avoidance planner of lab 8, section 3 (Locosim's ``ObstacleAvoidance``).

Frames: obstacles, goal, control-point positions and forces are in the
world frame (m, N). The robot model's base frame is ``base_link``,
world-aligned and at ``base_offset`` in the world, so a control point's world
position is ``base_offset + oMf.translation`` and its world-aligned linear
Jacobian is Pinocchio's LOCAL_WORLD_ALIGNED one (rows 0-2).

Each tick (``computeTorques``) computes, for the joint state given with
``setJointState`` (or passed to ``computeTorques``):

- FK and Jacobians J_k (3 x 6) of every control point p_k, once;
- the closest point y_ki and distance rho_ki of every control point to every
  obstacle, in closed form, all obstacles in one vectorised pass
  (``vertical_prisms``, ``obstacle_collection``);
- the repulsive forces f_r,ki (eqs. 4-5, on every control point) and the
  attractive force f_a (eq. 3, on the end-effector only), ``potential_fields``;
- tau = sum_k J_k^T f_k + g(q) - B qd, with f_k = sum_i f_r,ki (+ f_a on the
  end-effector). Eq. 8 of the lab text writes "+ B qd"; damping opposes
  motion, so the sign here is minus. g(q) (gravity compensation) is on by
  default.

The result of the last tick (distances, closest points, forces, potentials,
torques) is kept in ``last_evaluation`` for markers, plots and summaries.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

import numpy as np
import pinocchio as pin

from base_controllers.params import base_offset as default_base_offset
from base_controllers.utils.robot_model import CONTROL_POINT_FRAMES, getRobotModel
from ros_impedance_controller.finite import finite_vector

from .convex_obstacles import BoxObstacle, ConvexObstacle, CylinderObstacle
from .field_evaluation import FieldEvaluation
from .obstacle_collection import ObstacleCollection
from .potential_fields import FieldGains, attractive_force, repulsive_forces

#: Per-joint damping B (N m s/rad) used by default. Converges faster than Locosim's
#: (5, 5, 5, 1, 1, 0.1). Applied once per 1 ms tick (explicitly) it is far from the
#: stability limit dt * max eig(M^-1 B) < 2: about 0.01 with the URDF's inertias.
#: Locosim's alternative is B = 0 here and B as the joint loop's kd with kp = 0.
DEFAULT_DAMPING: np.ndarray = np.array([2.0, 2.0, 2.0, 0.5, 0.5, 0.05])

#: Largest accepted gap (m) between ``actual_pos`` and the end-effector's forward kinematics.
EE_POSITION_TOLERANCE: float = 1e-3

#: Names the lab's two obstacles get from ``setCubeParameters`` / ``setCylinderParameters``.
CUBE_NAME: str = "cube"
CYLINDER_NAME: str = "cylinder"


def _vector(value: object, size: int, what: str) -> np.ndarray:
    """``value`` as a finite float vector of the given size (ValueError otherwise)."""
    return finite_vector(what, value, size)


class ObstacleAvoidance:
    """Artificial potential-field planner mapping Cartesian fields to joint torques.

    Args:
        robot: Pinocchio model of the arm, base frame ``base_link``; default ``getRobotModel()``.
        control_points: frames on which the obstacles push (the end-effector must be one).
        gains: field gains; default ``FieldGains()`` (k_a 8, d 0.2 m, k_b = d k_a, k_r 0.1, d_0 0.3 m).
        damping: joint damping B, N m s/rad: a scalar or one value per joint.
        gravity_compensation: add g(q) to the torques.
        base_offset: world position of ``base_link``, m; default ``params.base_offset()``.
        ee_frame: the attracted frame.
        obstacles: initial obstacles (world frame), each with a unique ``name``.
        k_a, d, k_b, k_r, d0, rho_min: when given, override the field of the same
            name in ``gains`` (``d0`` is ``FieldGains.d_0``).
    """

    def __init__(
        self,
        robot: pin.RobotWrapper | None = None,
        control_points: Sequence[str] = CONTROL_POINT_FRAMES,
        gains: FieldGains | None = None,
        damping: float | Sequence[float] | np.ndarray = DEFAULT_DAMPING,
        gravity_compensation: bool = True,
        base_offset: Sequence[float] | np.ndarray | None = None,
        ee_frame: str = "tool0",
        obstacles: Iterable[ConvexObstacle] = (),
        *,
        k_a: float | None = None,
        d: float | None = None,
        k_b: float | None = None,
        k_r: float | None = None,
        d0: float | None = None,
        rho_min: float | None = None,
    ) -> None:
        self._robot = getRobotModel() if robot is None else robot
        self._model = self._robot.model
        self._data = self._model.createData()
        self._frames = tuple(control_points)
        self._frame_ids = tuple(self._frame_id(name) for name in self._frames)
        if ee_frame not in self._frames:
            raise ValueError(f"the end-effector frame {ee_frame!r} must be one of the control points {self._frames}")
        self._ee_index = self._frames.index(ee_frame)
        overrides = {"k_a": k_a, "d": d, "k_b": k_b, "k_r": k_r, "d_0": d0, "rho_min": rho_min}
        self._gains = dataclasses.replace(
            FieldGains() if gains is None else gains,
            **{name: float(value) for name, value in overrides.items() if value is not None},
        )
        self._damping = self._damping_vector(damping)
        self.gravity_compensation = bool(gravity_compensation)
        offset = default_base_offset() if base_offset is None else base_offset
        self._base_offset = _vector(offset, 3, "base_offset")
        self._obstacles = ObstacleCollection(obstacles)
        self._q: np.ndarray | None = None
        self._qd = np.zeros(self._model.nv)
        self._kinematics_valid = False
        self._positions = np.zeros((len(self._frames), 3))
        self._jacobians = np.zeros((len(self._frames), 3, self._model.nv))
        self._gravity = np.zeros(self._model.nv)
        self._last: FieldEvaluation | None = None

    # ----------------------------------------------------------------- configuration

    @property
    def robot(self) -> pin.RobotWrapper:
        """The robot model the planner uses."""
        return self._robot

    @property
    def control_point_frames(self) -> tuple[str, ...]:
        """Names of the control-point frames."""
        return self._frames

    @property
    def ee_frame(self) -> str:
        """Name of the attracted end-effector frame."""
        return self._frames[self._ee_index]

    @property
    def base_offset(self) -> np.ndarray:
        """World position of ``base_link``, m."""
        return self._base_offset.copy()

    @property
    def gains(self) -> FieldGains:
        """Field gains."""
        return self._gains

    @gains.setter
    def gains(self, gains: FieldGains) -> None:
        if not isinstance(gains, FieldGains):
            raise TypeError(f"gains must be a FieldGains, got {type(gains).__name__}")
        self._gains = gains

    @property
    def damping(self) -> np.ndarray:
        """Joint damping B, N m s/rad, one value per joint."""
        return self._damping.copy()

    @damping.setter
    def damping(self, damping: float | Sequence[float] | np.ndarray) -> None:
        self._damping = self._damping_vector(damping)

    # Locosim's attribute names for the gains.
    @property
    def ka(self) -> float:
        """Attractive gain k_a, N/m (Locosim's name)."""
        return self._gains.k_a

    @ka.setter
    def ka(self, value: float) -> None:
        self._gains = dataclasses.replace(self._gains, k_a=float(value))

    @property
    def kr(self) -> float:
        """Repulsive gain k_r, N m^2 (Locosim's name)."""
        return self._gains.k_r

    @kr.setter
    def kr(self, value: float) -> None:
        self._gains = dataclasses.replace(self._gains, k_r=float(value))

    @property
    def d0(self) -> float:
        """Influence distance d_0 of the obstacles, m (Locosim's name)."""
        return self._gains.d_0

    @d0.setter
    def d0(self, value: float) -> None:
        self._gains = dataclasses.replace(self._gains, d_0=float(value))

    @property
    def goal_influence(self) -> float:
        """Radius d of the parabolic zone of the attractive field, m (Locosim's name)."""
        return self._gains.d

    @goal_influence.setter
    def goal_influence(self, value: float) -> None:
        self._gains = dataclasses.replace(self._gains, d=float(value))

    # ----------------------------------------------------------------- obstacles

    @property
    def obstacles(self) -> tuple[ConvexObstacle, ...]:
        """The obstacles, world frame, in evaluation order."""
        return self._obstacles.obstacles

    @property
    def obstacle_names(self) -> tuple[str, ...]:
        """Names of the obstacles, in evaluation order."""
        return self._obstacles.names

    def addObstacle(self, obstacle: ConvexObstacle) -> None:
        """Append an obstacle (world frame); its name must be new."""
        self._obstacles.add(obstacle)

    def setObstacle(self, obstacle: ConvexObstacle) -> None:
        """Replace the obstacle of the same name, or append it if there is none."""
        self._obstacles.put(obstacle)

    def removeObstacle(self, name: str) -> None:
        """Remove the obstacle called ``name``."""
        self._obstacles.remove(name)

    def clearObstacles(self) -> None:
        """Remove every obstacle."""
        self._obstacles.clear()

    def getObstacle(self, name: str) -> ConvexObstacle:
        """The obstacle called ``name`` (KeyError if there is none)."""
        return self._obstacles.get(name)

    def setCubeParameters(self, cube_side: float, cube_center_pos: Sequence[float] | np.ndarray) -> None:
        """Set the lab's cube: side (m) and centre (m, world); replaces the previous one."""
        self.setObstacle(BoxObstacle.cube(cube_side, np.asarray(cube_center_pos, dtype=float), name=CUBE_NAME))

    def setCylinderParameters(
        self, cyl_radius: float, cyl_height: float, cyl_center_pos: Sequence[float] | np.ndarray
    ) -> None:
        """Set the lab's vertical cylinder: radius, height and centre (m, world); replaces the previous one."""
        center = np.asarray(cyl_center_pos, dtype=float)
        cylinder = CylinderObstacle(center=center, radius=cyl_radius, height=cyl_height, name=CYLINDER_NAME)
        self.setObstacle(cylinder)

    # ----------------------------------------------------------------- single-point queries (world frame)

    def getDistance(self, name: str, point: Sequence[float] | np.ndarray) -> tuple[float, np.ndarray]:
        """(distance in m, closest point (3,)) of obstacle ``name`` to ``point`` (world)."""
        proximity = self.getObstacle(name).proximity(_vector(point, 3, "point"))
        return float(proximity.distance[0]), proximity.closest_point[0]

    def getCubeDistance(self, x_ee: Sequence[float] | np.ndarray) -> tuple[float, np.ndarray]:
        """(distance, closest point) of the lab's cube to ``x_ee`` (world, m)."""
        return self.getDistance(CUBE_NAME, x_ee)

    def getCylinderDistance(self, x_ee: Sequence[float] | np.ndarray) -> tuple[float, np.ndarray]:
        """(distance, closest point) of the lab's cylinder to ``x_ee`` (world, m)."""
        return self.getDistance(CYLINDER_NAME, x_ee)

    def computeAttractiveForce(
        self, actual_pos: Sequence[float] | np.ndarray, goal: Sequence[float] | np.ndarray
    ) -> np.ndarray:
        """Attractive force f_a (N, (3,)) of eq. 3 at ``actual_pos`` towards ``goal`` (both m, same frame)."""
        return attractive_force(_vector(actual_pos, 3, "actual_pos"), _vector(goal, 3, "goal"), self._gains)

    def computeRepulsiveForce(self, name: str, actual_pos: Sequence[float] | np.ndarray) -> np.ndarray:
        """Repulsive force f_r (N, (3,)) of obstacle ``name`` at ``actual_pos`` (world, m), eqs. 4-5."""
        proximity = self.getObstacle(name).proximity(_vector(actual_pos, 3, "actual_pos"))
        return repulsive_forces(proximity.signed_distance, proximity.normal, self._gains)[0]

    def computeCubeRepulsiveForce(self, actual_pos: Sequence[float] | np.ndarray) -> np.ndarray:
        """Repulsive force of the lab's cube at ``actual_pos`` (world, m), N."""
        return self.computeRepulsiveForce(CUBE_NAME, actual_pos)

    def computeCylinderRepulsiveForce(self, actual_pos: Sequence[float] | np.ndarray) -> np.ndarray:
        """Repulsive force of the lab's cylinder at ``actual_pos`` (world, m), N."""
        return self.computeRepulsiveForce(CYLINDER_NAME, actual_pos)

    # ----------------------------------------------------------------- joint state and kinematics

    @property
    def q(self) -> np.ndarray | None:
        """Joint positions of the current state (rad), None before ``setJointState``."""
        return None if self._q is None else self._q.copy()

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities of the current state, rad/s."""
        return self._qd.copy()

    def setJointState(self, q: Sequence[float] | np.ndarray, qd: Sequence[float] | np.ndarray | None = None) -> None:
        """Give the planner the measured joint positions q (rad) and velocities qd (rad/s, default 0)."""
        self._q = _vector(q, self._model.nq, "q")
        self._qd = np.zeros(self._model.nv) if qd is None else _vector(qd, self._model.nv, "qd")
        self._kinematics_valid = False

    @property
    def control_point_positions(self) -> np.ndarray:
        """World positions of the control points at the current state, m, (n, 3)."""
        self._update_kinematics()
        return self._positions.copy()

    @property
    def control_point_jacobians(self) -> np.ndarray:
        """World-aligned linear Jacobians of the control points at the current state, (n, 3, nv)."""
        self._update_kinematics()
        return self._jacobians.copy()

    # ----------------------------------------------------------------- the tick

    @property
    def last_evaluation(self) -> FieldEvaluation | None:
        """What the last ``computeTorques`` / ``evaluatePotentials`` computed (None before)."""
        return self._last

    def distances(self) -> np.ndarray:
        """Distances (m) of the last tick, (n control points, m obstacles); see ``last_evaluation``."""
        if self._last is None:
            raise RuntimeError("no tick yet: call computeTorques (or evaluatePotentials) first")
        return self._last.distances.copy()

    def evaluatePotentials(
        self,
        goal: Sequence[float] | np.ndarray,
        base_offset: Sequence[float] | np.ndarray | None = None,
        robot: pin.RobotWrapper | None = None,
        q: Sequence[float] | np.ndarray | None = None,
        qd: Sequence[float] | np.ndarray | None = None,
    ) -> FieldEvaluation:
        """Evaluate every field at the current joint state (world-frame ``goal``, m).

        ``base_offset``, ``robot`` and ``q`` follow Locosim's call
        ``evaluatePotentials(goal, base_offset, robot, q)``: ``q`` (and ``qd``)
        set the joint state; ``base_offset`` and ``robot`` are only checked
        against the planner's own (ValueError on a mismatch). Locosim's
        4-tuple is ``result.locosim_tuple()``.
        """
        if base_offset is not None and not np.allclose(_vector(base_offset, 3, "base_offset"), self._base_offset):
            raise ValueError(f"base_offset {base_offset!r} differs from the planner's {self._base_offset}")
        if robot is not None and robot.model.nq != self._model.nq:
            raise ValueError(f"robot has nq={robot.model.nq}, the planner's model has nq={self._model.nq}")
        if q is not None:
            self.setJointState(q, qd)
        return self._evaluate(_vector(goal, 3, "goal"))

    def computeTorques(
        self,
        actual_pos: Sequence[float] | np.ndarray | None,
        goal: Sequence[float] | np.ndarray,
        q: Sequence[float] | np.ndarray | None = None,
        qd: Sequence[float] | np.ndarray | None = None,
    ) -> np.ndarray:
        """Feed-forward joint torques tau = sum_k J_k^T f_k + g(q) - B qd (N m, (6,)).

        Args:
            actual_pos: world position of the end-effector (m), as the lab text
                passes it; checked against the forward kinematics of the joint
                state (ValueError if farther than EE_POSITION_TOLERANCE: e.g. a
                base-frame position). None skips the check.
            goal: goal position, world frame, m.
            q, qd: joint state; when given, same as calling ``setJointState(q, qd)`` first.
        """
        if q is not None:
            self.setJointState(q, qd)
        if actual_pos is not None:
            self._check_ee_position(_vector(actual_pos, 3, "actual_pos"))
        return self._evaluate(_vector(goal, 3, "goal")).tau.copy()

    def _check_ee_position(self, actual_pos: np.ndarray) -> None:
        """ValueError unless ``actual_pos`` is the end-effector's world position at the joint state."""
        self._update_kinematics()
        ee_position = self._positions[self._ee_index]
        gap = float(np.linalg.norm(actual_pos - ee_position))
        if gap > EE_POSITION_TOLERANCE:
            raise ValueError(
                f"actual_pos {actual_pos.tolist()} is {gap:.3f} m from the world position "
                f"{ee_position.tolist()} of {self.ee_frame} at the joint state: pass the "
                "world-frame position (base-frame position + base_offset) of the current state"
            )

    def _evaluate(self, goal: np.ndarray) -> FieldEvaluation:
        """One tick: closest points, forces and torques at the current state."""
        self._update_kinematics()
        positions = self._positions  # a fresh array per joint state, never written afterwards
        distances, closest, normals, signed = self._obstacles.proximity(positions)
        repulsive = repulsive_forces(signed, normals, self._gains)
        attractive = attractive_force(positions[self._ee_index], goal, self._gains)
        forces = repulsive.sum(axis=1)
        forces[self._ee_index] += attractive
        tau_field = self._jacobians.reshape(-1, self._model.nv).T @ forces.reshape(-1)
        tau_gravity = self._gravity.copy() if self.gravity_compensation else np.zeros(self._model.nv)
        tau_damping = -self._damping * self._qd
        self._last = FieldEvaluation(
            control_point_frames=self._frames,
            obstacle_names=self._obstacles.names,
            ee_index=self._ee_index,
            goal=goal,
            positions=positions,
            distances=distances,
            signed_distances=signed,
            closest_points=closest,
            normals=normals,
            repulsive_forces=repulsive,
            attractive_force=attractive,
            tau_field=tau_field,
            tau_gravity=tau_gravity,
            tau_damping=tau_damping,
            tau=tau_field + tau_gravity + tau_damping,
            gains=self._gains,
        )
        return self._last

    def _update_kinematics(self) -> None:
        """FK, control-point Jacobians and g(q) for the current joint state (once per state)."""
        if self._kinematics_valid:
            return
        if self._q is None:
            raise RuntimeError("no joint state: call setJointState(q, qd) (or pass q) before evaluating the fields")
        model, data, frame_ids = self._model, self._data, self._frame_ids
        pin.computeJointJacobians(model, data, self._q)
        positions = np.array([pin.updateFramePlacement(model, data, i).translation for i in frame_ids])
        positions += self._base_offset
        self._positions = positions
        world_aligned = pin.LOCAL_WORLD_ALIGNED
        self._jacobians = np.array([pin.getFrameJacobian(model, data, i, world_aligned)[:3] for i in frame_ids])
        self._gravity = pin.computeGeneralizedGravity(model, data, self._q).copy()
        self._kinematics_valid = True

    # ----------------------------------------------------------------- helpers

    def _frame_id(self, name: str) -> int:
        if not self._model.existFrame(name):
            raise ValueError(f"control point {name!r} is not a frame of the robot model")
        return int(self._model.getFrameId(name))

    def _damping_vector(self, damping: float | Sequence[float] | np.ndarray) -> np.ndarray:
        values = np.asarray(damping, dtype=float)
        if values.ndim == 0:
            vector = np.full(self._model.nv, float(values))
        else:
            vector = _vector(values, self._model.nv, "damping")
        if np.any(vector < 0.0):
            raise ValueError(f"damping must be non-negative, got {vector}")
        return vector


#: The lab text's name for the planner.
GradientBasedPlanner = ObstacleAvoidance
