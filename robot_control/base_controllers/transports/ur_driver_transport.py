"""Transport to a UR e-Series arm through ur_robot_driver (ROS 1), as Locosim's ``real_robot`` mode uses it.

Names under the driver's namespace ``/<robot>`` (ur_robot_driver's documented interface):

* in: ``joint_states`` (sensor_msgs/JointState, 500 Hz, effort = motor currents, any joint order),
  ``wrench`` (geometry_msgs/WrenchStamped, frame ``tool0_controller``),
  ``ur_hardware_interface/robot_program_running`` (std_msgs/Bool, latched);
* out: ``joint_group_pos_controller/command`` (std_msgs/Float64MultiArray: one position per joint, rad);
* services: ``controller_manager/list_controllers``, ``load_controller``, ``switch_controller``
  (controller_manager_msgs), ``ur_hardware_interface/zero_ftsensor`` (std_srvs/Trigger).

``connect()`` waits a bounded time for all of these and refuses to go on
without them; it loads and starts ``joint_group_pos_controller`` and stops
the controllers that claim the same joints (the trajectory controllers),
and measures the control period from the joint-state stamps. Commands are
positions only (velocities and torques are not sent: the driver takes
none). The wrench is rotated into world axes with the tool orientation of
the same joint state. When ``robot_program_running`` turns false (protective
or emergency stop, program stopped on the pendant) streaming stops at once
and for good: every later ``wait_for_state`` raises ``RobotProgramStopped``.

Joint states are queued: a controller a few periods behind (a busy machine)
answers each state in order and catches up (at most ``CATCH_UP_STATES``, so the
set-points of a catch-up span at most that many periods); further behind, it
skips to the newest state (a real arm must never get a burst of stale
set-points) and the skipped periods count as missed ticks.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import rospy
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray

from base_controllers.transports.robot_transport import JointStateSample, RobotTransport, TransportError, WrenchRequest
from base_controllers.transports.ros_connections import is_connected_to, publisher_node
from base_controllers.transports.ros_messages import TopicsRelease, apply_body_wrench_request
from ros_impedance_controller.direct_topic import publish_function, synchronous_publisher

#: The position controller Locosim adds to the driver's controllers file, and its type.
POSITION_CONTROLLER = "joint_group_pos_controller"
POSITION_CONTROLLER_TYPE = "position_controllers/JointGroupPositionController"
#: controller_manager_msgs/SwitchController strictness.
STRICT = 2
#: Joint states received and not yet used, at most (2 s at 500 Hz).
STATE_QUEUE = 1000
#: Largest backlog answered state by state (20 ms at 500 Hz); beyond it the controller skips to the newest.
CATCH_UP_STATES = 10
#: Joint states whose stamps give the control period.
PERIOD_SAMPLES = 25
#: The simulator's push service (Gazebo's apply_body_wrench), there with the emulated driver only.
PUSH_SERVICE = "/pybullet/apply_body_wrench"
#: Longest wait for the wrench of a joint state, s (wall).
WRENCH_WAIT = 0.002


class RobotProgramStopped(TransportError):
    """The robot program stopped (robot_program_running false): no command is sent any more."""


class UrDriverTransport(RobotTransport):
    """The controller's robot I/O over ur_robot_driver.

    Args:
        joint_names: the controller's joint order (also the order of the position group controller's joints).
        robot_name: the driver's namespace.
        tool_rotation: world rotation (3x3) of tool0 at a joint configuration (the controller's model).
        driver_timeout: how long ``connect`` waits for the driver, s (wall).
    """

    def __init__(
        self,
        joint_names: list[str],
        robot_name: str,
        tool_rotation: Callable[[np.ndarray], np.ndarray],
        driver_timeout: float = 10.0,
    ) -> None:
        self.joint_names = list(joint_names)
        self.robot_name = robot_name
        self.period: float | None = None
        self._ns = f"/{robot_name}"
        self._tool_rotation = tool_rotation
        self._driver_timeout = driver_timeout
        self._cond = threading.Condition()
        self._states: collections.deque[tuple[JointStateSample, float]] = collections.deque(maxlen=STATE_QUEUE)
        self._latest: JointStateSample | None = None
        self._wrenches: collections.deque[tuple[float, np.ndarray]] = collections.deque(maxlen=64)
        self._order: np.ndarray | None = None
        self._names: list[str] | None = None
        self._program_running: bool | None = None
        self._stop_logged = False
        self._streaming = False
        self._release = TopicsRelease(self._cond)
        #: The emulated driver's push service exists (``sim_driver:=ur``); a real driver has none.
        self._push_service = False
        #: The node that publishes the joint states (the driver): the stream starts once it is connected.
        self._driver_node: str | None = None
        self._command = Float64MultiArray()
        self._pub = synchronous_publisher(f"{self._ns}/{POSITION_CONTROLLER}/command", Float64MultiArray)
        # Written without waiting for a subscriber that does not read (direct_topic): a paused echo stops no loop.
        self._publish_command = publish_function(self._pub)
        self._sub_program = rospy.Subscriber(
            f"{self._ns}/ur_hardware_interface/robot_program_running", Bool, self._on_program_running, queue_size=10
        )
        self._sub_wrench = rospy.Subscriber(
            f"{self._ns}/wrench", WrenchStamped, self._on_wrench, queue_size=STATE_QUEUE, tcp_nodelay=True
        )
        self._sub_state = rospy.Subscriber(
            f"{self._ns}/joint_states", JointState, self._on_state, queue_size=STATE_QUEUE, tcp_nodelay=True
        )
        rospy.on_shutdown(self._on_ros_shutdown)

    # ------------------------------------------------------------------ callbacks
    def _on_ros_shutdown(self) -> None:
        self._release.stop()

    def _on_program_running(self, msg: Bool) -> None:
        with self._cond:
            was = self._program_running
            self._program_running = bool(msg.data)
            if was and not msg.data:
                self._streaming = False
            self._cond.notify_all()

    def _on_wrench(self, msg: WrenchStamped) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        with self._cond:
            self._wrenches.append((msg.header.stamp.to_sec(), np.array([f.x, f.y, f.z, t.x, t.y, t.z])))
            self._cond.notify_all()

    def _on_state(self, msg: JointState) -> None:
        if self._names != msg.name:
            try:
                self._order = np.array([list(msg.name).index(n) for n in self.joint_names])
            except ValueError:
                rospy.logerr_throttle(
                    5.0, f"{self._ns}/joint_states lacks a joint of {self.joint_names}: got {list(msg.name)}"
                )
                return
            self._names = msg.name
        if self._driver_node is None:
            self._driver_node = publisher_node(msg)
        order = self._order
        effort = np.array(msg.effort, dtype=float)[order] if len(msg.effort) else np.zeros(len(self.joint_names))
        sample = JointStateSample(
            time=msg.header.stamp.to_sec(),
            q=np.array(msg.position, dtype=float)[order],
            qd=np.array(msg.velocity, dtype=float)[order],
            tau=effort,
        )
        with self._cond:
            self._states.append((sample, time.monotonic()))
            self._latest = sample
            self._cond.notify_all()

    # ------------------------------------------------------------------ start-up
    def _call(self, name: str, service_class: type, *args: object) -> Any:
        """Call a driver service; TransportError naming it when it fails."""
        try:
            return rospy.ServiceProxy(name, service_class)(*args)
        except (rospy.ServiceException, rospy.ROSException) as exc:
            raise TransportError(f"{name} failed: {exc}") from exc

    def _services(self) -> dict[str, str]:
        cm = f"{self._ns}/controller_manager"
        return {
            "list": f"{cm}/list_controllers",
            "load": f"{cm}/load_controller",
            "switch": f"{cm}/switch_controller",
            "zero": f"{self._ns}/ur_hardware_interface/zero_ftsensor",
        }

    def connect(self) -> float:
        """Wait for the driver, start the position group controller; the measured control period, s.

        Raises:
            TransportError: no driver within ``driver_timeout`` (the message lists what is missing),
                the robot program is not running, or the controller switch failed.
        """
        import rosgraph
        import rosservice

        deadline = time.monotonic() + self._driver_timeout
        services = self._services()
        missing: list[str] = []
        while time.monotonic() < deadline and not self.is_shutdown():
            try:
                available = set(rosservice.get_service_list())
            except (rosservice.ROSServiceIOException, rosgraph.MasterException):
                available = set()
            with self._cond:
                missing = [s for s in services.values() if s not in available]
                if self._latest is None:
                    missing.append(f"{self._ns}/joint_states")
                if self._program_running is None:
                    missing.append(f"{self._ns}/ur_hardware_interface/robot_program_running")
            if not missing:
                self._push_service = PUSH_SERVICE in available
                break
            time.sleep(0.1)
        if missing:
            raise TransportError(
                f"no ur driver found at {self._ns} within {self._driver_timeout:g} s: missing {', '.join(missing)}. "
                "Start ur_robot_driver (roslaunch ur_robot_driver ur5e_bringup.launch robot_ip:=... with "
                "joint_group_pos_controller in its controllers file) and the External Control program on the pendant"
            )
        if not self._program_running:
            raise RobotProgramStopped(
                f"{self._ns}/ur_hardware_interface/robot_program_running is false: start the External Control "
                "program on the pendant (play) and clear any protective stop, then start again"
            )
        # The period first: an emulated driver in lockstep stops stepping once the position controller runs
        # and this transport's publisher is connected, until the first command.
        self.period = self._measure_period()
        self._start_position_controller(services)
        self._wait_for_command_subscriber()
        return self.period

    def _wait_for_command_subscriber(self) -> None:
        """Wait (at most ``driver_timeout``) until the started controller subscribes to the command topic:
        a command published before that connection exists is lost (rospy drops it), and the stream's
        first command must arrive. The controller runs in the driver, the node that publishes the joint
        states: another subscriber of the topic (a recorder) connected before it does not count."""
        deadline = time.monotonic() + self._driver_timeout
        while not is_connected_to(self._pub, self._driver_node) and not self.is_shutdown():
            if time.monotonic() > deadline:
                raise TransportError(
                    f"{self._driver_node or 'the driver'} did not subscribe {self._pub.resolved_name} "
                    f"within {self._driver_timeout:g} s: "
                    f"{POSITION_CONTROLLER} started but does not listen"
                )
            time.sleep(0.005)

    def _start_position_controller(self, services: dict[str, str]) -> None:
        from controller_manager_msgs.srv import ListControllers, LoadController, SwitchController

        controllers = self._call(services["list"], ListControllers).controller
        known = {c.name: c for c in controllers}
        if POSITION_CONTROLLER not in known:
            if not self._call(services["load"], LoadController, POSITION_CONTROLLER).ok:
                raise TransportError(
                    f"{services['load']} could not load {POSITION_CONTROLLER} ({POSITION_CONTROLLER_TYPE}): "
                    "add it to the driver's controllers file"
                )
        elif known[POSITION_CONTROLLER].state == "running":
            return
        joints = set(self.joint_names)
        stop = [
            c.name
            for c in controllers
            if c.name != POSITION_CONTROLLER
            and c.state == "running"
            and any(joints & set(r.resources) for r in c.claimed_resources)
        ]
        if not self._call(services["switch"], SwitchController, [POSITION_CONTROLLER], stop, STRICT, False, 0.0).ok:
            raise TransportError(f"{services['switch']} refused to start {POSITION_CONTROLLER} and stop {stop}")
        rospy.loginfo(f"ur driver: started {POSITION_CONTROLLER}, stopped {stop}")

    def _measure_period(self) -> float:
        """Median interval of ``PERIOD_SAMPLES`` joint-state stamps, s."""
        with self._cond:
            self._states.clear()
            if not self._cond.wait_for(
                lambda: len(self._states) > PERIOD_SAMPLES or self.is_shutdown(), self._driver_timeout
            ):
                raise TransportError(f"{self._ns}/joint_states stopped during start-up")
            stamps = np.array([s.time for s, _ in self._states])
        period = round(float(np.median(np.diff(stamps))), 9)
        if not period > 0.0:
            raise TransportError(f"{self._ns}/joint_states stamps do not advance: cannot measure the control period")
        return period

    def zero_ftsensor(self) -> None:
        """``ur_hardware_interface/zero_ftsensor``: the wrist sensor reads zero from now on."""
        from std_srvs.srv import Trigger

        name = self._services()["zero"]
        response = self._call(name, Trigger)
        if not response.success:
            raise TransportError(f"{name} refused: {response.message} (e-Series: the robot must be in remote control)")

    # ------------------------------------------------------------------ RobotTransport
    def _check_program(self) -> None:
        if self._program_running is False:
            if not self._stop_logged:
                self._stop_logged = True
                rospy.logerr(
                    "ur driver: robot_program_running turned false (protective or emergency stop, or the "
                    "program was stopped): streaming stopped; it does not resume by itself"
                )
            raise RobotProgramStopped(
                "robot program stopped (robot_program_running false: protective or emergency stop): "
                "streaming stopped, not resumed"
            )

    def wait_for_state(self, timeout: float) -> JointStateSample:
        with self._cond:
            self._check_program()
            self._drop_backlog()
            ready = self._cond.wait_for(
                lambda: self._states or self._program_running is False or self.is_shutdown(), timeout
            )
            self._check_program()
            if not ready:
                raise TransportError(
                    f"no joint state on {self._ns}/joint_states for {timeout:.1f} s: is the driver still running?"
                )
            if not self._states:
                raise TransportError("shut down while waiting for a joint state")
            self._drop_backlog()
            sample, _ = self._states.popleft()
            sample.wrench = self._world_wrench(sample)
            return sample

    def _drop_backlog(self) -> None:
        """Keep only the newest state when not streaming yet or more than ``CATCH_UP_STATES`` behind; lock held."""
        backlog = len(self._states)
        if backlog <= 1 or (self._streaming and backlog <= CATCH_UP_STATES):
            return
        if self._streaming:
            rospy.logwarn_throttle(
                5.0,
                f"ur driver: the controller fell {backlog} joint states behind (the machine "
                "is too busy): skipping to the newest one",
            )
        newest = self._states[-1]
        self._states.clear()
        self._states.append(newest)

    def _world_wrench(self, sample: JointStateSample) -> np.ndarray:
        """The wrench of the sample's stamp (waited for briefly), rotated into world axes; lock held."""

        def matching() -> np.ndarray | None:
            for stamp, wrench in reversed(self._wrenches):
                if abs(stamp - sample.time) < 1e-6:
                    return wrench
            return None

        wrench = matching()
        if wrench is None and self._wrenches:
            self._cond.wait_for(lambda: matching() is not None or self.is_shutdown(), WRENCH_WAIT)
            wrench = matching()
            if wrench is None:
                wrench = self._wrenches[-1][1]
        if wrench is None:
            return np.zeros(6)
        R = self._tool_rotation(sample.q)
        return np.concatenate([R @ wrench[:3], R @ wrench[3:]])

    def latest_state(self) -> JointStateSample | None:
        return self._latest

    def send_command(self, q_des: np.ndarray, qd_des: np.ndarray, tau_ffwd: np.ndarray) -> None:
        """Publish the positions (rad) on the position group controller; velocities and torques are not sent."""
        with self._cond:
            if self._release.stopping or self._program_running is False:
                return
            if not self._streaming:
                # The stream starts: the states received before it are answered by nobody.
                self._states.clear()
                self._streaming = True
        self._command.data = q_des.tolist()
        self._publish_command(self._command)

    def set_pids(self, *, kp: np.ndarray, kd: np.ndarray, ki: np.ndarray) -> bool:
        rospy.logerr("ur driver: joint gains cannot be set on the real robot (position interface only)")
        return False

    def push(self, request: WrenchRequest) -> bool:
        """The emulated driver's push (``/pybullet/apply_body_wrench``); on a real arm: push by hand."""
        from ros_impedance_controller.srv import ApplyBodyWrench

        name = PUSH_SERVICE
        if not self._push_service:
            rospy.logwarn(
                f"real robot: no simulated push; push the tool by hand now, gently "
                f"({request.force.tolist()} N for the exercise), the emergency stop at hand"
            )
            return False
        try:
            return bool(rospy.ServiceProxy(name, ApplyBodyWrench)(apply_body_wrench_request(request)).success)
        except rospy.ServiceException as exc:
            rospy.logerr(f"{name} failed: {exc}")
            return False

    @property
    def program_stopped(self) -> bool:
        """True once robot_program_running turned false."""
        return self._program_running is False

    def is_shutdown(self) -> bool:
        return self._release.stopping or rospy.is_shutdown()

    def shutdown(self) -> None:
        self._release.stop()
        self._release.release((self._sub_state, self._sub_wrench, self._sub_program, self._pub))
