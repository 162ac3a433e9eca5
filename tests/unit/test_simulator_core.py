"""PyBullet simulator core against rigid-body theory computed independently with Pinocchio.

Every expected number comes from Pinocchio's model of the same URDF (ABA,
gravity, Jacobians, forward kinematics), from closed forms (terminal
velocity of a damped joint, static balance, lever arms) or from the lab's
formulas (payload from joint torques).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pybullet as pb
import pytest

import base_controllers.params as conf
from base_controllers.utils.robot_model import getRobotModel, urdf_path
from ros_impedance_controller.simulator_core import PyBulletSimulator, SimConfig
from ros_impedance_controller.world_description import WorldError

Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
ZERO = np.zeros(6)
G = 9.81
LOCOSIM_KP = np.array([300.0, 300.0, 300.0, 30.0, 30.0, 1.0])
LOCOSIM_KD = np.array([20.0, 20.0, 20.0, 5.0, 5.0, 0.5])
EFFORT_LIMITS = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])


@pytest.fixture(scope="module")
def robot() -> pin.RobotWrapper:
    return getRobotModel("ur5")


def make_sim(**overrides) -> PyBulletSimulator:
    options = {"urdf_path": urdf_path(), "q_init": Q0, "spawn": tuple(conf.base_offset())}
    options.update(overrides)
    return PyBulletSimulator(SimConfig(**options))


@pytest.fixture
def sim_factory():
    made: list[PyBulletSimulator] = []

    def factory(**overrides) -> PyBulletSimulator:
        sim = make_sim(**overrides)
        made.append(sim)
        return sim

    yield factory
    for sim in made:
        sim.close()


def gravity(robot: pin.RobotWrapper, q: np.ndarray) -> np.ndarray:
    return pin.computeGeneralizedGravity(robot.model, robot.data, q).copy()


def tool_jacobian(robot: pin.RobotWrapper, q: np.ndarray) -> np.ndarray:
    """6x6 Jacobian of tool0, world-aligned axes, about the tool0 origin (linear rows first)."""
    frame = robot.model.getFrameId("tool0")
    return pin.computeFrameJacobian(robot.model, robot.data, q, frame, pin.LOCAL_WORLD_ALIGNED).copy()


def tool_pose(robot: pin.RobotWrapper, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World position and rotation of tool0 from Pinocchio (base frame + spawn offset)."""
    robot.framesForwardKinematics(q)
    placement = robot.data.oMf[robot.model.getFrameId("tool0")]
    return placement.translation + conf.base_offset(), placement.rotation.copy()


# ---------------------------------------------------------------- dynamics


def test_one_step_acceleration_matches_pinocchio_aba(sim_factory, robot) -> None:
    """From rest, one 1 ms step with torque tau gives qd = dt * ABA(q, 0, tau) (inertias from the URDF)."""
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = Q0 + rng.uniform(-0.5, 0.5, 6)
        tau = rng.uniform(-0.3, 0.3, 6) * EFFORT_LIMITS
        sim = sim_factory(q_init=q, kp=ZERO, kd=ZERO, substeps=1)
        state = sim.step(q, ZERO, tau)
        qdd = pin.aba(robot.model, robot.data, q, ZERO, tau)
        np.testing.assert_allclose(state.qd, sim.dt * qdd, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(state.tau, tau, atol=1e-12)


def test_pinocchio_gravity_feedforward_holds_the_arm(sim_factory, robot) -> None:
    """No PD, tau_ffwd = g(q0) from Pinocchio: the mounted arm stays at q0 for 1 s."""
    sim = sim_factory(kp=ZERO, kd=ZERO)
    g0 = gravity(robot, Q0)
    for _ in range(1000):
        state = sim.step(Q0, ZERO, g0)
    np.testing.assert_allclose(state.q, Q0, atol=1e-7)
    np.testing.assert_allclose(state.qd, ZERO, atol=1e-7)
    assert state.time == pytest.approx(1.0, abs=1e-12)


def test_pd_without_feedforward_settles_where_kp_error_balances_gravity(sim_factory, robot) -> None:
    """Locosim's PD alone sags to the static balance kp (q0 - q) = g(q); the reported torque is g(q)."""
    sim = sim_factory(kp=LOCOSIM_KP, kd=LOCOSIM_KD)
    for _ in range(5000):
        state = sim.step(Q0, ZERO, ZERO)
    g = gravity(robot, state.q)
    np.testing.assert_allclose(state.qd, ZERO, atol=1e-5)
    np.testing.assert_allclose(LOCOSIM_KP * (Q0 - state.q), g, atol=1e-4)
    np.testing.assert_allclose(state.tau, g, atol=1e-4)
    assert np.abs(Q0 - state.q).max() > 0.01, "the sag must be visible, or the test proves nothing"


@pytest.mark.parametrize("substeps", [1, 2])
def test_locosim_gains_converge_without_chatter(sim_factory, robot, substeps) -> None:
    """From 0.1 rad off q0, Locosim's gains plus gravity feed-forward converge smoothly.

    Even once per 1 ms: with the URDF's inertias the wrist is not the
    1e-4 kg m^2 that PyBullet derives from the meshes, where this chatters.
    """
    sim = sim_factory(q_init=Q0 + 0.1, kp=LOCOSIM_KP, kd=LOCOSIM_KD, substeps=substeps)
    peak_speed = 0.0
    for _ in range(3000):
        g = gravity(robot, sim.get_state().q)
        state = sim.step(Q0, ZERO, g)
        peak_speed = max(peak_speed, float(np.abs(state.qd).max()))
    np.testing.assert_allclose(state.q, Q0, atol=2e-3)
    assert np.abs(state.qd).max() < 1e-3
    assert peak_speed < 3.0, f"peak joint speed {peak_speed} rad/s: the loop chatters"


def test_torque_saturates_at_the_urdf_effort_limits(sim_factory) -> None:
    sim = sim_factory(kp=np.full(6, 1e4), kd=ZERO)
    state = sim.step(Q0 + np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0]), ZERO, ZERO)
    np.testing.assert_allclose(state.tau, EFFORT_LIMITS * np.array([1, -1, 1, -1, 1, -1]))
    np.testing.assert_allclose(sim.effort_limits, EFFORT_LIMITS)


def test_integral_term_removes_the_gravity_sag(sim_factory) -> None:
    """With ki > 0 and no feed-forward the steady-state error goes to zero (PID), unlike PD alone.

    ki is kept below kp kd / M (the PID stability bound of a joint of inertia M).
    """
    sim = sim_factory(kp=LOCOSIM_KP, kd=LOCOSIM_KD, ki=np.array([500.0, 500.0, 500.0, 50.0, 50.0, 2.0]))
    for _ in range(6000):
        state = sim.step(Q0, ZERO, ZERO)
    np.testing.assert_allclose(state.q, Q0, atol=5e-5)


# ---------------------------------------------------------------- joint damping and friction


def urdf_with_pan_dynamics(tmp_path: Path, damping: float, friction: float) -> Path:
    """The project's URDF with ``<dynamics>`` of shoulder_pan_joint set (lab 1.2)."""
    text = urdf_path().read_text()
    start = text.index('<joint name="shoulder_pan_joint"')
    end = text.index("</joint>", start)
    joint = text[start:end].replace(
        '<dynamics damping="0.0" friction="0.0" />', f'<dynamics damping="{damping}" friction="{friction}" />'
    )
    assert joint != text[start:end]
    path = tmp_path / "ur5.urdf"
    path.write_text(text[:start] + joint + text[end:])
    return path


def spin_pan(sim: PyBulletSimulator, robot: pin.RobotWrapper, pan_torque: float, steps: int) -> float:
    """Hold every joint but the pan (Locosim PD + gravity); push the pan with ``pan_torque``; final pan speed."""
    for _ in range(steps):
        q = sim.get_state().q
        ffwd = gravity(robot, q)
        ffwd[0] = pan_torque
        q_des = Q0.copy()
        q_des[0] = q[0]
        state = sim.step(q_des, ZERO, ffwd)
    return float(state.qd[0])


@pytest.mark.parametrize(("damping", "friction", "torque"), [(5.0, 0.0, 2.0), (5.0, 0.5, 2.0)])
def test_urdf_damping_and_friction_give_the_terminal_velocity(
    tmp_path, sim_factory, robot, damping, friction, torque
) -> None:
    """Pan joint (vertical axis, no gravity torque): terminal speed (tau - f) / d, whatever the inertia."""
    urdf = urdf_with_pan_dynamics(tmp_path, damping, friction)
    kp, kd = LOCOSIM_KP.copy(), LOCOSIM_KD.copy()
    kp[0] = kd[0] = 0.0
    sim = sim_factory(urdf_path=urdf, kp=kp, kd=kd)
    assert sim.joint_damping[0] == damping and sim.joint_friction[0] == friction
    speed = spin_pan(sim, robot, torque, 4000)
    assert speed == pytest.approx((torque - friction) / damping, rel=2e-3)


def test_coulomb_friction_holds_against_a_smaller_torque(sim_factory, robot) -> None:
    kp, kd = LOCOSIM_KP.copy(), LOCOSIM_KD.copy()
    kp[0] = kd[0] = 0.0
    sim = sim_factory(kp=kp, kd=kd, joint_friction=[0.5, 0, 0, 0, 0, 0])
    spin_pan(sim, robot, 0.45, 1000)
    assert abs(sim.get_state().q[0] - Q0[0]) < 1e-5
    free = sim_factory(kp=kp, kd=kd)
    spin_pan(free, robot, 0.45, 1000)
    assert abs(free.get_state().q[0] - Q0[0]) > 0.01


# ---------------------------------------------------------------- wrist force/torque sensor


def test_sensor_reads_the_applied_force_and_its_moment_about_tool0(sim_factory) -> None:
    """World force F at offset r from tool0 plus couple T: the sensor reads (F, r x F + T)."""
    sim = sim_factory(control_type="position")
    force, offset, couple = np.array([3.0, -5.0, 30.0]), np.array([0.02, -0.01, 0.05]), np.array([0.3, 0.2, -0.1])
    sim.apply_body_wrench("ur5::tool0", force, couple, reference_point=offset, duration=-1.0)
    state = sim.step(Q0, ZERO, ZERO)
    np.testing.assert_allclose(state.force, force, atol=1e-6)
    np.testing.assert_allclose(state.torque, np.cross(offset, force) + couple, atol=1e-6)


def test_wrench_in_the_tool_frame_follows_the_tool_orientation(sim_factory, robot) -> None:
    """reference_frame tool0: force and point are in tool0 axes; Pinocchio gives the rotation.

    Tolerance 1e-4: the servo yields by microradians under the push within the step.
    """
    sim = sim_factory(control_type="position")
    local_force, local_point = np.array([0.0, 0.0, 20.0]), np.array([0.0, 0.0, 0.1])
    sim.apply_body_wrench("tool0", local_force, ZERO[:3], reference_frame="tool0", reference_point=local_point)
    state = sim.step(Q0, ZERO, ZERO)
    _, rotation = tool_pose(robot, state.q)
    np.testing.assert_allclose(state.force, rotation @ local_force, atol=1e-4)
    np.testing.assert_allclose(state.torque, np.cross(rotation @ local_point, rotation @ local_force), atol=1e-4)
    _, pb_rotation = sim.link_pose("tool0")
    np.testing.assert_allclose(pb_rotation, rotation, atol=1e-6)


def test_push_on_the_tool_maps_to_joint_torques_by_virtual_work(sim_factory, robot) -> None:
    """Position servo at rest: pushing F on tool0 changes the joint torques by -J^T F."""
    sim = sim_factory(control_type="position")
    for _ in range(200):
        before = sim.step(Q0, ZERO, ZERO)
    force = np.array([10.0, -20.0, 30.0])
    sim.apply_body_wrench("tool0", force, ZERO[:3], duration=-1.0)
    for _ in range(200):
        after = sim.step(Q0, ZERO, ZERO)
    jacobian = tool_jacobian(robot, after.q)
    np.testing.assert_allclose(after.tau - before.tau, -jacobian[:3].T @ force, atol=2e-3)
    assert np.abs(after.q - Q0).max() < 1e-4, "the position servo must be stiff"


def test_payload_is_recovered_by_the_lab_formula(sim_factory, robot) -> None:
    """Payload m at tool0: sensor reads (0, 0, -m g); F = -(J^T)^+ (tau - g) gives m = -F_z / g (lab 2.5)."""
    mass = 1.5
    sim = sim_factory(control_type="position", payload_mass=mass)
    for _ in range(500):
        state = sim.step(Q0, ZERO, ZERO)
    np.testing.assert_allclose(state.wrench, [0.0, 0.0, -mass * G, 0.0, 0.0, 0.0], atol=1e-3)
    jacobian = tool_jacobian(robot, state.q)
    estimate = -np.linalg.pinv(jacobian.T) @ (state.tau - gravity(robot, state.q))
    assert -estimate[2] / G == pytest.approx(mass, abs=1e-3)
    sim.set_payload_mass(0.0)
    for _ in range(500):
        state = sim.step(Q0, ZERO, ZERO)
    np.testing.assert_allclose(state.wrench, ZERO, atol=1e-3)


def test_payload_mass_changes_the_torque_mode_dynamics(sim_factory, robot) -> None:
    """Torque mode: holding the arm plus payload needs g(q) - J^T (0, 0, -m g); with it the arm stays put."""
    mass = 2.0
    sim = sim_factory(kp=ZERO, kd=ZERO, payload_mass=mass)
    hold = gravity(robot, Q0) - tool_jacobian(robot, Q0)[:3].T @ np.array([0.0, 0.0, -mass * G])
    for _ in range(500):
        state = sim.step(Q0, ZERO, hold)
    np.testing.assert_allclose(state.q, Q0, atol=1e-7)


def test_gravity_torques_are_pinocchio_gravity_and_hold_the_arm(sim_factory, robot) -> None:
    """The core's g(q) (PyBullet inverse dynamics at rest) equals Pinocchio's; alone it holds the arm."""
    sim = sim_factory(kp=ZERO, kd=ZERO)
    rng = np.random.default_rng(3)
    for q in [Q0] + [Q0 + rng.uniform(-1.0, 1.0, 6) for _ in range(3)]:
        np.testing.assert_allclose(sim.gravity_torques(q), gravity(robot, q), atol=1e-9)
    np.testing.assert_allclose(sim.gravity_torques(), gravity(robot, Q0), atol=1e-9, err_msg="default: the measured q")
    hold = sim.gravity_torques()
    for _ in range(1000):
        state = sim.step(Q0, ZERO, hold)
    np.testing.assert_allclose(state.q, Q0, atol=1e-9)
    with pytest.raises(ValueError, match="q must have 6"):
        sim.gravity_torques(Q0[:4])


def test_payload_changed_at_run_time_shifts_gravity_torques_and_wrench_by_m_g(sim_factory, robot) -> None:
    """Torque mode, running: m kg at tool0 adds J^T (0, 0, m g) to g(q) and (0, 0, -m g) to the sensor.

    The arm holds Q0 on Locosim's gains with the core's own gravity feed-forward
    before and after the change: the reported torque moves by exactly that much.
    """
    mass = 1.3
    sim = sim_factory(kp=LOCOSIM_KP, kd=LOCOSIM_KD)
    for _ in range(200):
        before = sim.step(Q0, ZERO, sim.gravity_torques(Q0))
    np.testing.assert_allclose(before.wrench, ZERO, atol=1e-9)
    np.testing.assert_allclose(before.tau, gravity(robot, Q0), atol=1e-6)
    sim.set_payload_mass(mass)
    weight_torques = tool_jacobian(robot, Q0)[:3].T @ np.array([0.0, 0.0, mass * G])
    np.testing.assert_allclose(sim.gravity_torques(Q0) - gravity(robot, Q0), weight_torques, atol=1e-9)
    for _ in range(500):
        after = sim.step(Q0, ZERO, sim.gravity_torques(Q0))
    np.testing.assert_allclose(after.q, Q0, atol=1e-9)
    np.testing.assert_allclose(after.wrench, [0.0, 0.0, -mass * G, 0.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(after.tau - before.tau, weight_torques, atol=1e-6)
    assert sim.payload_mass == mass


# ---------------------------------------------------------------- body wrench timing


def test_wrench_acts_exactly_over_its_interval(sim_factory) -> None:
    """start 5.2 ms, 10 ms long, sub-steps of 0.5 ms: half of tick 5 and of tick 15, all of ticks 6-14."""
    sim = sim_factory(control_type="position", substeps=2)
    sim.apply_body_wrench("tool0", [0.0, 0.0, 10.0], [0.0, 0.0, 0.0], start_time=0.0052, duration=0.0100)
    readings = [sim.step(Q0, ZERO, ZERO).force[2] for _ in range(20)]
    expected = [0.0] * 5 + [5.0] + [10.0] * 9 + [5.0] + [0.0] * 4
    np.testing.assert_allclose(readings, expected, atol=1e-9)


def test_negative_duration_holds_until_cleared(sim_factory) -> None:
    sim = sim_factory(control_type="position")
    sim.apply_body_wrench("tool0", [0.0, 5.0, 0.0], [0.0, 0.0, 0.0], duration=-1.0)
    for _ in range(300):
        state = sim.step(Q0, ZERO, ZERO)
    assert state.force[1] == pytest.approx(5.0, abs=1e-9)
    assert sim.clear_body_wrenches("ur5::tool0") == 1
    assert sim.step(Q0, ZERO, ZERO).force[1] == pytest.approx(0.0, abs=1e-9)


def test_push_on_a_link_before_the_sensor_is_not_felt_by_it(sim_factory) -> None:
    sim = sim_factory(control_type="position")
    sim.apply_body_wrench("forearm_link", [0.0, 0.0, 30.0], [0.0, 0.0, 0.0])
    state = sim.step(Q0, ZERO, ZERO)
    np.testing.assert_allclose(state.wrench, ZERO, atol=1e-6)


# ---------------------------------------------------------------- position mode


def test_position_servo_tracks_the_lab_sinusoid_and_ignores_feedforward(sim_factory) -> None:
    """Lab 1.2 reference (A 0.15 rad, f 0.25 Hz): error below 0.5 mrad after 0.5 s; tau_ffwd has no effect."""
    amplitude, omega = 0.15, 2.0 * np.pi * 0.25
    runs = []
    for ffwd in (ZERO, np.full(6, 25.0)):
        sim = sim_factory(control_type="position")
        worst = 0.0
        for k in range(2000):
            t = (k + 1) * sim.dt
            q_des = Q0 + amplitude * np.sin(omega * t)
            state = sim.step(q_des, np.full(6, amplitude * omega * np.cos(omega * t)), ffwd)
            if t >= 0.5:
                worst = max(worst, float(np.abs(state.q - q_des).max()))
        assert worst < 5e-4
        runs.append(state)
    np.testing.assert_array_equal(runs[0].q, runs[1].q)


SPEED_LIMITS = np.array([3.15, 3.15, 3.15, 3.2, 3.2, 3.2])


@pytest.mark.parametrize("control_type", ["position", "torque"])
def test_no_joint_turns_faster_than_its_urdf_limit(sim_factory, control_type) -> None:
    """Set-points 3 rad away on every joint, reversed after 0.8 s, stiff gains: every joint speed within the limit."""
    sim = sim_factory(control_type=control_type, kp=np.full(6, 1e4), kd=np.full(6, 50.0))
    np.testing.assert_allclose(sim.speed_limits, SPEED_LIMITS)
    peak = np.zeros(6)
    for k in range(2000):
        sign = 1.0 if k < 800 else -1.0
        state = sim.step(Q0 + sign * 3.0, ZERO, ZERO)
        peak = np.maximum(peak, np.abs(state.qd))
    assert np.all(peak <= SPEED_LIMITS), peak
    assert np.all(peak >= 3.0), f"the joints did not reach their limits: {peak}"


def test_position_servo_lags_and_stops_without_overshoot(sim_factory) -> None:
    """A set-point jump the drives cannot follow: each joint lags, then stops on the set-point, no oscillation.

    1.2 rad on the shoulder lift (against gravity) and the elbow, 2 rad on the
    pan: the servo saturates while it catches up, never afterwards; the error
    of each moved joint shrinks monotonically (never grows back by more than
    1 µrad: no overshoot) and every error ends below 1e-5 rad (the wrist, whose
    set-point stays, is only shaken by the others' start).
    """
    sim = sim_factory(control_type="position")
    q_des = Q0 + np.array([2.0, -1.2, 1.2, 0.0, 0.0, 0.0])
    errors, saturated = [], []
    for _ in range(3000):
        state = sim.step(q_des, ZERO, ZERO)
        errors.append(np.abs(q_des - state.q))
        saturated.append(np.any(np.abs(state.tau) >= EFFORT_LIMITS * (1 - 1e-6)))
        assert np.all(np.abs(state.qd) <= SPEED_LIMITS)
    errors = np.array(errors)[:, :3]
    rebound = np.max(errors - np.minimum.accumulate(errors, axis=0))
    assert rebound < 1e-6, f"the error grew back by {rebound} rad: overshoot"
    assert np.max(np.abs(q_des - state.q)) < 1e-5
    last_saturated = np.flatnonzero(saturated)
    assert last_saturated.size == 0 or last_saturated[-1] < 1500, "still at the effort limit after 1.5 s"


def test_torque_mode_saturation_and_speed_limit_do_not_limit_cycle(sim_factory) -> None:
    """Locosim's PD on a 1.2 rad jump, saturated and speed-clamped: it converges; no effort at the limit after 2 s."""
    sim = sim_factory(kp=LOCOSIM_KP, kd=LOCOSIM_KD)
    q_des = Q0 + np.array([2.0, -1.2, 1.2, 0.0, 0.0, 0.0])
    saturated_late = 0
    for k in range(5000):
        g = sim.gravity_torques()
        state = sim.step(q_des, ZERO, g)
        saturated_late += int(k >= 2000 and np.any(np.abs(state.tau) >= EFFORT_LIMITS * (1 - 1e-6)))
    assert saturated_late == 0
    assert np.max(np.abs(q_des - state.q)) < 1e-3 and np.max(np.abs(state.qd)) < 1e-3


# ---------------------------------------------------------------- frames and world


def test_link_frames_match_pinocchio_forward_kinematics(sim_factory, robot) -> None:
    rng = np.random.default_rng(3)
    q = Q0 + rng.uniform(-1.0, 1.0, 6)
    sim = sim_factory(q_init=q)
    robot.framesForwardKinematics(q)
    for frame in ("tool0", "upper_arm_link_middle", "forearm_link", "forearm_link_middle", "forearm_link_end"):
        placement = robot.data.oMf[robot.model.getFrameId(frame)]
        position, rotation = sim.link_pose(frame)
        np.testing.assert_allclose(position, placement.translation + conf.base_offset(), atol=1e-6)
        np.testing.assert_allclose(rotation, placement.rotation, atol=1e-6)


def test_obstacle_world_puts_the_lab_obstacles_where_the_errata_say(sim_factory) -> None:
    sim = sim_factory(world="tavolo_obstacles")
    bodies = sim.world_bodies
    expected = {
        "table_top": ((0.5, 0.4, 0.85), (0.5, 0.4, 0.02)),
        "cube": ((0.125, 0.75, 0.975), (0.125, 0.125, 0.125)),
        "cylinder": ((0.6, 0.25, 1.0), (0.125, 0.125, 0.15)),
    }
    for name, (centre, half) in expected.items():
        low, high = (np.array(v) for v in pb.getAABB(bodies[name], physicsClientId=sim.client))
        np.testing.assert_allclose((low + high) / 2.0, centre, atol=1e-6)
        np.testing.assert_allclose((high - low) / 2.0, half, atol=0.03)
    assert [o.name for o in sim.world.obstacles] == ["cube", "cylinder"]


def test_the_arm_collides_with_the_world(sim_factory) -> None:
    """A push down on the wrist in torque mode ends on the table: PyBullet reports contact with it."""
    sim = sim_factory(world="tavolo", kp=ZERO, kd=ZERO)
    for _ in range(1500):
        sim.step(Q0, ZERO, ZERO)
    contacts = pb.getContactPoints(sim.robot_id, sim.world_bodies["table_top"], physicsClientId=sim.client)
    assert contacts, "the unpowered arm must fall onto the table"
    assert min(c[5][2] for c in contacts) > 0.86


# ---------------------------------------------------------------- services of the core


def test_set_pids_is_all_or_nothing(sim_factory) -> None:
    sim = sim_factory()
    names = list(sim.joint_names)
    before = sim.gains
    for kp in ([-1.0] * 6, [float("nan")] * 6):
        with pytest.raises(ValueError, match="kp"):
            sim.set_pids(names, kp, [0.0] * 6, [1.0] * 6)
    with pytest.raises(ValueError, match="unknown joint"):
        sim.set_pids(["elbow_joint", "no_such_joint"], [1.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    for old, new in zip(before, sim.gains):
        np.testing.assert_array_equal(old, new)
    sim.set_pids(["elbow_joint"], [123.0], [4.0], [5.0])
    kp, ki, kd = sim.gains
    assert (kp[2], ki[2], kd[2]) == (123.0, 4.0, 5.0)
    np.testing.assert_array_equal(kp[:2], before[0][:2])


def test_set_model_configuration_teleports_at_rest(sim_factory) -> None:
    sim = sim_factory(control_type="position")
    for _ in range(50):
        sim.step(Q0 + 0.1, ZERO, ZERO)
    sim.set_model_configuration(["elbow_joint", "wrist_3_joint"], [0.3, -0.4])
    state = sim.get_state()
    assert (state.q[2], state.q[5]) == (0.3, -0.4)
    assert state.qd[2] == 0.0 and state.qd[5] == 0.0
    with pytest.raises(ValueError, match="unknown joint"):
        sim.set_model_configuration(["bogus"], [0.0])
    with pytest.raises(ValueError, match="positions"):
        sim.set_model_configuration(["elbow_joint"], [0.0, 1.0])
    assert sim.get_state().q[2] == 0.3


def test_stepping_is_deterministic(robot) -> None:
    rng = np.random.default_rng(11)
    commands = [(Q0 + rng.normal(0, 0.05, 6), rng.normal(0, 0.1, 6), rng.normal(0, 2.0, 6)) for _ in range(300)]
    results = []
    for _ in range(2):
        with make_sim(world="tavolo_obstacles", payload_mass=0.7) as sim:
            sim.apply_body_wrench("tool0", [1.0, 2.0, 3.0], [0.1, 0.0, 0.0], start_time=0.1, duration=0.05)
            states = [sim.step(*c) for c in commands]
            results.append(np.array([np.concatenate([s.q, s.qd, s.tau, s.wrench]) for s in states]))
    np.testing.assert_array_equal(results[0], results[1])


def test_every_kind_of_command_vector_steps_the_same(sim_factory) -> None:
    """Float arrays, lists and tuples (taken as they are) and what numpy converts: the same states, bit for bit."""
    rng = np.random.default_rng(5)
    commands = [(Q0 + rng.normal(0, 0.05, 6), rng.normal(0, 0.1, 6), rng.normal(0, 2.0, 6)) for _ in range(50)]
    kinds = {
        "float64 array": lambda v: v,
        "list of floats": lambda v: v.tolist(),
        "tuple of floats": lambda v: tuple(v.tolist()),
        "numpy scalars": lambda v: [np.float64(x) for x in v],
        "row array": lambda v: v.reshape(1, 6),
        "strided array": lambda v: np.repeat(v, 2)[::2],
    }
    results = {}
    for kind, convert in kinds.items():
        for control_type in ("torque", "position"):
            sim = sim_factory(control_type=control_type)
            states = [sim.step(*(convert(v) for v in c)) for c in commands]
            rows = [np.concatenate([[s.time], s.q, s.qd, s.tau, s.wrench]) for s in states]
            results[kind, control_type] = np.array(rows)
            assert all(isinstance(a, np.ndarray) and a.dtype == float for a in (states[-1].q, states[-1].tau))
    for (kind, control_type), result in results.items():
        np.testing.assert_array_equal(result, results["float64 array", control_type], err_msg=kind)


def test_refusals_are_the_same_for_every_kind_of_vector(sim_factory) -> None:
    sim = sim_factory()
    for bad in ([0.0] * 5, (0.0,) * 7, np.zeros(5), np.zeros((2, 3, 2))):
        with pytest.raises(ValueError, match=r"q_des must have 6 values \(joints \['shoulder_pan_joint'"):
            sim.step(bad, ZERO, ZERO)
    for bad in ([0.0, np.nan, 0.0, 0.0, 0.0, 0.0], (0.0, 0.0, 0.0, 0.0, 0.0, -np.inf), np.array([np.inf] + [0.0] * 5)):
        with pytest.raises(ValueError, match=r"qd_des must be finite, got \[.*(nan|inf)"):
            sim.step(Q0, bad, ZERO)
    sim.step(Q0, [1e308] * 6, ZERO)
    assert sim.time == pytest.approx(0.001), "huge finite values are finite (only the fast sum overflows)"


def test_bad_commands_and_requests_are_refused_without_stepping(sim_factory) -> None:
    sim = sim_factory()
    with pytest.raises(ValueError, match="q_des must have 6"):
        sim.step(Q0[:5], ZERO, ZERO)
    with pytest.raises(ValueError, match="tau_ffwd must be finite"):
        sim.step(Q0, ZERO, [0, 0, np.inf, 0, 0, 0])
    assert sim.time == 0.0
    with pytest.raises(ValueError, match="unknown link 'ur5::hand'"):
        sim.apply_body_wrench("ur5::hand", [0, 0, 1], [0, 0, 0])
    with pytest.raises(ValueError, match="force must be 3 finite"):
        sim.apply_body_wrench("tool0", [0, np.nan, 1], [0, 0, 0])
    with pytest.raises(ValueError, match="payload mass"):
        sim.set_payload_mass(-1.0)
    with pytest.raises(ValueError, match="payload mass"):
        sim.set_payload_mass(float("nan"))
    assert sim.payload_mass == 0.0
    with pytest.raises(ValueError, match="unknown joint"):
        sim.set_pids(["elbow"], [1.0], [0.0], [1.0])
    with pytest.raises(ValueError, match="kd must be finite"):
        sim.set_pids(["elbow_joint"], [1.0], [0.0], [np.nan])
    np.testing.assert_array_equal(sim.gains[0], [300.0, 300.0, 300.0, 30.0, 30.0, 1.0])
    with pytest.raises(ValueError, match="2 joint names but 1 positions"):
        sim.set_model_configuration(["elbow_joint", "wrist_1_joint"], [0.0])
    with pytest.raises(ValueError, match="must be finite"):
        sim.set_model_configuration(["elbow_joint"], [np.inf])
    np.testing.assert_array_equal(sim.get_state().q, Q0)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"kp": [-1.0] * 6}, "kp must be non-negative"),
        ({"kd": [1.0] * 5}, "kd must have 6 values"),
        ({"control_type": "velocity"}, "control_type must be 'torque' or 'position'"),
        ({"substeps": 0}, "substeps must be a positive integer"),
        ({"dt": 0.0}, "dt must be a positive"),
        ({"payload_mass": -0.1}, "payload_mass"),
        ({"position_gain": 2.0}, "position_gain"),
        ({"q_init": [0.0, np.nan, 0, 0, 0, 0]}, "q_init must be finite"),
    ],
)
def test_bad_configurations_are_refused(overrides, message) -> None:
    options = {"urdf_path": urdf_path()}
    options.update(overrides)
    with pytest.raises(ValueError, match=message):
        SimConfig(**options)


def test_unknown_world_and_joint_are_refused() -> None:
    with pytest.raises(WorldError, match="unknown world 'moon'"):
        make_sim(world="moon")
    with pytest.raises(RuntimeError, match="not_a_joint"):
        make_sim(joint_names=["not_a_joint"] + list(conf.UR5_JOINT_NAMES[1:]))
