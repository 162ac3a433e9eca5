"""robotKinematics: accuracy, postural task, 6D task, unreachable targets, singular starts, wrapping."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import least_squares, minimize

from base_controllers.components.inverse_kinematics.inv_kinematics_pinocchio import (
    IKSettings,
    damping,
    postural_lagrangian_hessian,
    robotKinematics,
    wrap_to_limits,
)
from base_controllers.utils.math_tools import eul2Rot
from base_controllers.utils.robot_model import getRobotModel

LAB_Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
LAB_TARGET = np.array([-0.3, 0.5, -0.5])
LAB_RPY = np.array([-1.9, -0.5, -0.1])
ACCURACY = 1e-6


@pytest.fixture(scope="module")
def robot() -> pin.RobotWrapper:
    return getRobotModel("ur5")


@pytest.fixture()
def ik(robot: pin.RobotWrapper) -> robotKinematics:
    return robotKinematics(robot, "tool0")


def _pose(robot: pin.RobotWrapper, q: np.ndarray, frame: str = "tool0") -> pin.SE3:
    """Independent forward kinematics on the wrapper's own data."""
    pin.framesForwardKinematics(robot.model, robot.data, q)
    return robot.data.oMf[robot.model.getFrameId(frame)].copy()


def _within_limits(robot: pin.RobotWrapper, q: np.ndarray) -> bool:
    return bool(np.all(q >= robot.model.lowerPositionLimit) and np.all(q <= robot.model.upperPositionLimit))


def test_random_reachable_targets_with_posture(robot: pin.RobotWrapper, ik: robotKinematics) -> None:
    rng = np.random.default_rng(10)
    for q_true in rng.uniform(-np.pi, np.pi, (60, 6)):
        target = _pose(robot, q_true).translation
        q, ok, out = ik.endeffectorInverseKinematicsLineSearch(target, "tool0", LAB_Q0, q_postural=LAB_Q0)
        assert ok and not out
        assert np.linalg.norm(_pose(robot, q).translation - target) < ACCURACY
        assert _within_limits(robot, q)


def test_random_reachable_targets_without_posture(robot: pin.RobotWrapper, ik: robotKinematics) -> None:
    rng = np.random.default_rng(11)
    for q_true in rng.uniform(-np.pi, np.pi, (60, 6)):
        target = _pose(robot, q_true).translation
        q, ok, _ = ik.endeffectorInverseKinematicsLineSearch(target, "tool0", LAB_Q0, postural_task=False)
        assert ok
        assert np.linalg.norm(_pose(robot, q).translation - target) < ACCURACY


def test_random_6d_targets_from_a_nearby_guess(robot: pin.RobotWrapper, ik: robotKinematics) -> None:
    rng = np.random.default_rng(12)
    for q_true in rng.uniform(-np.pi, np.pi, (60, 6)):
        goal = _pose(robot, q_true)
        guess = q_true + rng.uniform(-0.4, 0.4, 6)
        q, ok, _ = ik.endeffectorFrameInverseKinematicsLineSearch(goal.translation, goal.rotation, "tool0", guess)
        assert ok
        reached = _pose(robot, q)
        assert np.linalg.norm(reached.translation - goal.translation) < ACCURACY
        assert np.linalg.norm(pin.log3(reached.rotation.T @ goal.rotation)) < ACCURACY


def test_lab_target_is_the_constrained_posture_optimum(robot: pin.RobotWrapper, ik: robotKinematics) -> None:
    """Exercise 1.3: the solution meets p_des and is the local minimiser of |q - q0| on the solution set.

    Independent check: scipy's SLSQP on min 1/2 |q - q0|^2 s.t. p(q) = p_des, same start.
    """
    q, ok, out = ik.endeffectorInverseKinematicsLineSearch(LAB_TARGET, "tool0", LAB_Q0, q_postural=LAB_Q0)
    assert ok and not out
    assert np.linalg.norm(_pose(robot, q).translation - LAB_TARGET) < ACCURACY

    def constraint(x: np.ndarray) -> np.ndarray:
        return _pose(robot, x).translation - LAB_TARGET

    ref = minimize(lambda x: 0.5 * np.sum((x - LAB_Q0) ** 2), LAB_Q0, jac=lambda x: x - LAB_Q0,
                   constraints=[{"type": "eq", "fun": constraint}], method="SLSQP",
                   options={"ftol": 1e-14, "maxiter": 500})
    assert ref.success
    np.testing.assert_allclose(q, ref.x, atol=1e-6)
    # First-order optimality: q - q0 has no component in the null space of J.
    J = pin.computeFrameJacobian(robot.model, robot.data, q, robot.model.getFrameId("tool0"),
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
    null_basis = np.linalg.svd(J)[2][3:]
    assert np.linalg.norm(null_basis @ (q - LAB_Q0)) < 1e-6


def test_postural_task_pulls_the_solution_toward_the_posture(robot: pin.RobotWrapper, ik: robotKinematics) -> None:
    """Same guess, same target: with the postural task the solution is closer to q_postural than without."""
    rng = np.random.default_rng(13)
    for q_true in LAB_Q0 + rng.uniform(-1.0, 1.0, (30, 6)):
        target = _pose(robot, q_true).translation
        q_free, ok_free, _ = ik.endeffectorInverseKinematicsLineSearch(target, "tool0", LAB_Q0, postural_task=False)
        assert ok_free
        for q_posture in (LAB_Q0, q_true + rng.uniform(-0.5, 0.5, 6)):
            q_post, ok_post, _ = ik.endeffectorInverseKinematicsLineSearch(target, "tool0", LAB_Q0,
                                                                           q_postural=q_posture)
            assert ok_post
            assert np.linalg.norm(q_post - q_posture) < np.linalg.norm(q_free - q_posture)


def test_w_postural_is_accepted_and_changes_nothing(robot: pin.RobotWrapper, ik: robotKinematics) -> None:
    """Locosim's signature keeps ``w_postural``; the postural task has strict priority, so any weight gives the
    same exact solution (the lab has no ``w_postural`` parameter), and a negative or NaN weight is refused."""
    from lab_exercises import L8_conf

    assert "w_postural" not in L8_conf.lab_params
    expected = ik.endeffectorInverseKinematicsLineSearch(LAB_TARGET, "tool0", LAB_Q0, q_postural=LAB_Q0)
    for weight in (0.0, 1e-3, 0.1, 10.0):
        fresh = robotKinematics(robot, "tool0")
        q, ok, out = fresh.endeffectorInverseKinematicsLineSearch(LAB_TARGET, "tool0", LAB_Q0, w_postural=weight,
                                                                  q_postural=LAB_Q0)
        np.testing.assert_array_equal(q, expected[0])
        assert (ok, out) == expected[1:]
    for weight in (-1e-3, math.nan):
        with pytest.raises(ValueError, match="w_postural"):
            ik.endeffectorInverseKinematicsLineSearch(LAB_TARGET, "tool0", LAB_Q0, w_postural=weight)


def test_lab_6d_target_is_reached(robot: pin.RobotWrapper, ik: robotKinematics) -> None:
    """Exercise 1.4: p = [-0.3, 0.5, -0.5], R = eul2rot([-1.9, -0.5, -0.1]) is reachable from q0."""
    R_des = eul2Rot(LAB_RPY)
    q, ok, out = ik.endeffectorFrameInverseKinematicsLineSearch(LAB_TARGET, R_des, "tool0", LAB_Q0)
    assert ok and not out
    reached = _pose(robot, q)
    assert np.linalg.norm(reached.translation - LAB_TARGET) < ACCURACY
    assert np.linalg.norm(pin.log3(reached.rotation.T @ R_des)) < ACCURACY
    assert _within_limits(robot, q)


@pytest.mark.parametrize("postural", [True, False])
def test_unreachable_target_gives_the_closest_stretched_configuration(
    robot: pin.RobotWrapper, ik: robotKinematics, postural: bool
) -> None:
    shoulder = _pose(robot, LAB_Q0, "shoulder_link").translation
    direction = np.array([0.6, 0.5, -0.62])
    direction /= np.linalg.norm(direction)
    target = shoulder + 2.0 * direction
    q, ok, out = ik.endeffectorInverseKinematicsLineSearch(target, "tool0", LAB_Q0, postural_task=postural,
                                                           q_postural=LAB_Q0)
    assert not ok and out
    assert np.all(np.isfinite(q))
    reached = _pose(robot, q).translation
    # Pointing at the target: the reached point lies on the shoulder-target line, within a degree.
    cos = (reached - shoulder) @ direction / np.linalg.norm(reached - shoulder)
    assert cos > math.cos(math.radians(1.0))

    # Closest reachable point: no independent least-squares solve, from several starts, gets closer.
    def residual(x: np.ndarray) -> np.ndarray:
        return _pose(robot, x).translation - target

    rng = np.random.default_rng(14)
    best = min(np.linalg.norm(least_squares(residual, start).fun)
               for start in [LAB_Q0, *rng.uniform(-np.pi, np.pi, (4, 6))])
    assert np.linalg.norm(reached - target) <= best + 1e-6


def test_damped_step_is_bounded_at_a_singular_wrist(robot: pin.RobotWrapper) -> None:
    """Wrist aligned (q5 = 0): J6 is singular. One uncapped iteration moves at most
    |e| max(1 / threshold, 1 / (2 sqrt(lambda)))."""
    settings = IKSettings(max_iterations=1, max_step=1e9)
    ik = robotKinematics(robot, "tool0", settings)
    q_start = np.array([0.3, -1.2, 1.1, -1.0, 0.0, 0.5])
    start = _pose(robot, q_start)
    J = pin.computeFrameJacobian(robot.model, robot.data, q_start, robot.model.getFrameId("tool0"),
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    sigma = np.linalg.svd(J, compute_uv=False)
    assert sigma[-1] < 1e-12
    # Goal rotated about the direction the aligned wrist cannot produce, and shifted 1 cm.
    lost_axis = np.linalg.svd(J)[0][3:, -1]
    R_goal = pin.exp3(0.05 * lost_axis / np.linalg.norm(lost_axis)) @ start.rotation
    p_goal = start.translation + np.array([0.01, 0.0, 0.0])
    q, _, _ = ik.endeffectorFrameInverseKinematicsLineSearch(p_goal, R_goal, "tool0", q_start, wrap=False)
    e_norm = math.hypot(0.01, 0.05)
    lam = damping(sigma[-1], e_norm, settings)
    bound = e_norm * max(1.0 / settings.singular_value_threshold, 1.0 / (2.0 * math.sqrt(lam)))
    assert np.linalg.norm(q - q_start) <= bound
    assert bound < 2.0  # an undamped pseudo-inverse would step |e| / sigma_min > 1e10 rad


def test_singular_starts_converge(robot: pin.RobotWrapper, ik: robotKinematics) -> None:
    """From the aligned wrist (q5 = 0) or the straight elbow (q3 = 0) to generic nearby targets."""
    rng = np.random.default_rng(15)
    for joint in (2, 4):
        for _ in range(10):
            q_start = rng.uniform(-2.0, 2.0, 6)
            q_start[joint] = 0.0
            goal = _pose(robot, q_start + rng.uniform(-0.3, 0.3, 6))
            q, ok, _ = ik.endeffectorFrameInverseKinematicsLineSearch(goal.translation, goal.rotation, "tool0",
                                                                     q_start)
            assert ok, (joint, q_start)
            q, ok, _ = ik.endeffectorInverseKinematicsLineSearch(goal.translation, "tool0", q_start,
                                                                 q_postural=LAB_Q0)
            assert ok, (joint, q_start)
            assert np.linalg.norm(_pose(robot, q).translation - goal.translation) < ACCURACY


def test_warm_started_ticks_on_a_moving_target(robot: pin.RobotWrapper, ik: robotKinematics) -> None:
    """Exercise 2.4's reference (q0 + 0.15 sin(2 pi 0.25 t)) through FK at 1 kHz: 1-2 Newton iterations per tick,
    every tick within accuracy, and no drift: back at the start target, the same configuration."""
    dt = 1e-3
    q, ok, _ = ik.endeffectorInverseKinematicsLineSearch(_pose(robot, LAB_Q0).translation, "tool0", LAB_Q0,
                                                         q_postural=LAB_Q0)
    assert ok
    q_first = q.copy()
    for k in range(1, 4001):
        target = _pose(robot, LAB_Q0 + 0.15 * math.sin(2.0 * math.pi * 0.25 * k * dt)).translation
        q, ok, _ = ik.endeffectorInverseKinematicsLineSearch(target, "tool0", q, q_postural=LAB_Q0)
        assert ok and ik.iterations <= 2
        assert np.linalg.norm(_pose(robot, q).translation - target) < ACCURACY
    np.testing.assert_allclose(q, q_first, atol=1e-6)


def test_call_at_the_verified_optimum_answers_as_a_full_solve(
    robot: pin.RobotWrapper, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A warm start at the optimum the last call verified skips the Jacobian, and answers bit for bit as a
    fresh solver: a still target, one creeping by less than the tolerance, one moving, a new posture
    (chord steps off: they depend on the solver's history by design)."""
    settings = IKSettings(chord_radius=0.0)
    ik = robotKinematics(robot, "tool0", settings)
    target = _pose(robot, LAB_Q0).translation + np.array([0.01, -0.02, 0.015])
    q, ok, _ = ik.endeffectorInverseKinematicsLineSearch(target, "tool0", LAB_Q0, q_postural=LAB_Q0)
    q, ok, _ = ik.endeffectorInverseKinematicsLineSearch(target, "tool0", q, q_postural=LAB_Q0)  # verifies q
    assert ok
    jacobians = []
    original = pin.computeFrameJacobian
    monkeypatch.setattr(pin, "computeFrameJacobian", lambda *args: jacobians.append(1) or original(*args))
    posture = LAB_Q0 + 0.05
    # (target, posture, whether the call may skip the Jacobian: None when it depends on how the last call ended)
    calls = [(target, LAB_Q0, True), (target + 3e-8, LAB_Q0, True), (target - 4e-8, LAB_Q0, True),
             (target, posture, False), (target, posture, None), (target, LAB_Q0, False),
             (target + 1e-5, LAB_Q0, False), (target + 2e-5, LAB_Q0, None), (target + 2e-5, LAB_Q0, None)]
    for goal, q_postural, skips in calls:
        before = len(jacobians)
        fresh = robotKinematics(robot, "tool0", settings)
        expected = fresh.endeffectorInverseKinematicsLineSearch(goal, "tool0", q, q_postural=q_postural)
        assert len(jacobians) > before
        before = len(jacobians)
        got = ik.endeffectorInverseKinematicsLineSearch(goal, "tool0", q, q_postural=q_postural)
        used = len(jacobians) - before
        assert skips is None or (used == 0) == skips, (goal, q_postural, used)
        np.testing.assert_array_equal(got[0], expected[0])
        assert got[1:] == expected[1:]
        assert (ik.iterations, ik.error_norm) == (fresh.iterations, fresh.error_norm)
        q = got[0]


@pytest.mark.parametrize(("speed", "full_share"), [(0.002, 0.05), (0.02, 0.1), (0.25, 0.6)])
def test_chord_steps_track_the_postural_optimum(
    robot: pin.RobotWrapper, ik: robotKinematics, monkeypatch: pytest.MonkeyPatch, speed: float, full_share: float
) -> None:
    """Warm-started ticks on a target moving at ``speed`` m/s: chord steps (no SVD) do all but ``full_share``
    of the ticks, and every answer meets the tolerance and is the postural optimum that a cold full solve
    finds, within 1e-6 rad (both solvers stop within their tolerances: about 3e-7 rad apart, as without
    chord steps)."""
    from base_controllers.components.inverse_kinematics import postural_sqp as module

    decompositions = []
    original = module.svd
    monkeypatch.setattr(module, "svd", lambda *args: decompositions.append(1) or original(*args))
    start = _pose(robot, LAB_Q0).translation
    direction = np.array([0.6, -0.64, 0.48])
    q, ok, _ = ik.endeffectorInverseKinematicsLineSearch(start, "tool0", LAB_Q0, q_postural=LAB_Q0)
    ticks, worst = 300, 0.0
    full = robotKinematics(robot, "tool0", IKSettings(chord_radius=0.0))
    decompositions.clear()
    for k in range(1, ticks + 1):
        target = start + speed * 1e-3 * k * direction
        q, ok, _ = ik.endeffectorInverseKinematicsLineSearch(target, "tool0", q, q_postural=LAB_Q0)
        assert ok and np.linalg.norm(_pose(robot, q).translation - target) < 1e-7
        used = len(decompositions)
        q_full, ok_full, _ = full.endeffectorInverseKinematicsLineSearch(target, "tool0", LAB_Q0, q_postural=LAB_Q0)
        del decompositions[used:]
        assert ok_full
        worst = max(worst, float(np.max(np.abs(q - q_full))))
    assert worst < 1e-6
    assert len(decompositions) <= full_share * ticks


def test_solution_is_wrapped_near_the_guess(robot: pin.RobotWrapper, ik: robotKinematics) -> None:
    q_true = np.array([0.4, -1.1, 1.2, -1.6, -1.5, 0.2])
    target = _pose(robot, q_true).translation
    guess = q_true + np.array([-2 * np.pi, 0.0, 0.0, 2 * np.pi, 0.0, -2 * np.pi]) + 0.01  # within the limits
    q, ok, _ = ik.endeffectorInverseKinematicsLineSearch(target, "tool0", guess, postural_task=False)
    assert ok
    assert np.max(np.abs(q - guess)) < np.pi
    assert _within_limits(robot, q)


def test_wrap_to_limits() -> None:
    lower = np.array([-2 * np.pi, -np.pi])
    upper = np.array([2 * np.pi, np.pi])
    q = np.array([-1.0, -0.2])
    wrapped, inside = wrap_to_limits(q, np.array([5.0, 3.0]), lower, upper)
    np.testing.assert_allclose(wrapped, [-1.0 + 2 * np.pi, -0.2])  # joint 2: -0.2 + 2 pi would leave [-pi, pi]
    assert inside
    wrapped, _ = wrap_to_limits(np.array([0.1, 0.2]), np.array([6.2, 0.0]), lower, upper)
    np.testing.assert_allclose(wrapped, [0.1, 0.2])  # 0.1 + 2 pi is beyond 2 pi: the guess side is out of reach
    wrapped, inside = wrap_to_limits(np.array([0.0, 4.0]), np.zeros(2), lower, np.array([2 * np.pi, 0.5]))
    np.testing.assert_allclose(wrapped, [0.0, 4.0 - 2 * np.pi])
    assert inside
    wrapped, inside = wrap_to_limits(np.array([0.0, 1.0]), np.zeros(2), lower, np.array([2 * np.pi, 0.5]))
    assert not inside and wrapped[1] == 0.5


def test_no_wrap_shortcut_agrees_with_wrap_to_limits(ik: robotKinematics) -> None:
    """Where the solver skips wrap_to_limits (every joint within its limits and less than half a turn from the
    guess), wrap_to_limits would have returned the configuration unchanged; the shortcut is taken often."""
    rng = np.random.default_rng(4)
    lower, upper = ik.model.lowerPositionLimit, ik.model.upperPositionLimit
    taken = 0
    for _ in range(3000):
        q = rng.uniform(lower - 0.5, upper + 0.5)
        guess = q + rng.normal(0.0, rng.choice([0.1, 2.0, 6.0]), q.shape)
        if ik._needs_no_wrap(q, guess):
            taken += 1
            wrapped, inside = wrap_to_limits(q, guess, lower, upper)
            assert inside and np.array_equal(wrapped, q)
    assert taken > 300


def test_lagrangian_hessian_matches_finite_differences(robot: pin.RobotWrapper) -> None:
    model, data = robot.model, robot.data
    fid = model.getFrameId("tool0")
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    rng = np.random.default_rng(16)
    h = 1e-6
    for q, nu in zip(rng.uniform(-3, 3, (5, 6)), rng.normal(size=(5, 3))):
        H = postural_lagrangian_hessian(pin.computeFrameJacobian(model, data, q, fid, lwa), nu)
        fd = np.empty((6, 6))
        for j in range(6):
            step = np.zeros(6)
            step[j] = h
            Jp = pin.computeFrameJacobian(model, data, q + step, fid, lwa)[:3]
            Jm = pin.computeFrameJacobian(model, data, q - step, fid, lwa)[:3]
            fd[:, j] = nu @ (Jp - Jm) / (2 * h)
        np.testing.assert_allclose(H - np.eye(6), fd, atol=1e-8)


def test_damping_profile() -> None:
    st = IKSettings()
    thr, scale = st.singular_value_threshold, st.damping_error_scale
    assert damping(thr, 1.0, st, levenberg=False) == 0.0
    assert damping(0.0, 1.0, st, levenberg=False) == pytest.approx(st.max_damping)
    assert damping(0.5 * thr, 1.0, st, levenberg=False) == pytest.approx(0.75 * st.max_damping)
    assert damping(0.0, 0.5 * scale, st, levenberg=False) == pytest.approx(0.25 * st.max_damping)
    assert damping(thr, 0.3, st) == pytest.approx(st.error_damping * 0.09)
    assert damping(0.0, 0.3, st) == pytest.approx(st.error_damping * 0.09 + st.max_damping)


def test_invalid_inputs_are_refused(ik: robotKinematics) -> None:
    with pytest.raises(ValueError, match="unknown frame 'nope'"):
        ik.endeffectorInverseKinematicsLineSearch(LAB_TARGET, "nope", LAB_Q0)
    with pytest.raises(ValueError, match="ee_pos_des"):
        ik.endeffectorInverseKinematicsLineSearch([0.1, np.nan, 0.0], "tool0", LAB_Q0)
    with pytest.raises(ValueError, match="q0"):
        ik.endeffectorInverseKinematicsLineSearch(LAB_TARGET, "tool0", np.zeros(5))
    with pytest.raises(ValueError, match="w_R_e_des"):
        ik.endeffectorFrameInverseKinematicsLineSearch(LAB_TARGET, 2 * np.eye(3), "tool0", LAB_Q0)
    with pytest.raises(ValueError, match="max_step"):
        IKSettings(max_step=0.0)
