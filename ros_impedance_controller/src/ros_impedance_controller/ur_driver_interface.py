"""``driver:=ur``: the PyBullet arm behind ur_robot_driver's ROS 1 interface (UR e-Series), the ROS shell.

Namespace ``/<robot>`` (``ur5``). Exactly what the lab's real-robot
transport uses of the driver, and nothing of Locosim's ``/command``:

==========================================================  ==========================================  =====================
name                                                        type                                        what
==========================================================  ==========================================  =====================
``/<robot>/joint_states``                                   sensor_msgs/JointState                      out, ``loop_hz`` (500)
``/<robot>/wrench``                                         geometry_msgs/WrenchStamped                 out, ``loop_hz``, frame ``tool0_controller``
``/<robot>/ur_hardware_interface/robot_program_running``    std_msgs/Bool, latched                      out, on change
``/<robot>/joint_group_pos_controller/command``             std_msgs/Float64MultiArray                  in, once loaded
``/<robot>/controller_manager/list_controllers``            controller_manager_msgs/ListControllers     service
``/<robot>/controller_manager/load_controller``             controller_manager_msgs/LoadController      service
``/<robot>/controller_manager/unload_controller``           controller_manager_msgs/UnloadController    service
``/<robot>/controller_manager/switch_controller``           controller_manager_msgs/SwitchController    service
``/<robot>/ur_hardware_interface/zero_ftsensor``            std_srvs/Trigger                            service
==========================================================  ==========================================  =====================

Joint states come in the driver's order (sorted by name: ``elbow_joint``
first), effort = current-like (A, ``motor_currents``). The position group
controller's joints are the robot's joint order (shoulder_pan ... wrist_3),
as Locosim's controllers file lists them; a command of another length or
with a non-finite value is not executed (logged). Simulator-only extras,
under ``/pybullet/``: ``apply_body_wrench``, ``clear_body_wrenches``,
``protective_stop`` (std_srvs/Trigger) and ``/clock``.

Protective stop (tool force above ``protective_stop_force`` or
``/pybullet/protective_stop``): the arm stops where it is,
``robot_program_running`` turns false, commands are ignored from then on.
Pace: lockstep (default) once a controller is connected to the command topic
with the position group controller running: each step waits for the next
command while that publisher is connected; otherwise (no publisher, the
controller not started, protective stop, ``lockstep:=false``)
the loop runs at real time, one control period per period of wall time,
catching up after short delays. Free-running, steps are *missed* when more than one
step the emulation took on schedule passed between two commands of a stream
(``missed_on_time``; the steps it took late, catching up after the machine
held it, are ``late_steps`` and do not count). Statistics for the tests go to the
parameter ``/pybullet/ur_driver_stats`` (every 0.5 s and at the end).
"""

from __future__ import annotations

import collections
import threading
import time

import numpy as np
import rospy
from controller_manager_msgs.msg import ControllerState, HardwareInterfaceResources
from controller_manager_msgs.srv import (
    ListControllers,
    ListControllersResponse,
    LoadController,
    LoadControllerResponse,
    SwitchController,
    SwitchControllerResponse,
    UnloadController,
    UnloadControllerResponse,
)
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import Trigger, TriggerResponse

from ros_impedance_controller.direct_topic import publish_function, synchronous_publisher
from ros_impedance_controller.finite import all_finite
from ros_impedance_controller.node_config import NodeOptions
from ros_impedance_controller.sim_state import SimState
from ros_impedance_controller.simulator_core import PyBulletSimulator
from ros_impedance_controller.ur_driver_emulation import (
    POSITION_CONTROLLER,
    ControllerManager,
    UrDriverOptions,
    WristSensor,
    motor_currents,
    tool_force_exceeds,
)
from ros_impedance_controller.wrench_service import advertise_wrench_services

#: Longer than this behind the wall clock (s), the real-time loop starts afresh instead of catching up.
CATCH_UP_LIMIT = 0.25
#: How often a lockstep wait re-checks that the command's publisher is still connected, s.
CONNECTION_POLL = 0.05
#: Period of the statistics parameters, s (wall), and their name.
STATS_PERIOD = 0.5
STATS_PARAM = "/pybullet/ur_driver_stats"


class UrDriverNode:
    """The simulator as ur_robot_driver: controller manager, position group controller, sensor, stops.

    One condition (``self._lock``) guards the simulator and the driver's
    state; the loop thread steps, the subscriber and service threads change
    commands and controllers.
    """

    def __init__(
        self, simulator: PyBulletSimulator, options: NodeOptions, driver: UrDriverOptions, payload_mass: float = 0.0
    ) -> None:
        self._sim = simulator
        self._options = options
        self._driver = driver
        self._payload_mass = payload_mass
        self._payload_pending = driver.payload_after_zero and payload_mass > 0.0
        if self._payload_pending:
            simulator.set_payload_mass(0.0)
        self._lock = threading.Condition()
        self._joints = tuple(simulator.joint_names)
        self._order = sorted(range(len(self._joints)), key=lambda i: self._joints[i])
        self._manager = ControllerManager.ur_default(self._joints)
        self._sensor = WristSensor(driver.ft_bias, driver.ft_noise, driver.ft_seed)
        q = simulator.get_state().q
        self._hold = q.copy()
        self._command = q.copy()
        self._previous_target = q.copy()
        #: Commands received and not yet stepped: lockstep steps them one by one, in order; free-running the
        #: newest is taken (as ros_control does, the others are never executed).
        self._queue: collections.deque[np.ndarray] = collections.deque()
        self._streaming = False
        self._program_running = True
        self._stop_reason = ""
        #: Counters and the protective stop, written together to STATS_PARAM.
        self._stats: dict[str, int] = {
            "steps": 0,
            "lockstep_steps": 0,
            "free_steps": 0,
            "late_restarts": 0,
            "commands": 0,
            "commands_refused": 0,
            "commands_after_stop": 0,
            "stale_steps": 0,
            "zeroed": 0,
            "late_steps": 0,
            "missed_on_time": 0,
            "lockstep_backlog": 0,
            "streaming_free_steps": 0,
        }
        self._stop_stats: dict[str, bool | float | str] = {"stopped": False, "stop_time": -1.0, "stop_reason": ""}
        self._fresh_command = False
        #: Free-running steps kept on schedule since the last command (a gap of more than one: missed steps).
        self._steps_since_command = 0
        robot = options.robot_name
        self._robot = robot
        self._command_sub: rospy.Subscriber | None = None
        self._state_msg = JointState(name=[self._joints[i] for i in self._order])
        self._wrench_msg = WrenchStamped()
        self._wrench_msg.header.frame_id = "tool0_controller"
        # Written without waiting for a subscriber that does not read (direct_topic): the driver's loop goes on.
        self._publish_state = publish_function(synchronous_publisher(f"/{robot}/joint_states", JointState))
        self._publish_wrench = publish_function(synchronous_publisher(f"/{robot}/wrench", WrenchStamped))
        self._publish_clock = publish_function(synchronous_publisher("/clock", Clock))
        self._running_pub = synchronous_publisher(
            f"/{robot}/ur_hardware_interface/robot_program_running", Bool, latch=True
        )
        cm = f"/{robot}/controller_manager"
        rospy.Service(f"{cm}/list_controllers", ListControllers, self._on_list)
        rospy.Service(f"{cm}/load_controller", LoadController, self._on_load)
        rospy.Service(f"{cm}/unload_controller", UnloadController, self._on_unload)
        rospy.Service(f"{cm}/switch_controller", SwitchController, self._on_switch)
        rospy.Service(f"/{robot}/ur_hardware_interface/zero_ftsensor", Trigger, self._on_zero)
        advertise_wrench_services(self._sim, self._lock)
        rospy.Service("/pybullet/protective_stop", Trigger, self._on_protective_stop)
        rospy.on_shutdown(self._wake)

    # ------------------------------------------------------------------ loop

    def spin(self) -> None:
        """Step and publish until shutdown."""
        self._running_pub.publish(Bool(data=True))
        with self._lock:
            self._publish(self._sim.get_state(), self._sensor.read(self._sim.get_state().wrench, self._tool_rotation()))
        rospy.loginfo(
            f"ur driver emulation at /{self._robot}: {self._driver.loop_hz:g} Hz, lockstep "
            f"{self._options.lockstep}, protective stop above {self._driver.protective_stop_force:g} N"
        )
        timer = rospy.Timer(rospy.Duration(STATS_PERIOD), lambda _event: self._write_stats())
        period = self._driver.period
        due = time.monotonic()
        on_time = True
        try:
            while not rospy.is_shutdown():
                with self._lock:
                    if self._lockstep_active():
                        if not self._queue:
                            self._lock.wait(CONNECTION_POLL)
                            continue
                        if len(self._queue) > 1:
                            self._stats["lockstep_backlog"] += 1
                        self._command = self._queue.popleft()
                        self._step()
                        self._stats["lockstep_steps"] += 1
                        due = time.monotonic()
                        continue
                    if self._streaming:
                        self._stats["streaming_free_steps"] += 1
                    if self._queue:
                        self._command = self._queue[-1]
                        self._queue.clear()
                    self._step()
                    self._stats["free_steps"] += 1
                    if on_time:
                        self._steps_since_command += 1
                due += period
                delay = due - time.monotonic()
                on_time = delay > -period
                if not on_time:
                    self._stats["late_steps"] += 1
                if delay > 0.0:
                    time.sleep(delay)
                elif delay < -CATCH_UP_LIMIT:
                    self._stats["late_restarts"] += 1
                    due = time.monotonic()
        finally:
            timer.shutdown()
            self._write_stats()

    def _lockstep_active(self) -> bool:
        """Lockstep applies while the program runs and a controller is connected to the command topic with
        ``joint_group_pos_controller`` running (streaming, or about to stream: the emulation then waits for
        its first command, so no state is in flight when the stream starts); lock held."""
        connected = self._command_sub is not None and self._command_sub.get_num_connections() > 0
        if self._streaming and not connected:
            self._streaming = False
        ready = self._streaming or (connected and self._manager.running(POSITION_CONTROLLER))
        return self._options.lockstep and ready and self._program_running

    def _target(self) -> tuple[np.ndarray, np.ndarray]:
        """(q_des, qd_des) of this step: the position group controller's command, else hold; lock held."""
        if self._program_running and self._manager.running(POSITION_CONTROLLER):
            q_des = self._command
        else:
            q_des = self._hold
        qd_des = (q_des - self._previous_target) / self._driver.period
        self._previous_target = q_des.copy()
        return q_des, qd_des

    def _step(self) -> None:
        """One control period with the target in force, then its publication; lock held."""
        if self._streaming and not self._fresh_command:
            self._stats["stale_steps"] += 1
        self._fresh_command = bool(self._queue)
        q_des, qd_des = self._target()
        state = self._sim.step(q_des, qd_des, np.zeros(len(self._joints)))
        self._stats["steps"] += 1
        reading = self._sensor.read(state.wrench, self._tool_rotation())
        if self._program_running and tool_force_exceeds(state.wrench, self._driver.protective_stop_force):
            force = float(np.linalg.norm(state.wrench[:3]))
            self._protective_stop(f"tool force {force:.1f} N above {self._driver.protective_stop_force:g} N")
        self._publish(state, reading)

    def _tool_rotation(self) -> np.ndarray:
        return self._sim.link_pose("tool0")[1]

    def _publish(self, state: SimState, reading: np.ndarray) -> None:
        stamp = rospy.Time()
        stamp.secs, stamp.nsecs = divmod(round(state.time * 1e9), 1_000_000_000)
        wrench = self._wrench_msg
        wrench.header.stamp = stamp
        f, t = wrench.wrench.force, wrench.wrench.torque
        f.x, f.y, f.z, t.x, t.y, t.z = reading.tolist()
        self._publish_wrench(wrench)
        msg = self._state_msg
        msg.header.stamp = stamp
        order = self._order
        q, qd, current = state.q.tolist(), state.qd.tolist(), motor_currents(state.tau.tolist())
        msg.position = [q[i] for i in order]
        msg.velocity = [qd[i] for i in order]
        msg.effort = [current[i] for i in order]
        self._publish_state(msg)
        self._publish_clock(Clock(clock=stamp))

    def _protective_stop(self, reason: str) -> None:
        """Stop where the arm is, program not running, commands ignored; lock held."""
        self._program_running = False
        self._streaming = False
        self._hold = self._sim.get_state().q.copy()
        self._stop_reason = reason
        self._stop_stats.update(stopped=True, stop_time=self._sim.time, stop_reason=reason)
        self._running_pub.publish(Bool(data=False))
        rospy.logwarn(f"PROTECTIVE STOP: {reason}; robot_program_running false, commands ignored")
        self._lock.notify_all()

    def _wake(self) -> None:
        with self._lock:
            self._lock.notify_all()

    def _write_stats(self) -> None:
        with self._lock:
            stats = {**self._stats, **self._stop_stats}
        try:
            rospy.set_param(STATS_PARAM, stats)
        except (ConnectionError, OSError):
            pass

    # ------------------------------------------------------------------ command

    def _on_command(self, message: Float64MultiArray) -> None:
        """joint_group_pos_controller's command: one position per joint, robot joint order."""
        data = list(message.data)
        with self._lock:
            self._stats["commands"] += 1
            if not self._program_running:
                self._stats["commands_after_stop"] += 1
                return
            if not self._manager.running(POSITION_CONTROLLER):
                return
            if len(data) != len(self._joints) or not all_finite(data):
                self._stats["commands_refused"] += 1
                rospy.logerr_throttle(
                    5.0,
                    f"joint_group_pos_controller: command of {len(data)} values {data} not "
                    f"executed: needs {len(self._joints)} finite positions",
                )
                return
            self._queue.append(np.array(data, dtype=float))
            if self._streaming and self._steps_since_command > 1:
                self._stats["missed_on_time"] += self._steps_since_command - 1
            self._steps_since_command = 0
            self._streaming = True
            self._fresh_command = True
            self._lock.notify_all()

    # ------------------------------------------------------------------ controller manager

    def _on_list(self, _request: object) -> ListControllersResponse:
        with self._lock:
            states = [
                ControllerState(
                    name=c.name,
                    state=c.state,
                    type=c.type,
                    claimed_resources=[
                        HardwareInterfaceResources(
                            hardware_interface=c.hardware_interface, resources=self._manager.resources(c.name)
                        )
                    ],
                )
                for c in self._manager.loaded.values()
            ]
        return ListControllersResponse(controller=states)

    def _on_load(self, request: LoadController._request_class) -> LoadControllerResponse:
        with self._lock:
            ok = self._manager.load(request.name)
            if ok and request.name == POSITION_CONTROLLER and self._command_sub is None:
                self._command_sub = rospy.Subscriber(
                    f"/{self._robot}/{POSITION_CONTROLLER}/command",
                    Float64MultiArray,
                    self._on_command,
                    queue_size=500,
                    tcp_nodelay=True,
                )
        if not ok:
            rospy.logerr(f"load_controller {request.name!r} failed: unknown or already loaded")
        return LoadControllerResponse(ok=ok)

    def _on_unload(self, request: UnloadController._request_class) -> UnloadControllerResponse:
        with self._lock:
            ok = self._manager.unload(request.name)
            if ok and request.name == POSITION_CONTROLLER and self._command_sub is not None:
                self._command_sub.unregister()
                self._command_sub = None
        return UnloadControllerResponse(ok=ok)

    def _on_switch(self, request: SwitchController._request_class) -> SwitchControllerResponse:
        with self._lock:
            was_running = self._manager.running(POSITION_CONTROLLER)
            ok, started = self._manager.switch(
                list(request.start_controllers), list(request.stop_controllers), int(request.strictness)
            )
            q = self._sim.get_state().q.copy()
            if POSITION_CONTROLLER in started:
                self._command = q  # the controller starts by holding the current position
                self._queue.clear()
            if was_running and not self._manager.running(POSITION_CONTROLLER):
                self._hold = q
                self._streaming = False
        if ok:
            rospy.loginfo(
                f"switch_controller: started {list(request.start_controllers)}, "
                f"stopped {list(request.stop_controllers)}"
            )
        else:
            rospy.logerr(
                f"switch_controller refused: start {list(request.start_controllers)}, "
                f"stop {list(request.stop_controllers)} (unknown controller or two claim the same joints)"
            )
        return SwitchControllerResponse(ok=ok)

    # ------------------------------------------------------------------ hardware interface

    def _on_zero(self, _request: object) -> TriggerResponse:
        with self._lock:
            self._sensor.zero()
            self._stats["zeroed"] += 1
            mounted = self._payload_pending
            if mounted:
                self._sim.set_payload_mass(self._payload_mass)
                self._payload_pending = False
        if mounted:
            rospy.loginfo(
                f"zero_ftsensor: sensor zeroed with the tool empty; payload of {self._payload_mass} kg mounted now"
            )
        return TriggerResponse(success=True, message="Successfully zeroed the force torque sensor")

    def _on_protective_stop(self, _request: object) -> TriggerResponse:
        with self._lock:
            if self._program_running:
                self._protective_stop("requested through /pybullet/protective_stop")
        return TriggerResponse(success=True, message="protective stop")
