"""The simulator node's lockstep hand-over, event by event: no master, no thread, no wall-clock race.

The node (``ros_impedance_controller_node.SimulatorNode``) runs on a real
PyBullet core with rospy's publishers, subscribers and services replaced by
stand-ins that record what would go out. Each test plays one order of
events that a loaded machine can produce and checks the steps the node makes.
"""

from __future__ import annotations

import importlib.util
import io
from pathlib import Path

import numpy as np
import pytest

import base_controllers.params as conf
from base_controllers.utils.robot_model import urdf_path
from ros_impedance_controller.lockstep import answers_an_earlier_step, stamp_ns
from ros_impedance_controller.node_config import parse_parameters
from ros_impedance_controller.simulator_core import PyBulletSimulator

rospy = pytest.importorskip("rospy")
sensor_msgs = pytest.importorskip("sensor_msgs.msg")

NODE_SCRIPT = (
    Path(__file__).resolve().parents[2] / "ros_impedance_controller" / "scripts" / "ros_impedance_controller_node.py"
)
Q0 = [0.5, -1.0, 1.0, -1.7, -1.7, 0.0]


def test_a_command_answers_the_step_of_its_stamp() -> None:
    current = stamp_ns(2, 5_000_000)
    assert not answers_an_earlier_step(current, current)
    assert answers_an_earlier_step(current - 1_000_000, current)
    assert not answers_an_earlier_step(current + 1_000_000, current), "a later stamp is not an earlier step"
    assert not answers_an_earlier_step(0, current), "an unstamped command answers whatever is current"


class _Connection:
    """One TCPROS connection as the node looks at it: its header, an open socket."""

    def __init__(self, caller: str) -> None:
        self.header = {"callerid": caller, "topic": "/command"}
        self.socket = object()
        self.done = False

    def close(self) -> None:
        self.socket, self.done = None, True


class _Topic:
    """Stands in for rospy's Publisher, Subscriber and Service; a publisher records the joint states it sends."""

    def __init__(self, name: str, *args: object, **kwargs: object) -> None:
        del kwargs
        self.name = name
        #: A subscriber's message class and callback (rospy: ``data_class().deserialize(bytes)``, then the callback).
        self.data_class, self.callback = args[:2] if len(args) >= 2 else (None, None)
        self.sent: list = []
        self.impl = self
        self.connections: list[_Connection] = []

    def publish(self, message: object) -> None:
        if self.name.endswith("joint_states"):  # what a subscriber reads: the bytes, on either path
            buff = io.BytesIO()
            message.serialize(buff)
            received = sensor_msgs.JointState().deserialize(buff.getvalue())
            self.sent.append((received.header.stamp.to_nsec(), list(received.position)))

    def get_num_connections(self) -> int:
        return len(self.connections)


@pytest.fixture(params=[False, True], ids=["plain", "fast"])
def node(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch):
    """A lockstep simulator node (no pacing: it steps in the command's callback) after its start-up hold step.

    On the plain path (genpy's messages) and the fast path (``/ros_transport/fast_path``: wire format).
    """
    fast_path = request.param
    monkeypatch.setattr(
        rospy, "get_param", lambda name, default=None: fast_path if name.endswith("fast_path") else default
    )
    for name in ("Publisher", "Subscriber", "Service"):
        monkeypatch.setattr(rospy, name, _Topic)
    for name in ("on_shutdown", "loginfo", "logwarn", "loginfo_throttle", "logwarn_throttle"):
        monkeypatch.setattr(rospy, name, lambda *args, **kwargs: None)
    spec = importlib.util.spec_from_file_location("ros_impedance_controller_node", NODE_SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    config, options = parse_parameters({"q_init": Q0, "world": "tavolo", "control_type": "position"}, urdf_path())
    config.spawn = tuple(conf.base_offset())
    simulator = PyBulletSimulator(config)
    sim_node = module.SimulatorNode(simulator, options)
    assert (sim_node._command_sub.data_class is module._WireCommand) == fast_path
    with sim_node._lock:  # what spin() does before its loop
        hold = sim_node._source.command
        state = simulator.step(hold.q_des, hold.qd_des, hold.tau_ffwd)
        sim_node._publisher.greet_with(state)
        sim_node._publisher.publish(state)
    yield sim_node
    simulator.close()


def _states(node) -> list:
    return node._publisher._state_pub.sent


def _answer(node, connection: _Connection, state: tuple[int, list], offset: float = 0.0) -> None:
    """The controller on ``connection`` answers ``state`` (stamp ns, q): q + ``offset`` on the first joint."""
    stamp, q = state
    message = sensor_msgs.JointState(position=[q[0] + offset, *q[1:]], velocity=[0.0] * 6, effort=[0.0] * 6)
    message.header.stamp = rospy.Time(*divmod(stamp, 1_000_000_000))
    buff = io.BytesIO()
    message.serialize(buff)
    received = node._command_sub.data_class().deserialize(buff.getvalue())  # as rospy delivers it, on either path
    received._connection_header = connection.header
    node._command_sub.callback(received)


def test_each_answer_makes_one_step(node) -> None:
    lab = _Connection("/L8_admittance")
    node._command_sub.connections.append(lab)
    for _ in range(5):
        _answer(node, lab, _states(node)[-1])
    stamps = [stamp for stamp, _ in _states(node)]
    assert len(stamps) == 6 and np.all(np.diff(stamps) == 1_000_000), stamps


def test_a_restarted_controller_answers_in_step_after_a_lockstep_timeout(node) -> None:
    """A controller killed, a new one connecting: its answer to step k comes after the timed-out step k + 1.

    That answer drives no step; its answer to k + 1 does, and from then on
    every state is answered in order (before, the new controller ran one
    step behind for the rest of the run).
    """
    first = _Connection("/L8_admittance")
    node._command_sub.connections.append(first)
    for _ in range(3):
        _answer(node, first, _states(node)[-1])
    first.close()  # SIGKILL: its socket closes
    second = _Connection("/L8_admittance")
    node._command_sub.connections.append(second)
    seen_by_second = _states(node)[-1]
    with node._lock:  # no controller connected for lockstep_timeout: spin() steps with the command in force
        node._step_and_publish()
    published = len(_states(node))
    _answer(node, second, seen_by_second, offset=0.01)
    assert len(_states(node)) == published, "an answer to an earlier step must not drive a step"
    for _ in range(3):
        latest = _states(node)[-1]
        _answer(node, second, latest)
        assert _states(node)[-1][0] == latest[0] + 1_000_000
    assert node._late_answers == 1
    np.testing.assert_allclose(node._source.command.q_des, _states(node)[-2][1])


def test_unstamped_commands_always_drive_a_step(node) -> None:
    """A controller that does not stamp its commands (stamp 0) is followed as before."""
    other = _Connection("/rostopic_pub")
    node._command_sub.connections.append(other)
    for _ in range(3):
        _answer(node, other, (0, _states(node)[-1][1]))
    assert len(_states(node)) == 4
