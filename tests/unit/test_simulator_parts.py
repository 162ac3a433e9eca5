"""The simulator's rospy-free parts: PID law, wrench schedule, sensor conversion, worlds, commands, command loss, throttling, pacing, parameters."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from base_controllers.utils.robot_model import urdf_path
from ros_impedance_controller.body_wrench import BodyWrench, WrenchSchedule
from ros_impedance_controller.ft_sensor import cross3, environment_wrench
from ros_impedance_controller.joint_command import CommandError, CommandSource, JointCommand, merge_command
from ros_impedance_controller.joint_controller import JointPIDController
from ros_impedance_controller.node_config import PARAMETERS, ParameterError, parse_parameters
from ros_impedance_controller.pacing import RealTimePacer
from ros_impedance_controller.sim_config import UR5_JOINT_NAMES, ControlType
from ros_impedance_controller.throttle import KeyedThrottle
from ros_impedance_controller.world_description import WorldError, available_worlds, load_world

NAMES = list(UR5_JOINT_NAMES)
NAN, INF = float("nan"), float("inf")
LIMITS = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])


# ---------------------------------------------------------------- PID law


def test_pid_law_with_feedforward_and_integral() -> None:
    kp, ki, kd = np.full(6, 10.0), np.full(6, 4.0), np.full(6, 2.0)
    pid = JointPIDController(NAMES, LIMITS, kp=kp, kd=kd, ki=ki)
    q, qd = np.zeros(6), np.full(6, 0.5)
    q_des, qd_des, ffwd = np.full(6, 0.1), np.full(6, 0.2), np.arange(6.0)
    first = pid.torque(q, qd, q_des, qd_des, ffwd, 0.01)
    np.testing.assert_allclose(first, 10 * 0.1 + 2 * (0.2 - 0.5) + 4 * (0.1 * 0.01) + ffwd)
    second = pid.torque(q, qd, q_des, qd_des, ffwd, 0.01)
    np.testing.assert_allclose(np.subtract(second, first), 4 * 0.1 * 0.01)


def test_pid_saturates_and_bounds_the_integral() -> None:
    pid = JointPIDController(NAMES, LIMITS, kp=np.zeros(6), kd=np.zeros(6), ki=np.full(6, 100.0))
    for _ in range(1000):
        tau = pid.torque(np.zeros(6), np.zeros(6), np.ones(6), np.zeros(6), np.zeros(6), 0.01)
    np.testing.assert_allclose(tau, LIMITS)
    recovered = pid.torque(np.zeros(6), np.zeros(6), -np.ones(6), np.zeros(6), np.zeros(6), 0.01)
    np.testing.assert_allclose(recovered, LIMITS - 100.0 * 0.01, rtol=1e-12)


def test_pid_rejects_bad_gains_and_keeps_the_old_ones() -> None:
    pid = JointPIDController(NAMES, LIMITS, kp=np.ones(6), kd=np.ones(6), ki=np.zeros(6))
    with pytest.raises(ValueError, match="kd must be finite and non-negative"):
        pid.set_gains(["elbow_joint"], kp=[1.0], kd=[-2.0], ki=[0.0])
    with pytest.raises(ValueError, match="repeated joint"):
        pid.set_gains(["elbow_joint", "elbow_joint"], kp=[1.0, 1.0], kd=[0.0, 0.0], ki=[0.0, 0.0])
    with pytest.raises(ValueError, match="2 joints but"):
        pid.set_gains(["elbow_joint", "wrist_1_joint"], kp=[1.0], kd=[0.0, 0.0], ki=[0.0, 0.0])
    np.testing.assert_array_equal(pid.gains.kd, np.ones(6))


# ---------------------------------------------------------------- wrench schedule and sensor


def make_wrench(body: str, start: float, duration: float) -> BodyWrench:
    zero = np.zeros(3)
    return BodyWrench(body, 7, zero, zero, zero, None, start, duration)


def test_schedule_keeps_a_wrench_over_its_half_open_interval() -> None:
    schedule = WrenchSchedule()
    schedule.add(make_wrench("tool0", 1.0, 0.5))
    schedule.add(make_wrench("wrist_3_link", 0.0, -1.0))
    assert [w.body_name for w in schedule.active(0.99)] == ["wrist_3_link"]
    assert len(schedule.active(1.0)) == 2
    assert len(schedule.active(1.49)) == 2
    assert [w.body_name for w in schedule.active(1.5)] == ["wrist_3_link"]
    assert len(schedule) == 1, "the ended wrench is forgotten"
    assert schedule.clear("wrist_3_link") == 1 and len(schedule) == 0


def test_a_push_lasts_its_duration_in_steps_whatever_the_rounding_of_its_start() -> None:
    """Step k starts at k * dt (a float): 0.1 s from any step's start covers exactly 100 steps of 1 ms."""
    dt = 0.001
    for start_step in range(0, 20000, 7):
        wrench = make_wrench("tool0", start_step * dt, 0.1)
        active = [k for k in range(start_step - 3, start_step + 104) if wrench.active_at(k * dt)]
        assert active == list(range(start_step, start_step + 100)), f"push from step {start_step}"


def test_schedule_clear_all() -> None:
    schedule = WrenchSchedule()
    for name in ("a", "b", "a"):
        schedule.add(make_wrench(name, 0.0, -1.0))
    assert schedule.clear() == 3


def test_environment_wrench_moves_the_reaction_from_the_com_to_the_origin() -> None:
    """A force F at the origin o reads (-F, (c - o) x F) about the COM c; back to (F, 0) about o."""
    rng = np.random.default_rng(5)
    force, com, origin = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    reading = np.concatenate([-force, np.cross(com - origin, force)])
    np.testing.assert_allclose(
        environment_wrench(reading, com, origin), np.concatenate([force, np.zeros(3)]), atol=1e-12
    )
    np.testing.assert_allclose(cross3(com, origin), np.cross(com, origin), atol=1e-15)


# ---------------------------------------------------------------- worlds


def test_shipped_worlds_and_their_obstacles() -> None:
    assert {"empty", "tavolo", "tavolo_obstacles"} <= set(available_worlds())
    world = load_world("tavolo_obstacles")
    cube, cylinder = world.get("cube"), world.get("cylinder")
    assert cube.size == (0.25, 0.25, 0.25) and cube.position == (0.125, 0.75, 0.975)
    assert (cylinder.radius, cylinder.height, cylinder.position) == (0.125, 0.3, (0.6, 0.25, 1.0))
    table = world.get("table_top")
    table_bottom, table_top = table.position[2] - table.half_extents[2], table.position[2] + table.half_extents[2]
    assert (table_bottom, table_top) == pytest.approx((0.83, 0.87))
    for obstacle in world.obstacles:
        # Locosim's centres put both bottoms at z = 0.85, inside the 4 cm table top: they stand on it.
        bottom = obstacle.position[2] - obstacle.half_extents[2]
        assert table_bottom < bottom < table_top, f"{obstacle.name} must stand on the table"
    assert load_world("tavolo").obstacles == ()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("objects:\n  - {name: a, shape: sphere}\n", "shape must be one of"),
        ("objects:\n  - {name: a, shape: box, size: [1, 2]}\n", "size must be 3"),
        ("objects:\n  - {name: a, shape: cylinder, radius: -1, height: 1}\n", "radius must be positive"),
        ("objects:\n  - {name: a, shape: box, size: [1, 1, 1], colour: red}\n", "unknown keys"),
        ("objects:\n  - {name: a, shape: plane}\n  - {name: a, shape: plane}\n", "repeated object names"),
        ("objects: 3\n", "objects' list"),
    ],
)
def test_malformed_worlds_are_refused(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(WorldError, match=message):
        load_world(str(path))


def test_unknown_world_names_the_shipped_ones() -> None:
    with pytest.raises(WorldError, match="tavolo_obstacles"):
        load_world("moon")


# ---------------------------------------------------------------- commands


def test_command_without_names_covers_every_joint() -> None:
    previous = JointCommand.hold(np.zeros(6))
    command = merge_command(previous, NAMES, [], np.arange(6.0), [], np.ones(6))
    np.testing.assert_array_equal(command.q_des, np.arange(6.0))
    np.testing.assert_array_equal(command.qd_des, np.zeros(6))
    np.testing.assert_array_equal(command.tau_ffwd, np.ones(6))


def test_command_with_names_changes_only_those_joints() -> None:
    previous = JointCommand(np.full(6, 0.5), np.full(6, 0.1), np.full(6, 2.0))
    command = merge_command(previous, NAMES, ["wrist_3_joint", "shoulder_pan_joint"], [3.0, 1.0], [0.3, 0.1], [])
    np.testing.assert_array_equal(command.q_des, [1.0, 0.5, 0.5, 0.5, 0.5, 3.0])
    np.testing.assert_array_equal(command.qd_des, [0.1, 0.1, 0.1, 0.1, 0.1, 0.3])
    np.testing.assert_array_equal(command.tau_ffwd, [0.0, 2.0, 2.0, 2.0, 2.0, 0.0])


def test_reordered_names_are_mapped_by_name() -> None:
    command = merge_command(JointCommand.hold(np.zeros(6)), NAMES, NAMES[::-1], np.arange(6.0), np.arange(6.0) / 10, [])
    np.testing.assert_array_equal(command.q_des, np.arange(6.0)[::-1])
    np.testing.assert_array_equal(command.qd_des, np.arange(6.0)[::-1] / 10)


@pytest.mark.parametrize(
    ("names", "position", "effort", "reason", "field", "message"),
    [
        ([], [0.0] * 5, [], "wrong length", "position", "position has 5 values for 6 joints"),
        ([], [0.0] * 6, [0.0] * 7, "wrong length", "effort", "effort has 7 values"),
        (["elbow"], [0.0], [], "unknown joint", "name", r"unknown joint\(s\) \['elbow'\]"),
        (
            ["elbow_joint", "elbow_joint"],
            [0.0, 0.0],
            [],
            "repeated joint",
            "name",
            r"repeated joint name\(s\) \['elbow_joint'\]",
        ),
        ([], [0.0] * 6, [0, 0, float("nan"), 0, 0, 0], "non-finite value", "effort", "effort must be finite"),
        ([], [0.0, float("inf"), 0, 0, 0, 0], [], "non-finite value", "position", "position must be finite"),
        ([], [0.0, float("-inf"), 0, 0, 0, 0], [], "non-finite value", "position", "position must be finite"),
    ],
)
def test_malformed_commands_are_refused_with_their_reason(names, position, effort, reason, field, message) -> None:
    with pytest.raises(CommandError, match=message) as refused:
        merge_command(JointCommand.hold(np.zeros(6)), NAMES, names, position, [], effort)
    assert (refused.value.reason, refused.value.field) == (reason, field)


def test_huge_finite_values_are_not_mistaken_for_infinite_ones() -> None:
    """The fast finiteness check sums the values: an overflowing sum of finite numbers is still accepted."""
    command = merge_command(JointCommand.hold(np.zeros(6)), NAMES, [], [1e308] * 6, [], [])
    np.testing.assert_array_equal(command.q_des, [1e308] * 6)


def test_a_message_in_joint_order_gives_the_same_command_as_any_other_form() -> None:
    """What rospy gives (a list of names, tuples of floats) takes a shorter path: same command, same arrays."""
    rng = np.random.default_rng(3)
    q, qd, tau = (tuple(rng.normal(0, 1, 6).tolist()) for _ in range(3))
    expected = merge_command(JointCommand.hold(np.zeros(6)), NAMES, NAMES[::-1], q[::-1], qd[::-1], tau[::-1])
    for names in ([], [str(n) for n in NAMES], tuple(NAMES)):
        for convert in (tuple, list, np.array):
            source = CommandSource(NAMES, JointCommand.hold(np.zeros(6)), 0.1)
            source.accept(names, convert(q), convert(qd), convert(tau))
            for got, want in zip(
                (source.command.q_des, source.command.qd_des, source.command.tau_ffwd),
                (expected.q_des, expected.qd_des, expected.tau_ffwd),
            ):
                assert isinstance(got, np.ndarray) and got.dtype == float
                np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize(
    ("position", "velocity", "effort", "reason", "field", "message"),
    [
        ((0.0,) * 6, (0.0,) * 6, (0.0, 0.0, NAN, 0.0, 0.0, 0.0), "non-finite value", "effort", "effort must be finite"),
        ((INF,) * 6, (NAN,) * 6, (0.0,) * 6, "non-finite value", "position", "position must be finite"),
        ((0.0,) * 6, (0.0,) * 5, (0.0,) * 6, "wrong length", "velocity", "velocity has 5 values for 6 joints"),
        ((0.0,) * 6, (0.0,) * 6, ("x",) * 6, "non-finite value", "effort", "effort must be numbers"),
    ],
)
def test_a_message_in_joint_order_is_refused_as_any_other(position, velocity, effort, reason, field, message) -> None:
    source = CommandSource(NAMES, JointCommand.hold(np.zeros(6)), 0.1)
    for names in ([], list(NAMES)):
        with pytest.raises(CommandError, match=message) as refused:
            source.accept(names, position, velocity, effort)
        assert (refused.value.reason, refused.value.field) == (reason, field)
    assert source.accepted == 0 and source.holding


def test_huge_finite_values_in_joint_order_are_accepted() -> None:
    source = CommandSource(NAMES, JointCommand.hold(np.zeros(6)), 0.1)
    source.accept(list(NAMES), (1e308,) * 6, (1e308,) * 6, (-1e308,) * 6)
    np.testing.assert_array_equal(source.command.qd_des, [1e308] * 6)


def test_a_source_with_a_repeated_joint_still_refuses_every_command() -> None:
    source = CommandSource(NAMES + NAMES[:1], JointCommand.hold(np.zeros(7)), 0.1)
    with pytest.raises(CommandError, match="repeated joint"):
        source.accept([], (0.0,) * 7, (), ())


def test_pd_law_without_integral_matches_the_formula() -> None:
    kp, kd = np.array([300.0, 300.0, 300.0, 30.0, 30.0, 1.0]), np.array([20.0, 20.0, 20.0, 5.0, 5.0, 0.5])
    pid = JointPIDController(NAMES, LIMITS, kp=kp, kd=kd, ki=np.zeros(6))
    rng = np.random.default_rng(8)
    for _ in range(20):
        q, qd, q_des, qd_des, ffwd = (rng.normal(0, 1, 6) for _ in range(5))
        tau = pid.torque(q.tolist(), qd.tolist(), q_des.tolist(), qd_des.tolist(), ffwd.tolist(), 0.001)
        expected = [
            float(np.clip(p * (a - b) + d * (c - e) + f, -lim, lim))
            for p, d, a, b, c, e, f, lim in zip(kp, kd, q_des, q, qd_des, qd, ffwd, LIMITS)
        ]
        assert tau == expected, "the same arithmetic in the same order: equal to the last bit"


# ---------------------------------------------------------------- command loss, throttling, pacing


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += seconds


def make_source(clock: FakeClock, timeout: float = 0.1) -> CommandSource:
    return CommandSource(NAMES, JointCommand.hold(np.zeros(6)), timeout, clock=clock)


def test_source_holds_before_the_first_command_and_follows_valid_ones() -> None:
    clock = FakeClock()
    source = make_source(clock)
    assert source.holding and not source.lost()
    clock.now += 10.0
    assert not source.lost(), "no command ever came: nothing was lost, the initial hold stays"
    assert source.accept([], np.ones(6), [], []) is True
    assert not source.holding and source.accepted == 1
    np.testing.assert_array_equal(source.command.q_des, np.ones(6))


def test_source_reports_a_loss_after_the_timeout_of_wall_time_and_resumes() -> None:
    clock = FakeClock()
    source = make_source(clock)
    source.accept([], np.ones(6), [], [])
    clock.now += 0.1
    assert not source.lost(), "exactly the timeout: not yet"
    clock.now += 1e-6
    assert source.lost()
    hold = JointCommand.hold(np.full(6, 0.9), np.full(6, 3.0))
    source.hold(hold)
    assert source.holding and not source.lost(), "a loss is reported once"
    assert source.command is hold
    assert source.accept(["elbow_joint"], [2.0], [], []) is True, "the next valid command ends the hold"
    np.testing.assert_array_equal(source.command.q_des, [0.9, 0.9, 2.0, 0.9, 0.9, 0.9])
    np.testing.assert_array_equal(source.command.tau_ffwd, [3.0, 3.0, 0.0, 3.0, 3.0, 3.0])


def test_refused_commands_do_not_count_as_commands() -> None:
    clock = FakeClock()
    source = make_source(clock)
    source.accept([], np.ones(6), [], [])
    before = source.command
    for _ in range(3):
        clock.now += 0.05
        with pytest.raises(CommandError):
            source.accept([], [float("nan")] * 6, [], [])
    assert source.command is before, "a refused message changes nothing"
    assert source.lost(), "0.15 s of refused messages is a loss of command"


def test_restart_counts_the_silence_from_now() -> None:
    clock = FakeClock()
    source = make_source(clock)
    source.accept([], np.ones(6), [], [])
    clock.now += 5.0
    source.restart()
    assert not source.lost()
    with pytest.raises(ValueError, match="timeout"):
        CommandSource(NAMES, JointCommand.hold(np.zeros(6)), 0.0)


def test_keyed_throttle_lets_each_kind_through_once_per_period() -> None:
    clock = FakeClock()
    throttle = KeyedThrottle(5.0, clock=clock)
    assert throttle.allow("nan") == 0
    assert throttle.allow("length") == 0, "another kind is not held back by the first"
    assert throttle.allow("nan") is None
    clock.now += 2.0
    assert throttle.allow("nan") is None
    clock.now += 3.0
    assert throttle.allow("nan") == 2, "two reports were held back"
    assert throttle.allow("nan") is None


def test_pacer_holds_the_real_time_factor() -> None:
    clock = FakeClock()
    pacer = RealTimePacer(0.5, clock=clock, sleep=clock.sleep)
    pacer.wait(0.0)
    clock.now += 0.1
    assert pacer.wait(0.1) == pytest.approx(0.1), "0.1 s simulated at rtf 0.5 is due after 0.2 s"
    clock.now += 1.0
    assert pacer.wait(0.2) == 0.0, "behind schedule: no sleep"
    pacer.restart(0.2)
    assert pacer.wait(0.3) == pytest.approx(0.2)


def test_pacer_without_cap_never_sleeps() -> None:
    clock = FakeClock()
    pacer = RealTimePacer(0.0, clock=clock, sleep=clock.sleep)
    for k in range(5):
        pacer.wait(k * 10.0)
    assert clock.slept == []


# ---------------------------------------------------------------- node parameters


def test_default_parameters_give_locosim_gains_and_lockstep() -> None:
    config, options = parse_parameters({}, urdf_path())
    assert config.control_type is ControlType.TORQUE and config.world == "tavolo"
    np.testing.assert_array_equal(config.kp, [300, 300, 300, 30, 30, 1])
    np.testing.assert_array_equal(config.kd, [20, 20, 20, 5, 5, 0.5])
    assert options.lockstep and options.max_rtf == 0.0 and options.robot_name == "ur5"
    assert options.command_timeout == 0.1 and config.substeps == 1
    assert options.clock_max_rate == 100.0, "unpaced: the time every 10 ms of wall time"


def test_launch_style_parameters_are_parsed() -> None:
    params = {
        "control_type": "position",
        "gui": "true",
        "q_init": "[0.5, -1.0, 1.0, -1.7, -1.7, 0.0]",
        "world": "none",
        "payload_mass": 1,
        "substeps": 4,
        "joint_friction": [0.1] * 6,
    }
    config, options = parse_parameters(params, urdf_path())
    assert config.control_type is ControlType.POSITION and config.gui and config.world is None
    np.testing.assert_array_equal(config.q_init, [0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
    assert config.payload_mass == 1.0 and config.substeps == 4
    np.testing.assert_array_equal(config.joint_friction, [0.1] * 6)
    assert options.max_rtf == 1.0, "a GUI runs at real time unless told otherwise"
    assert options.clock_max_rate == 1000.0, "paced: every step's /clock up to real time"
    assert parse_parameters({"max_rtf": 2.0}, urdf_path())[1].clock_max_rate == 1000.0
    assert parse_parameters({"max_rtf": 0.0, "clock_max_rate": 1000}, urdf_path())[1].clock_max_rate == 1000.0
    assert parse_parameters({"clock_max_rate": "0"}, urdf_path())[1].clock_max_rate == 0.0


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"kp": 3}, r"unknown parameter\(s\) \['kp'\]"),
        ({"control_type": "velocity"}, "control_type must be 'torque' or 'position'"),
        ({"gui": "maybe"}, "gui must be true or false"),
        ({"q_init": "[1, 2]"}, "q_init must have 6 values"),
        ({"world": "moon"}, "parameter world: unknown world 'moon'"),
        ({"max_rtf": -1}, "max_rtf must be >= 0"),
        ({"clock_max_rate": -5}, "clock_max_rate must be >= 0"),
        ({"clock_max_rate": "fast"}, "clock_max_rate must be a number"),
        ({"lockstep_timeout": 0}, "lockstep_timeout must be positive"),
        ({"command_timeout": -0.1}, "command_timeout must be positive"),
        ({"command_timeout": "nan"}, "command_timeout must be finite"),
        ({"substeps": 1.5}, "substeps must be a positive integer"),
        ({"payload_mass": -2}, "payload_mass"),
        ({"gains": {"elbow_joint": {"p": 1}}}, "missing joints"),
        ({"gains": {j: {"p": -1.0} for j in NAMES}}, "gains/shoulder_pan_joint/p must be non-negative"),
        ({"urdf_path": "/nonexistent.urdf"}, "no URDF file"),
    ],
)
def test_bad_parameters_are_refused_by_name(params, message) -> None:
    with pytest.raises(ParameterError, match=message):
        parse_parameters(params, urdf_path())


def test_every_parameter_is_documented() -> None:
    assert all(description for description in PARAMETERS.values())
