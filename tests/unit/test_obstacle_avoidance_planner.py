"""The planner: kinematics, tau = sum J^T f + g - B qd against virtual work, bookkeeping, errors."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import base_controllers.params as conf
from base_controllers.components.obstacle_avoidance.convex_obstacles import BoxObstacle, CylinderObstacle, Proximity
from base_controllers.components.obstacle_avoidance.obstacle_avoidance import (
    DEFAULT_DAMPING,
    GradientBasedPlanner,
    ObstacleAvoidance,
)
from base_controllers.components.obstacle_avoidance.potential_fields import FieldGains
from base_controllers.utils.robot_model import CONTROL_POINT_FRAMES, getRobotModel

Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
GOAL = np.array([0.7, 1.1, 1.2])
CUBE_SIDE, CUBE_CENTER = 0.25, np.array([0.125, 0.75, 0.975])
CYL_RADIUS, CYL_HEIGHT, CYL_CENTER = 0.125, 0.3, np.array([0.6, 0.25, 1.0])


class Sphere:
    """A convex obstacle the planner does not batch (it only has ``name`` and ``proximity``)."""

    def __init__(self, center: np.ndarray, radius: float, name: str) -> None:
        self.center, self.radius, self.name = np.asarray(center, dtype=float), float(radius), name

    def proximity(self, points: np.ndarray) -> Proximity:
        p = np.atleast_2d(np.asarray(points, dtype=float))
        rel = p - self.center
        r = np.linalg.norm(rel, axis=1)
        outside = r > self.radius
        closest = np.where(outside[:, None], self.center + rel * (self.radius / r)[:, None], p)
        return Proximity(np.maximum(r - self.radius, 0.0), closest, rel / r[:, None], r - self.radius)


@pytest.fixture(scope="module")
def robot() -> pin.RobotWrapper:
    return getRobotModel("ur5")


def lab_planner(robot: pin.RobotWrapper, **kwargs) -> ObstacleAvoidance:
    planner = ObstacleAvoidance(robot, **kwargs)
    planner.setCubeParameters(CUBE_SIDE, CUBE_CENTER)
    planner.setCylinderParameters(CYL_RADIUS, CYL_HEIGHT, CYL_CENTER)
    return planner


def world_positions(robot: pin.RobotWrapper, q: np.ndarray, frames: tuple[str, ...]) -> np.ndarray:
    """World positions of frames from a separate Pinocchio data (independent of the planner's)."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return np.array([conf.base_offset() + data.oMf[robot.model.getFrameId(f)].translation for f in frames])


def configurations_near_obstacles(robot: pin.RobotWrapper, count: int) -> list[np.ndarray]:
    """Random configurations around q0 where at least two control points feel an obstacle."""
    rng = np.random.default_rng(21)
    planner = lab_planner(robot)
    found = []
    while len(found) < count:
        q = Q0 + rng.uniform(-0.6, 0.6, 6)
        evaluation = planner.evaluatePotentials(GOAL, q=q)
        if np.count_nonzero(evaluation.distances < 0.3) >= 2 and evaluation.min_distance > 0.02:
            found.append(q)
    return found


def test_alias_and_defaults(robot: pin.RobotWrapper) -> None:
    assert GradientBasedPlanner is ObstacleAvoidance
    planner = ObstacleAvoidance(robot)
    assert planner.control_point_frames == CONTROL_POINT_FRAMES
    assert planner.ee_frame == "tool0"
    assert planner.gains == FieldGains()
    np.testing.assert_array_equal(planner.damping, DEFAULT_DAMPING)
    np.testing.assert_array_equal(planner.base_offset, conf.base_offset())
    assert planner.gravity_compensation
    assert planner.obstacles == ()


def test_control_point_kinematics(robot: pin.RobotWrapper) -> None:
    planner = ObstacleAvoidance(robot)
    q = Q0 + 0.1
    planner.setJointState(q)
    expected = world_positions(robot, q, CONTROL_POINT_FRAMES)
    np.testing.assert_allclose(planner.control_point_positions, expected, atol=1e-14)
    # Jacobians against finite differences of the world positions.
    step = 1e-7
    numeric = np.empty((len(CONTROL_POINT_FRAMES), 3, 6))
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = step
        up = world_positions(robot, q + dq, CONTROL_POINT_FRAMES)
        down = world_positions(robot, q - dq, CONTROL_POINT_FRAMES)
        numeric[:, :, j] = (up - down) / (2 * step)
    np.testing.assert_allclose(planner.control_point_jacobians, numeric, atol=1e-8)


def test_torques_are_minus_the_gradient_of_the_total_potential(robot: pin.RobotWrapper) -> None:
    """Fields without gravity and damping: tau = -dU/dq, U = U_a(tool0) + sum_k,i U_r,ki (central differences)."""
    planner = lab_planner(robot, damping=0.0, gravity_compensation=False)
    step = 1e-6
    for q in configurations_near_obstacles(robot, 6):
        tau = planner.computeTorques(None, GOAL, q=q)
        gradient = np.empty(6)
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = step
            up = planner.evaluatePotentials(GOAL, q=q + dq).total_potential
            down = planner.evaluatePotentials(GOAL, q=q - dq).total_potential
            gradient[j] = (up - down) / (2 * step)
        np.testing.assert_allclose(tau, -gradient, rtol=1e-5, atol=1e-6)


def test_torques_do_the_virtual_work_of_the_forces(robot: pin.RobotWrapper) -> None:
    """tau . dq = sum_k f_k . dp_k for small joint displacements (forces held fixed)."""
    planner = lab_planner(robot)
    rng = np.random.default_rng(22)
    step = 1e-6
    for q in configurations_near_obstacles(robot, 4):
        qd = rng.normal(size=6)
        planner.setJointState(q, qd)
        planner.computeTorques(None, GOAL)
        evaluation = planner.last_evaluation
        forces = evaluation.control_point_forces
        for _ in range(3):
            dq = rng.normal(size=6)
            up = world_positions(robot, q + step * dq, CONTROL_POINT_FRAMES)
            down = world_positions(robot, q - step * dq, CONTROL_POINT_FRAMES)
            dp = (up - down) / (2 * step)
            work = float(np.sum(forces * dp))
            assert evaluation.tau_field @ dq == pytest.approx(work, rel=1e-6, abs=1e-7)


def test_gravity_compensation_and_damping(robot: pin.RobotWrapper) -> None:
    planner = lab_planner(robot)
    qd = np.array([0.3, -0.2, 0.5, 1.0, -1.0, 2.0])
    tau = planner.computeTorques(None, GOAL, q=Q0, qd=qd)
    evaluation = planner.last_evaluation
    gravity = pin.rnea(robot.model, robot.model.createData(), Q0, np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(evaluation.tau_gravity, gravity, atol=1e-12)
    np.testing.assert_allclose(evaluation.tau_damping, -DEFAULT_DAMPING * qd, rtol=1e-15)
    np.testing.assert_allclose(tau, evaluation.tau_field + gravity - DEFAULT_DAMPING * qd, atol=1e-12)
    planner.gravity_compensation = False
    planner.damping = 5.0
    tau = planner.computeTorques(None, GOAL, q=Q0, qd=qd)
    np.testing.assert_allclose(tau, planner.last_evaluation.tau_field - 5.0 * qd, atol=1e-12)


def test_at_rest_on_the_goal_far_from_obstacles_only_gravity_remains(robot: pin.RobotWrapper) -> None:
    planner = ObstacleAvoidance(robot)
    planner.setJointState(Q0)
    ee = planner.control_point_positions[0]
    tau = planner.computeTorques(ee, ee)
    gravity = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), Q0)
    np.testing.assert_allclose(tau, gravity, atol=1e-12)


def test_last_evaluation_bookkeeping(robot: pin.RobotWrapper) -> None:
    planner = lab_planner(robot)
    assert planner.last_evaluation is None
    with pytest.raises(RuntimeError, match="no tick"):
        planner.distances()
    planner.computeTorques(None, GOAL, q=Q0)
    evaluation = planner.last_evaluation
    np.testing.assert_array_equal(planner.distances(), evaluation.distances)
    assert evaluation.obstacle_names == ("cube", "cylinder")
    assert evaluation.distances.shape == (5, 2) and evaluation.closest_points.shape == (5, 2, 3)
    for k, p in enumerate(evaluation.positions):
        d_cube, y_cube = planner.getCubeDistance(p)
        d_cyl, y_cyl = planner.getCylinderDistance(p)
        assert evaluation.distances[k, 0] == d_cube and evaluation.distances[k, 1] == d_cyl
        np.testing.assert_array_equal(evaluation.closest_points[k, 0], y_cube)
        np.testing.assert_array_equal(evaluation.closest_points[k, 1], y_cyl)
        np.testing.assert_array_equal(evaluation.repulsive_forces[k, 0], planner.computeCubeRepulsiveForce(p))
        np.testing.assert_array_equal(evaluation.repulsive_forces[k, 1], planner.computeCylinderRepulsiveForce(p))
    expected_attraction = planner.computeAttractiveForce(evaluation.ee_position, GOAL)
    np.testing.assert_array_equal(evaluation.attractive_force, expected_attraction)
    assert evaluation.goal_error == pytest.approx(np.linalg.norm(GOAL - evaluation.positions[0]))
    frame, obstacle, distance = evaluation.closest_pair()
    assert distance == evaluation.min_distance == evaluation.distances.min()
    assert (frame, obstacle) == ("forearm_link", "cylinder")  # the elbow, 15 cm from the cylinder at q0
    tau_field, f_cube, f_cyl, f_att = evaluation.locosim_tuple()
    assert len(f_cube) == len(f_cyl) == 5
    np.testing.assert_array_equal(tau_field, evaluation.tau_field)
    np.testing.assert_array_equal(f_att, evaluation.attractive_force)


def test_any_number_of_obstacles_and_control_points(robot: pin.RobotWrapper) -> None:
    """Four obstacles (one not batchable) and a repeated frame: the torque sums the single-point computations."""
    frames = ("forearm_link", "tool0", "forearm_link_end", "forearm_link")
    obstacles = (
        BoxObstacle(center=[0.9, 0.0, 1.1], size=[0.2, 0.3, 0.1], name="crate"),
        Sphere(center=[1.0, 0.2, 1.35], radius=0.1, name="ball"),
        CylinderObstacle(center=[0.7, 0.2, 1.2], radius=0.05, height=0.2, name="post"),
        BoxObstacle.cube(0.1, [1.1, -0.05, 1.5], name="lamp"),
    )
    planner = ObstacleAvoidance(
        robot, control_points=frames, damping=0.0, gravity_compensation=False, obstacles=obstacles
    )
    q = Q0 + 0.05
    tau = planner.computeTorques(None, GOAL, q=q)
    data = robot.model.createData()
    expected = np.zeros(6)
    for frame in frames:
        frame_id = robot.model.getFrameId(frame)
        jacobian = pin.computeFrameJacobian(robot.model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
        p = conf.base_offset() + data.oMf[frame_id].translation
        force = sum(planner.computeRepulsiveForce(o.name, p) for o in obstacles)
        if frame == "tool0":
            force = force + planner.computeAttractiveForce(p, GOAL)
        expected += jacobian.T @ force
    evaluation = planner.last_evaluation
    assert evaluation.obstacle_names == ("crate", "ball", "post", "lamp")
    assert evaluation.distances.shape == (4, 4)
    assert np.count_nonzero(evaluation.distances < 0.3) >= 6
    for column, obstacle in enumerate(obstacles):
        own = obstacle.proximity(evaluation.positions).distance
        np.testing.assert_array_equal(evaluation.distances[:, column], own)
    np.testing.assert_allclose(tau, expected, atol=1e-12)


def test_obstacle_management(robot: pin.RobotWrapper) -> None:
    planner = ObstacleAvoidance(robot)
    planner.setCubeParameters(0.25, CUBE_CENTER)
    planner.setCubeParameters(0.5, CUBE_CENTER)
    assert planner.obstacle_names == ("cube",)
    np.testing.assert_array_equal(planner.getObstacle("cube").size, [0.5, 0.5, 0.5])
    with pytest.raises(ValueError, match="already exists"):
        planner.addObstacle(BoxObstacle.cube(0.1, [0.0, 0.0, 0.0], name="cube"))
    with pytest.raises(KeyError, match="cylinder"):
        planner.getCylinderDistance([0.0, 0.0, 0.0])
    planner.removeObstacle("cube")
    assert planner.obstacles == ()
    with pytest.raises(TypeError):
        planner.addObstacle(object())


def test_gains_from_keywords(robot: pin.RobotWrapper) -> None:
    planner = ObstacleAvoidance(robot, gains=FieldGains(rho_min=0.02), k_a=6.0, d=0.25, k_r=0.3, d0=0.4)
    assert planner.gains == FieldGains(k_a=6.0, d=0.25, k_r=0.3, d_0=0.4, rho_min=0.02)
    with pytest.raises(ValueError, match="rho_min"):
        ObstacleAvoidance(robot, d0=0.005)


def test_locosim_gain_attributes(robot: pin.RobotWrapper) -> None:
    planner = ObstacleAvoidance(robot)
    planner.kr, planner.ka, planner.d0, planner.goal_influence = 0.2, 4.0, 0.4, 0.1
    assert planner.gains == FieldGains(k_a=4.0, d=0.1, k_r=0.2, d_0=0.4)
    assert planner.gains.attractive_slope == pytest.approx(0.4)


def test_actual_pos_must_be_the_world_end_effector(robot: pin.RobotWrapper) -> None:
    planner = lab_planner(robot)
    planner.setJointState(Q0)
    world_ee = planner.control_point_positions[0]
    planner.computeTorques(world_ee, GOAL)
    base_frame_ee = world_ee - conf.base_offset()
    with pytest.raises(ValueError, match="world-frame"):
        planner.computeTorques(base_frame_ee, GOAL)


def test_errors_are_explicit(robot: pin.RobotWrapper) -> None:
    planner = ObstacleAvoidance(robot)
    with pytest.raises(RuntimeError, match="setJointState"):
        planner.computeTorques(None, GOAL)
    with pytest.raises(ValueError, match="q must be 6"):
        planner.setJointState(np.zeros(5))
    with pytest.raises(ValueError, match="qd must be 6"):
        planner.setJointState(Q0, np.full(6, np.inf))
    with pytest.raises(ValueError, match="goal"):
        planner.computeTorques(None, [1.0, 2.0], q=Q0)
    with pytest.raises(ValueError, match="not a frame"):
        ObstacleAvoidance(robot, control_points=("tool0", "elbow_middle"))
    with pytest.raises(ValueError, match="end-effector"):
        ObstacleAvoidance(robot, control_points=("forearm_link",))
    with pytest.raises(ValueError, match="damping"):
        ObstacleAvoidance(robot, damping=[1.0, 2.0])
    with pytest.raises(ValueError, match="non-negative"):
        ObstacleAvoidance(robot, damping=-1.0)
    with pytest.raises(ValueError, match="base_offset"):
        planner.evaluatePotentials(GOAL, base_offset=[0.0, 0.0, 0.0], q=Q0)


def test_locosim_evaluate_potentials_signature(robot: pin.RobotWrapper) -> None:
    planner = lab_planner(robot)
    evaluation = planner.evaluatePotentials(GOAL, conf.base_offset(), robot, Q0)
    tau = planner.computeTorques(None, GOAL)
    np.testing.assert_array_equal(tau, evaluation.tau)
