"""RosTransport's joint-state callback: joints reordered by name into the controller's order (no master needed)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pytest

rospy = pytest.importorskip("rospy")
sensor_msgs = pytest.importorskip("sensor_msgs.msg")

from base_controllers.transports.robot_transport import TransportError  # noqa: E402
from base_controllers.transports.ros_transport import RosTransport  # noqa: E402

NAMES = ["a", "b", "c"]


class _Publisher:
    """Stands in for rospy.Publisher: the transport is built without a master."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        del args, kwargs
        self.stamps: list = []

    def publish(self, message: object) -> None:
        self.stamps.append(message.header.stamp)

    def unregister(self) -> None:
        pass

    def get_num_connections(self) -> int:
        return 1  # the simulator is connected


@pytest.fixture()
def transport(monkeypatch: pytest.MonkeyPatch) -> RosTransport:
    monkeypatch.setattr(rospy, "Publisher", _Publisher)
    monkeypatch.setattr(rospy, "Subscriber", _Publisher)
    monkeypatch.setattr(rospy, "on_shutdown", lambda hook: None)
    return RosTransport(NAMES, "ur5")


def _state(names: list[str], position: list[float], effort: list[float], secs: int = 1) -> object:
    message = sensor_msgs.JointState(name=names, position=position, velocity=[10 * p for p in position], effort=effort)
    message.header.stamp = rospy.Time(secs, 500_000_000)
    return message


def test_states_in_any_joint_order_come_out_in_the_controllers(transport: RosTransport) -> None:
    cases = [
        (NAMES, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [4.0, 5.0, 6.0]),
        (["c", "a", "b"], [3.0, 1.0, 2.0], [6.0, 4.0, 5.0], [4.0, 5.0, 6.0]),
        (["c", "a", "b"], [3.0, 1.0, 2.0], [], [0.0, 0.0, 0.0]),
        (["b", "c", "a"], [2.0, 3.0, 1.0], [5.0, 6.0, 4.0], [4.0, 5.0, 6.0]),
        ([], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [4.0, 5.0, 6.0]),
    ]
    for k, (names, position, effort, tau) in enumerate(cases):
        transport._on_state(_state(names, position, effort, secs=k))
        sample = transport.wait_for_state(0.1)
        np.testing.assert_array_equal(sample.q, [1.0, 2.0, 3.0], err_msg=str(names))
        np.testing.assert_array_equal(sample.qd, [10.0, 20.0, 30.0], err_msg=str(names))
        np.testing.assert_array_equal(sample.tau, tau, err_msg=str(names))
        assert sample.time == k + 0.5


def test_a_state_without_a_controller_joint_is_refused_every_time(transport: RosTransport) -> None:
    for _ in range(2):
        with pytest.raises(TransportError, match="lacks a joint"):
            transport._on_state(_state(["a", "b", "x"], [1.0, 2.0, 3.0], []))
    transport._on_state(_state(NAMES, [1.0, 2.0, 3.0], []))
    np.testing.assert_array_equal(transport.wait_for_state(0.1).q, [1.0, 2.0, 3.0])


def test_a_command_carries_the_stamp_of_the_latest_state(transport: RosTransport) -> None:
    """Lockstep pairs the command of step k with its state: the command's stamp is that state's."""
    transport.send_command(np.zeros(3), np.zeros(3), np.zeros(3))  # before any state: time 0
    for secs in (3, 4):
        transport._on_state(_state(NAMES, [0.1, 0.2, 0.3], [1.0, 2.0, 3.0], secs=secs))
        transport.send_command(np.zeros(3), np.zeros(3), np.zeros(3))
    assert [stamp.to_sec() for stamp in transport._pub.stamps] == [0.0, 3.5, 4.5]


SIMULATOR = "/ur5/ros_impedance_controller"


class _Connections:
    """rospy's publisher implementation, as far as connections go: the subscriber nodes connected so far.

    ``arrivals`` are the nodes that connect, one more at each query (the simulator may come after a recorder).
    """

    def __init__(self, arrivals: list[str]) -> None:
        self.connected: list[str] = []
        self._arrivals = list(arrivals)

    def has_connection(self, node: str) -> bool:
        if self._arrivals:
            self.connected.append(self._arrivals.pop(0))
        return node in self.connected


class _ConnectingPublisher(_Publisher):
    """A /command publisher whose subscribers connect one by one; each message records who was connected."""

    arrivals: ClassVar[list[str]] = []

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)
        self.impl = _Connections(self.arrivals)
        self.reached: list[list[str]] = []

    def publish(self, message: object) -> None:
        super().publish(message)
        self.reached.append(list(self.impl.connected))

    def get_num_connections(self) -> int:
        return len(self.impl.connected)


@pytest.mark.parametrize(
    "arrivals",
    [
        [SIMULATOR],
        ["/record", SIMULATOR],
        ["/lab_restart_checker", "/record", "/rostopic_echo", SIMULATOR],
    ],
    ids=["simulator alone", "recorder first", "three others first"],
)
def test_the_first_command_waits_for_the_simulator_not_for_any_subscriber(
    monkeypatch: pytest.MonkeyPatch, arrivals: list[str]
) -> None:
    """Whatever connects to /command first, the first command goes out once the simulator is connected.

    A recorder (rosbag, a test's checker) connected before the simulator made
    the connection count 1: the first command went out, the simulator never
    got it and, in lockstep, held the arm until the first /command forever.
    """
    monkeypatch.setattr(_ConnectingPublisher, "arrivals", arrivals)
    monkeypatch.setattr(rospy, "Publisher", _ConnectingPublisher)
    monkeypatch.setattr(rospy, "Subscriber", _Publisher)
    monkeypatch.setattr(rospy, "on_shutdown", lambda hook: None)
    transport = RosTransport(NAMES, "ur5")
    state = _state(NAMES, [0.1, 0.2, 0.3], [1.0, 2.0, 3.0])
    state._connection_header = {"callerid": SIMULATOR, "topic": "/ur5/joint_states"}
    transport._on_state(state)
    transport.wait_for_state(0.1)
    for _ in range(3):
        transport.send_command(np.zeros(3), np.zeros(3), np.zeros(3))
    assert all(SIMULATOR in reached for reached in transport._pub.reached), transport._pub.reached
    assert len(transport._pub.reached) == 3


def test_a_simulator_that_never_connects_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    """Only a recorder on /command: the first command is not sent into the void; the error names the simulator."""
    import base_controllers.transports.ros_transport as ros_transport

    monkeypatch.setattr(ros_transport, "CONNECT_WAIT", 0.0)
    monkeypatch.setattr(_ConnectingPublisher, "arrivals", ["/record"])
    monkeypatch.setattr(rospy, "Publisher", _ConnectingPublisher)
    monkeypatch.setattr(rospy, "Subscriber", _Publisher)
    monkeypatch.setattr(rospy, "on_shutdown", lambda hook: None)
    transport = RosTransport(NAMES, "ur5")
    state = _state(NAMES, [0.1, 0.2, 0.3], [1.0, 2.0, 3.0])
    state._connection_header = {"callerid": SIMULATOR}
    transport._on_state(state)
    with pytest.raises(TransportError, match=f"{SIMULATOR} did not connect to /command"):
        transport.send_command(np.zeros(3), np.zeros(3), np.zeros(3))
    assert transport._pub.reached == []
