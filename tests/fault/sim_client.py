"""Shared parts of the simulator's test nodes: a client of the node, the tool's FK, /rosout capture, set-up.

Imported by the ``sim_*`` test nodes of this folder (rostest puts a script's
folder first on ``sys.path``) and by ``tests/ros/simulator_node_checker.py``
(which puts this folder on ``sys.path`` itself). Frames: joint vectors in the
UR5's joint order; tool positions in the world frame (m), from Pinocchio's
model of the same URDF on the measured joint positions.
"""
from __future__ import annotations

import threading
import time
import unittest
from collections.abc import Callable, Iterable
from typing import ClassVar

import numpy as np
import pinocchio as pin
import rospy
from geometry_msgs.msg import Point, Vector3, Wrench, WrenchStamped
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import JointState

import base_controllers.params as conf
from base_controllers.utils.robot_model import getRobotModel
from ros_impedance_controller.srv import ApplyBodyWrenchRequest, SetModelConfiguration

Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
NAMES = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
SIMULATOR = "/ur5/ros_impedance_controller"
#: Wall time allowed for one answer of the simulator, s (generous: shared machine).
WAIT = 20.0
SERVICES = (
    "/set_pids",
    "/pybullet/apply_body_wrench",
    "/pybullet/clear_body_wrenches",
    "/pybullet/set_model_configuration",
    "/pybullet/set_payload_mass",
    "/pybullet/pause_physics",
    "/pybullet/unpause_physics",
)


class RobotModel:
    """Pinocchio's UR5: gravity torques (N m) and the tool0 position in the world (m)."""

    def __init__(self) -> None:
        self._robot = getRobotModel("ur5")
        self._tool = self._robot.model.getFrameId("tool0")
        self._offset = np.asarray(conf.base_offset(), dtype=float)

    def gravity(self, q: np.ndarray, payload: float = 0.0) -> np.ndarray:
        """g(q) of the arm plus ``payload`` kg at the tool0 origin: g + J^T (0, 0, m g)."""
        q = np.asarray(q, dtype=float)
        tau = pin.computeGeneralizedGravity(self._robot.model, self._robot.data, q).copy()
        if payload:
            jacobian = pin.computeFrameJacobian(self._robot.model, self._robot.data, q, self._tool, pin.LOCAL_WORLD_ALIGNED)
            tau += jacobian[:3].T @ np.array([0.0, 0.0, payload * 9.81])
        return tau

    def tool_position(self, q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(self._robot.model, self._robot.data, np.asarray(q, dtype=float))
        return self._robot.data.oMf[self._tool].translation + self._offset


def q_of(message: JointState) -> np.ndarray:
    """Joint positions of a joint state in the UR5's joint order, rad."""
    return np.array([message.position[message.name.index(n)] for n in NAMES])


def command(q_des, qd_des=None, tau=None, names=None) -> JointState:
    """A /command message (no names: the UR5's joint order)."""
    message = JointState()
    message.name = list(names or [])
    message.position = [float(v) for v in q_des]
    message.velocity = [float(v) for v in (qd_des if qd_des is not None else np.zeros(len(q_des)))]
    message.effort = [float(v) for v in (tau if tau is not None else np.zeros(len(q_des)))]
    return message


class SimClient:
    """Records every joint state (with its wall arrival time) and wrench; sends commands.

    ``answer_with(factory)`` makes the client answer each arriving state
    with ``factory(state)`` from the subscriber thread, as a lockstep
    controller does; ``None`` stops answering.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self.states: list[JointState] = []
        self.arrivals: list[float] = []
        self.wrenches: list[WrenchStamped] = []
        self._answer: Callable[[JointState], JointState] | None = None
        self._pub = rospy.Publisher("/command", JointState, queue_size=1, tcp_nodelay=True)
        self._state_sub = rospy.Subscriber(
            "/ur5/joint_states", JointState, self._on_state, queue_size=10000, tcp_nodelay=True
        )
        self._wrench_sub = rospy.Subscriber(
            "/ur5/wrench", WrenchStamped, self._on_wrench, queue_size=10000, tcp_nodelay=True
        )

    def _on_state(self, message: JointState) -> None:
        with self._cond:
            if self.states and message.header.stamp == self.states[-1].header.stamp:
                return  # the same step again: the simulator repeats its state until the first command
            self.states.append(message)
            self.arrivals.append(time.monotonic())
            answer = self._answer
            self._cond.notify_all()
        if answer is not None:
            self._pub.publish(answer(message))

    def _on_wrench(self, message: WrenchStamped) -> None:
        with self._cond:
            self.wrenches.append(message)
            self._cond.notify_all()

    def wait_connected(self) -> None:
        deadline = time.monotonic() + WAIT
        while time.monotonic() < deadline:
            if self._pub.get_num_connections() and self._state_sub.get_num_connections():
                return
            time.sleep(0.05)
        raise AssertionError("the simulator's topics did not connect")

    def count(self) -> int:
        with self._cond:
            return len(self.states)

    def wait_state(self, after: int, timeout: float = WAIT) -> JointState:
        """The first state received after ``after`` states."""
        with self._cond:
            if not self._cond.wait_for(lambda: len(self.states) > after, timeout):
                raise AssertionError(f"no joint state after #{after} within {timeout} s")
            return self.states[after]

    def wait_wrench(self, stamp_ns: int, timeout: float = WAIT) -> None:
        """Wait until the wrench stamped ``stamp_ns`` has arrived (it travels on its own connection)."""
        with self._cond:
            if not self._cond.wait_for(
                lambda: any(w.header.stamp.to_nsec() >= stamp_ns for w in self.wrenches[-5:]), timeout
            ):
                raise AssertionError(f"no wrench stamped {stamp_ns} ns within {timeout} s")

    def send(self, message: JointState) -> None:
        self._pub.publish(message)

    def leave(self) -> None:
        """Stop being a controller: close the /command publisher (the simulator sees no controller)."""
        self._pub.unregister()

    def exchange(self, message: JointState) -> JointState:
        """Send a command answering the latest state; return the state it produced (lockstep)."""
        n = self.count()
        self.send(message)
        return self.wait_state(n)

    def hold(self, model: RobotModel, q: np.ndarray, steps: int, payload: float = 0.0) -> JointState:
        """``steps`` lockstep exchanges holding ``q`` with the gravity feed-forward of the measured q."""
        state = self.exchange(command(q, tau=model.gravity(q, payload)))
        for _ in range(steps - 1):
            state = self.exchange(command(q, tau=model.gravity(q_of(state), payload)))
        return state

    def answer_with(self, factory: Callable[[JointState], JointState] | None) -> None:
        with self._cond:
            self._answer = factory

    def states_since(self, index: int) -> list[JointState]:
        with self._cond:
            return list(self.states[index:])

    def wrenches_between(self, first_ns: int, last_ns: int) -> list[WrenchStamped]:
        with self._cond:
            return [w for w in self.wrenches if first_ns <= w.header.stamp.to_nsec() <= last_ns]


class RosoutRecorder:
    """Every /rosout message of the simulator node."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self.messages: list[Log] = []
        self._sub = rospy.Subscriber("/rosout", Log, self._on_log, queue_size=1000)

    def _on_log(self, message: Log) -> None:
        if message.name != SIMULATOR:
            return
        with self._cond:
            self.messages.append(message)
            self._cond.notify_all()

    def wait_connected(self) -> None:
        deadline = time.monotonic() + WAIT
        while self._sub.get_num_connections() == 0:
            if time.monotonic() > deadline:
                raise AssertionError("/rosout of the simulator did not connect")
            time.sleep(0.05)

    def wait_for(self, level: int, *fragments: str, timeout: float = 10.0) -> Log:
        """The first message at ``level`` whose text holds every fragment; AssertionError after ``timeout`` s."""

        def match() -> Log | None:
            return next((m for m in self.messages if m.level == level and all(f in m.msg for f in fragments)), None)

        with self._cond:
            if not self._cond.wait_for(lambda: match() is not None, timeout):
                seen = [f"{m.level}: {m.msg}" for m in self.messages[-10:]]
                raise AssertionError(f"no /rosout message at level {level} with {fragments}; last ones: {seen}")
            return match()


def reset_to(q: np.ndarray) -> None:
    """Teleport the arm to ``q`` at rest (held there until the next command)."""
    response = rospy.ServiceProxy("/pybullet/set_model_configuration", SetModelConfiguration)(NAMES, list(map(float, q)))
    if not response.success:
        raise AssertionError(f"set_model_configuration refused: {response.status_message}")


def wait_for_simulator(client: SimClient) -> None:
    """Wait for the simulator's services, then for ``client``'s topics to connect and its first joint state."""
    for name in SERVICES:
        rospy.wait_for_service(name, timeout=WAIT)
    client.wait_connected()
    client.wait_state(0)


def push_request(
    force: Iterable[float], duration: float = 0.1, body: str = "ur5::tool0", frame: str = "world"
) -> ApplyBodyWrenchRequest:
    """A /pybullet/apply_body_wrench request: ``force`` (N, axes of ``frame``) at ``body``'s origin, no torque.

    It starts at once (start time 0) and lasts ``duration`` s of simulated time.
    """
    return ApplyBodyWrenchRequest(
        body_name=body,
        reference_frame=frame,
        reference_point=Point(0.0, 0.0, 0.0),
        wrench=Wrench(force=Vector3(*force), torque=Vector3(0.0, 0.0, 0.0)),
        start_time=rospy.Time(0),
        duration=rospy.Duration(duration),
    )


class SimulatorTestCase(unittest.TestCase):
    """A test case against the running simulator node: the model and a client, connected before the tests.

    Subclasses name their ROS node (``NODE``); ``CLIENT`` is the client's
    class; with ``WITH_ROSOUT`` they also get ``rosout``, connected too.
    """

    NODE: ClassVar[str]
    CLIENT: ClassVar[type[SimClient]] = SimClient
    WITH_ROSOUT: ClassVar[bool] = False
    model: RobotModel
    client: SimClient
    rosout: RosoutRecorder

    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node(cls.NODE)
        cls.model = RobotModel()
        cls.client = cls.CLIENT()
        if cls.WITH_ROSOUT:
            cls.rosout = RosoutRecorder()
        wait_for_simulator(cls.client)
        if cls.WITH_ROSOUT:
            cls.rosout.wait_connected()
