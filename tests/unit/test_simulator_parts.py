"""The simulator's rospy-free parts: PID law, wrench schedule, sensor conversion, worlds, commands, lockstep, pacing, parameters."""
from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from base_controllers.utils.robot_model import urdf_path
from ros_impedance_controller.body_wrench import BodyWrench, WrenchSchedule
from ros_impedance_controller.ft_sensor import cross3, environment_wrench
from ros_impedance_controller.joint_command import JointCommand, merge_command
from ros_impedance_controller.joint_controller import JointPIDController
from ros_impedance_controller.lockstep import CommandMailbox
from ros_impedance_controller.node_config import PARAMETERS, ParameterError, parse_parameters
from ros_impedance_controller.pacing import RealTimePacer
from ros_impedance_controller.sim_config import UR5_JOINT_NAMES, ControlType
from ros_impedance_controller.world_description import WorldError, available_worlds, load_world

NAMES = list(UR5_JOINT_NAMES)
LIMITS = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])


# ---------------------------------------------------------------- PID law


def test_pid_law_with_feedforward_and_integral() -> None:
    kp, ki, kd = np.full(6, 10.0), np.full(6, 4.0), np.full(6, 2.0)
    pid = JointPIDController(NAMES, kp, ki, kd, LIMITS)
    q, qd = np.zeros(6), np.full(6, 0.5)
    q_des, qd_des, ffwd = np.full(6, 0.1), np.full(6, 0.2), np.arange(6.0)
    first = pid.torque(q, qd, q_des, qd_des, ffwd, 0.01)
    np.testing.assert_allclose(first, 10 * 0.1 + 2 * (0.2 - 0.5) + 4 * (0.1 * 0.01) + ffwd)
    second = pid.torque(q, qd, q_des, qd_des, ffwd, 0.01)
    np.testing.assert_allclose(second - first, 4 * 0.1 * 0.01)


def test_pid_saturates_and_bounds_the_integral() -> None:
    pid = JointPIDController(NAMES, np.zeros(6), np.full(6, 100.0), np.zeros(6), LIMITS)
    for _ in range(1000):
        tau = pid.torque(np.zeros(6), np.zeros(6), np.ones(6), np.zeros(6), np.zeros(6), 0.01)
    np.testing.assert_allclose(tau, LIMITS)
    recovered = pid.torque(np.zeros(6), np.zeros(6), -np.ones(6), np.zeros(6), np.zeros(6), 0.01)
    np.testing.assert_allclose(recovered, LIMITS - 100.0 * 0.01, rtol=1e-12)


def test_pid_rejects_bad_gains_and_keeps_the_old_ones() -> None:
    pid = JointPIDController(NAMES, np.ones(6), np.zeros(6), np.ones(6), LIMITS)
    with pytest.raises(ValueError, match="kd must be finite and non-negative"):
        pid.set_gains(["elbow_joint"], [1.0], [0.0], [-2.0])
    with pytest.raises(ValueError, match="repeated joint"):
        pid.set_gains(["elbow_joint", "elbow_joint"], [1.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="2 joints but"):
        pid.set_gains(["elbow_joint", "wrist_1_joint"], [1.0], [0.0, 0.0], [0.0, 0.0])
    np.testing.assert_array_equal(pid.gains[2], np.ones(6))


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
    np.testing.assert_allclose(environment_wrench(reading, com, origin), np.concatenate([force, np.zeros(3)]), atol=1e-12)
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
    held = previous.with_positions(NAMES, ["elbow_joint"], [1.5])
    assert (held.q_des[2], held.qd_des[2], held.tau_ffwd[2]) == (1.5, 0.0, 0.0)


@pytest.mark.parametrize(
    ("names", "position", "effort", "message"),
    [
        ([], [0.0] * 5, [], "position has 5 values for 6 joints"),
        (["elbow"], [0.0], [], "unknown joint"),
        (["elbow_joint", "elbow_joint"], [0.0, 0.0], [], "repeated"),
        ([], [0.0] * 6, [0, 0, float("nan"), 0, 0, 0], "effort must be finite"),
    ],
)
def test_malformed_commands_are_refused(names, position, effort, message) -> None:
    with pytest.raises(ValueError, match=message):
        merge_command(JointCommand.hold(np.zeros(6)), NAMES, names, position, [], effort)


# ---------------------------------------------------------------- lockstep mailbox and pacing


def test_mailbox_hands_out_each_post_once() -> None:
    box: CommandMailbox[int] = CommandMailbox()
    assert box.take(0.0) is None
    box.post(1)
    box.post(2)
    assert box.take(0.0) == 2, "the newest post wins"
    assert box.take(0.0) is None
    assert box.posted == 2


def test_mailbox_take_waits_for_a_post_from_another_thread() -> None:
    box: CommandMailbox[str] = CommandMailbox()
    started = threading.Event()

    def poster() -> None:
        started.wait()
        box.post("command")

    thread = threading.Thread(target=poster)
    thread.start()
    started.set()
    assert box.take(5.0) == "command"
    thread.join()


def test_mailbox_take_gives_up_after_the_timeout() -> None:
    box: CommandMailbox[int] = CommandMailbox()
    assert box.take(0.01) is None


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += seconds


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


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"kp": 3}, r"unknown parameter\(s\) \['kp'\]"),
        ({"control_type": "velocity"}, "control_type must be 'torque' or 'position'"),
        ({"gui": "maybe"}, "gui must be true or false"),
        ({"q_init": "[1, 2]"}, "q_init must have 6 values"),
        ({"world": "moon"}, "parameter world: unknown world 'moon'"),
        ({"max_rtf": -1}, "max_rtf must be >= 0"),
        ({"lockstep_timeout": 0}, "lockstep_timeout must be positive"),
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
