"""Transport over the ROS topics and services of ``ros_impedance_controller``.

Topics and services (DESIGN.md): ``/command`` (sensor_msgs/JointState out),
``/<robot>/joint_states`` and ``/<robot>/wrench`` (in), ``/set_pids``,
``/pybullet/apply_body_wrench``. The controller ticks on each arriving joint
state: in lockstep the simulator publishes the state of step k, waits for the
command of step k, then steps. Nothing here waits on ``/clock``.

Shutdown (Ctrl-C, ``rosnode kill``): rospy's hook only raises a flag and wakes
a waiting ``wait_for_state``; the topics stay registered, because the hook
runs at any point of the control loop (in the signal handler, possibly in the
middle of a ``publish``). Commands are dropped from then on (the simulator
holds the arm on command loss) and ``shutdown()``, called once the loop has
ended, releases the topics.
"""

from __future__ import annotations

import threading
import time
import warnings

import numpy as np
import rospy
from geometry_msgs.msg import Point, Vector3, Wrench, WrenchStamped
from sensor_msgs.msg import JointState

from base_controllers.transports.robot_transport import JointStateSample, RobotTransport, TransportError
from base_controllers.transports.ros_connections import is_connected_to, publisher_node


def _direct_publisher(topic: str, message_class: type) -> rospy.Publisher:
    """A publisher that writes from the calling thread (no queue thread), Nagle off.

    In lockstep nothing may be dropped and every hand-off between threads
    costs latency on the loop: rospy without ``queue_size`` sends
    synchronously. rospy warns about the missing queue size; silenced here.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return rospy.Publisher(topic, message_class, queue_size=None, tcp_nodelay=True)


#: Longest wait, before the first command, for the simulator to connect to /command, s (wall; a hang, not load).
CONNECT_WAIT = 30.0
#: Longest wait for the wrench of a step after its joint state, s (wall).
WRENCH_WAIT = 0.002
#: The same wait once the wrenches have come with the stamps of the states (the simulator), s (wall):
#: on a loaded machine the wrench's thread may run late, and a tick must not take the previous one.
WRENCH_IN_STEP_WAIT = 1.0


class RosTransport(RobotTransport):
    """Joint states in, joint commands out, Locosim's services.

    Args:
        joint_names: the controller's joint order.
        robot_name: namespace of the state topics (``/ur5/joint_states``).
    """

    def __init__(self, joint_names: list[str], robot_name: str = "ur5") -> None:
        self.joint_names = list(joint_names)
        self.robot_name = robot_name
        self._cond = threading.Condition()
        self._state: JointStateSample | None = None
        self._seq = 0
        self._returned_seq = 0
        #: Joint names of the last state message and their indices in ``joint_names`` order
        #: (None: the message is already in that order, or unnamed).
        self._names: list[str] | None = None
        self._order: np.ndarray | None = None
        self._wrench = np.zeros(6)
        self._wrench_time = -1.0
        self._wrench_in_step = False
        self._stamp = rospy.Time(0)
        self._command = JointState()
        self._command.name = list(self.joint_names)
        self._stopping = False
        self._released = False
        self._connected = False
        #: The node that publishes the joint states (the simulator): the first command waits for its connection.
        self._robot_node: str | None = None
        self._pub = _direct_publisher("/command", JointState)
        self._sub_wrench = rospy.Subscriber(
            f"/{robot_name}/wrench", WrenchStamped, self._on_wrench, queue_size=1, tcp_nodelay=True
        )
        self._sub_state = rospy.Subscriber(
            f"/{robot_name}/joint_states", JointState, self._on_state, queue_size=1, tcp_nodelay=True
        )
        rospy.on_shutdown(self._on_ros_shutdown)

    def _on_ros_shutdown(self) -> None:
        """rospy's shutdown hook: stop the loop (flag, wake the waiter), release nothing yet."""
        with self._cond:
            self._stopping = True
            self._cond.notify_all()

    def _on_wrench(self, msg: WrenchStamped) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        wrench = np.array([f.x, f.y, f.z, t.x, t.y, t.z])
        with self._cond:
            self._wrench = wrench
            self._wrench_time = msg.header.stamp.to_sec()
            self._cond.notify()

    def _joint_order(self, names: list[str]) -> np.ndarray:
        try:
            return np.array([names.index(n) for n in self.joint_names])
        except ValueError as exc:
            raise TransportError(f"joint state lacks a joint of the controller: {exc}") from exc

    def _on_state(self, msg: JointState) -> None:
        names = msg.name
        if self._names != names:
            self._order = None if not names or list(names) == self.joint_names else self._joint_order(list(names))
            self._names = names
        order = self._order
        q, qd = np.array(msg.position, dtype=float), np.array(msg.velocity, dtype=float)
        tau = np.array(msg.effort, dtype=float) if len(msg.effort) else np.zeros(len(self.joint_names))
        if order is not None:
            q, qd, tau = q[order], qd[order], tau[order]
        stamp = msg.header.stamp
        if self._seq and stamp == self._stamp:
            return  # the same step again: a simulator repeats its state until the first command
        if self._robot_node is None:
            self._robot_node = publisher_node(msg)
        sample = JointStateSample(time=stamp.to_sec(), q=q, qd=qd, tau=tau)
        with self._cond:
            self._state = sample
            self._stamp = stamp
            self._seq += 1
            self._cond.notify()

    def wait_for_state(self, timeout: float) -> JointStateSample:
        with self._cond:
            if not self._cond.wait_for(lambda: self._seq > self._returned_seq or self.is_shutdown(), timeout):
                raise TransportError(
                    f"no joint state on /{self.robot_name}/joint_states for {timeout:.1f} s: is the simulator running?"
                )
            if self._state is None:
                raise TransportError("shut down before the first joint state")
            state = self._state
            # The simulator publishes the wrench of a step just before its joint state, on
            # another connection: wait briefly for the one with the same stamp (not at all when
            # no wrench was ever received: a robot without the sensor).
            if 0.0 <= self._wrench_time < state.time:
                wait = WRENCH_IN_STEP_WAIT if self._wrench_in_step else WRENCH_WAIT
                self._cond.wait_for(lambda: self._wrench_time >= state.time or self.is_shutdown(), wait)
            self._wrench_in_step = self._wrench_time == state.time
            state.wrench = self._wrench
            self._returned_seq = self._seq
            return state

    def latest_state(self) -> JointStateSample | None:
        return self._state

    def send_command(self, q_des: np.ndarray, qd_des: np.ndarray, tau_ffwd: np.ndarray) -> None:
        """Publish one /command; dropped once shutting down (no exception from a closing node)."""
        if self._stopping:
            return
        if not self._connected:
            self._wait_for_subscriber()
        msg = self._command
        msg.header.stamp = self._stamp  # the stamp of the latest joint state, as received
        msg.position = q_des.tolist()
        msg.velocity = qd_des.tolist()
        msg.effort = tau_ffwd.tolist()
        self._pub.publish(msg)

    def _wait_for_subscriber(self) -> None:
        """Before the first command: wait until the simulator is connected to /command.

        A command published before that connection is up is lost, and in
        lockstep the simulator would then wait for it. The simulator is the
        node that publishes the joint states: another subscriber of /command
        (rosbag, a test's recorder) may connect first and does not count.
        Before any joint state (the simulator's name unknown) any subscriber
        counts, and the check is made again at the next command.

        Raises:
            TransportError: the simulator did not connect within ``CONNECT_WAIT`` s.
        """
        node = self._robot_node
        deadline = time.monotonic() + CONNECT_WAIT
        while not is_connected_to(self._pub, node) and not self.is_shutdown():
            if time.monotonic() > deadline:
                raise TransportError(
                    f"{node or 'the simulator'} did not connect to /command within {CONNECT_WAIT:g} s: "
                    "is the simulator running?"
                )
            time.sleep(0.001)
        self._connected = node is not None

    def set_pids(self, kp: np.ndarray, kd: np.ndarray, ki: np.ndarray) -> bool:
        from ros_impedance_controller.msg import pid
        from ros_impedance_controller.srv import set_pids

        try:
            rospy.wait_for_service("/set_pids", timeout=10.0)
            proxy = rospy.ServiceProxy("/set_pids", set_pids)
            data = [
                pid(joint_name=name, p_value=float(p), i_value=float(i), d_value=float(d))
                for name, p, i, d in zip(self.joint_names, kp, ki, kd)
            ]
            return bool(proxy(data).ack)
        except (rospy.ROSException, rospy.ServiceException) as exc:
            rospy.logerr(f"/set_pids failed: {exc}")
            return False

    def apply_body_wrench(
        self,
        body_name: str,
        force: np.ndarray,
        torque: np.ndarray,
        duration: float,
        start_time: float = 0.0,
        reference_frame: str = "world",
    ) -> bool:
        from ros_impedance_controller.srv import ApplyBodyWrench, ApplyBodyWrenchRequest

        request = ApplyBodyWrenchRequest(
            body_name=body_name,
            reference_frame=reference_frame,
            reference_point=Point(0.0, 0.0, 0.0),
            wrench=Wrench(force=Vector3(*map(float, force)), torque=Vector3(*map(float, torque))),
            start_time=rospy.Time.from_sec(start_time),
            duration=rospy.Duration.from_sec(duration),
        )
        try:
            rospy.wait_for_service("/pybullet/apply_body_wrench", timeout=5.0)
            response = rospy.ServiceProxy("/pybullet/apply_body_wrench", ApplyBodyWrench)(request)
        except (rospy.ROSException, rospy.ServiceException) as exc:
            rospy.logerr(f"/pybullet/apply_body_wrench failed: {exc}")
            return False
        if not response.success:
            rospy.logerr(f"/pybullet/apply_body_wrench refused: {response.status_message}")
        return bool(response.success)

    def is_shutdown(self) -> bool:
        return self._stopping or rospy.is_shutdown()

    def shutdown(self) -> None:
        """Stop and release the topics (idempotent); call it from the control loop's thread, after the loop."""
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
        if self._released:
            return
        self._released = True
        self._sub_state.unregister()
        self._sub_wrench.unregister()
        self._pub.unregister()
