"""BaseControllerFixed: Locosim's generic controller for fixed-base manipulators.

The controller's robot I/O goes through a :class:`RobotTransport`: ROS topics
of ``ros_impedance_controller`` (default), ur_robot_driver's interface with
``real_robot`` true (a real UR5e, or the simulator's ``driver:=ur``), or
in-process calls to the PyBullet simulator core (``transport="in_process"``:
no master, for tests and sweeps).
The loop keeps Locosim's shape::

    while not controller.is_shutdown():
        controller.updateKinematicsDynamics()
        ...  # compute q_des, qd_des, tau_ffwd
        controller.send_des_jstate(q_des, qd_des, tau_ffwd)
        controller.logData()
        controller.rate.sleep()   # waits for the joint state of the next tick

In lockstep ``rate.sleep()`` waits for the next joint state, not for the
clock, so no tick is lost. Kinematic quantities are in the base frame
(``base_link``, world-aligned, at ``params.base_offset()`` in the world), as
in Locosim.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

import base_controllers.params as conf
from base_controllers.transports.robot_transport import JointStateSample, RobotTransport, TransportError
from base_controllers.utils.log_buffer import LogBuffer
from base_controllers.utils.progress import ProgressReport
from base_controllers.utils.robot_model import getRobotModel
from base_controllers.utils.set_point_limiter import SetPointLimiter, feasible_acceleration
from ros_impedance_controller.finite import all_finite

if TYPE_CHECKING:
    from roslaunch.parent import ROSLaunchParent

    from base_controllers.transports.ur_driver_transport import UrDriverTransport

logger = logging.getLogger(__name__)
#: rospy's log function of each logging level.
_ROSPY_LOG = {logging.INFO: "loginfo", logging.WARNING: "logwarn", logging.ERROR: "logerr"}

#: Name of the simulator node; Locosim's controller checks for it.
SIMULATOR_NODE = "/{robot}/ros_impedance_controller"
#: Wait for the first joint state at start-up, s (wall).
FIRST_STATE_TIMEOUT = 30.0
#: Wait for each following joint state, s (wall).
TICK_TIMEOUT = 5.0
#: Joint set-points move at most this fraction of the URDF velocity limit (a real UR5 refuses faster ones).
SET_POINT_SPEED_FRACTION = 0.8
#: Joint set-point acceleration limit, rad/s^2, where the arm's dynamics allow it (``feasible_acceleration``).
SET_POINT_ACCELERATION = 15.0
#: Share of the URDF effort limits a set-point's acceleration may ask for (the rest: model errors, pushes).
SET_POINT_EFFORT_SHARE = 0.6
#: Lowest fraction of SET_POINT_ACCELERATION the limiter keeps where gravity takes that share.
SET_POINT_ACCELERATION_FLOOR = 0.05
#: The acceleration bound is recomputed every this many commands (the arm's state changes little in 10 ms).
SET_POINT_BOUND_PERIOD = 10
#: The simulator's services that pause and resume its physics (std_srvs/Empty), as Gazebo's.
PAUSE_SERVICE = "/pybullet/pause_physics"
UNPAUSE_SERVICE = "/pybullet/unpause_physics"
#: Wait for the pause service at the end of a run, s (wall).
PAUSE_TIMEOUT = 5.0


def _valid_command(command: tuple[np.ndarray, np.ndarray, np.ndarray], n: int) -> bool:
    """True when every vector of ``command`` has ``n`` finite values."""
    q, qd, tau = command
    shape = (n,)
    if q.shape != shape or qd.shape != shape or tau.shape != shape:
        return False
    return all_finite([*q.tolist(), *qd.tolist(), *tau.tolist()])


class StateRate:
    """Locosim's ``rate`` object: ``sleep()`` ends the tick by waiting for the next joint state."""

    def __init__(self, controller: BaseControllerFixed) -> None:
        self._controller = controller

    def sleep(self) -> None:
        self._controller.wait_next_state()


class BaseControllerFixed:
    """Generic fixed-base controller (Locosim's API).

    Args:
        robot_name: key of ``params.robot_params``.
        params: validated values overriding ``robot_params[robot_name]``.
        transport: ``"ros"`` (default), ``"in_process"``, or a ready :class:`RobotTransport`.
        sim_options: extra keyword arguments of the simulator core's ``SimConfig``
            (world, payload_mass, ...), used by ``startSimulator`` in process.
    """

    #: Python logger of the messages in process (over ROS they go to rospy's log).
    LOGGER: logging.Logger = logger

    def __init__(
        self,
        robot_name: str = "ur5",
        params: dict[str, Any] | None = None,
        transport: str | RobotTransport = "ros",
        sim_options: dict[str, Any] | None = None,
    ) -> None:
        self.robot_name = robot_name
        self.params: dict[str, Any] = dict(conf.robot_params[robot_name])
        self.params.update(params or {})
        self.joint_names: list[str] = list(self.params["joint_names"])
        self.dt: float = float(self.params["dt"])
        self.ee_frame: str = self.params["ee_frame"]
        self.base_offset = np.array([self.params["spawn_x"], self.params["spawn_y"], self.params["spawn_z"]])
        self.sim_options = dict(sim_options or {})
        self.transport: RobotTransport | None = transport if isinstance(transport, RobotTransport) else None
        self.transport_kind = transport if isinstance(transport, str) else "custom"
        if self.transport_kind not in ("ros", "in_process", "custom"):
            raise ValueError(f"transport must be 'ros' or 'in_process', got {transport!r}")
        self.real_robot: bool = bool(self.params.get("real_robot", False)) and self.transport_kind == "ros"
        self.rate = StateRate(self)
        self._launch: ROSLaunchParent | None = None
        self._ur_driver: UrDriverTransport | None = None
        #: Logs a progress line every few wall seconds (``phase``: what runs, ``phase_start``,
        #: ``phase_duration``: its start and length in simulated s, 0 = open-ended).
        self.progress = ProgressReport(self.info)
        self.phase, self.phase_start, self.phase_duration = "start", 0.0, 0.0
        self.initVars()

    # ------------------------------------------------------------------ set-up
    @property
    def use_ros(self) -> bool:
        return self.transport_kind == "ros"

    def startSimulator(
        self, world_name: str | None = None, use_torque_control: bool = True, additional_args: list[str] | None = None
    ) -> None:
        """Make sure a simulator runs: start ``ros_impedance_controller`` unless one does.

        Over ROS the simulator launch file is started through the roslaunch API
        when no node ``/<robot>/ros_impedance_controller`` is registered; in
        process a PyBullet simulator core is created.
        """
        control_type = "torque" if use_torque_control else "position"
        if self.transport_kind == "custom":
            return
        if self.real_robot:
            import rospy

            rospy.loginfo("real robot: no simulator is started (ur_robot_driver must be running)")
            return
        if self.transport_kind == "in_process":
            from base_controllers.transports.in_process_transport import InProcessTransport

            options = {"world": world_name or "empty", **self.sim_options}
            self.transport = InProcessTransport.for_robot(self.robot_name, self.params, control_type, **options)
            return
        self._start_ros_simulator(world_name, control_type, additional_args or [])

    def _start_ros_simulator(self, world_name: str | None, control_type: str, extra: list[str]) -> None:
        import roslaunch
        import rosnode
        import rospy

        node = SIMULATOR_NODE.format(robot=self.robot_name)
        try:
            running = node in rosnode.get_node_names()
        except rosnode.ROSNodeIOException:
            running = False
        if running:
            rospy.loginfo(f"using the running simulator {node}")
            return
        from base_controllers.utils.robot_model import repository_root

        launch_file = str(repository_root() / "launch" / "ros_impedance_controller_ur5.launch")
        args = [f"control_type:={control_type}", f"robot_name:={self.robot_name}", *extra]
        if world_name:
            args.append(f"world:={world_name}")
        uuid = roslaunch.rlutil.get_or_generate_uuid(None, False)
        roslaunch.configure_logging(uuid)
        launch = roslaunch.parent.ROSLaunchParent(uuid, [(launch_file, args)])
        launch.start()
        self._launch = launch
        rospy.loginfo(f"started the simulator: {launch_file} {' '.join(args)}")

    def loadModelAndPublishers(self) -> None:
        """Robot model (Pinocchio) and the ROS transport's topics (over ROS)."""
        self.robot = getRobotModel(self.robot_name)
        self.model = self.robot.model
        self.data = self.robot.data
        self.ee_frame_id = self.model.getFrameId(self.ee_frame)
        speed_limits = SET_POINT_SPEED_FRACTION * np.asarray(self.model.velocityLimit)
        if self.transport is None and self.real_robot:
            self._connect_ur_driver()
            speed_limits = np.minimum(speed_limits, float(self.params["real_robot_max_joint_speed"]))
        self.limiter = SetPointLimiter(speed_limits, SET_POINT_ACCELERATION, self.dt)
        self._nominal_acceleration = np.full(self.model.nv, SET_POINT_ACCELERATION)
        self._effort_limits = np.asarray(self.model.effortLimit, dtype=float)
        #: Masks of the upper triangle with and without its diagonal (np.triu without building them each time).
        self._upper = np.triu(np.ones((self.model.nv, self.model.nv)))
        self._strict_upper = np.triu(np.ones((self.model.nv, self.model.nv)), 1)
        if self.transport is None and self.transport_kind == "ros":
            from base_controllers.transports.ros_transport import RosTransport

            self.transport = RosTransport(self.joint_names, self.robot_name)
        if self.transport is None:
            raise TransportError("no transport: call startSimulator() first (in process)")

    def _connect_ur_driver(self) -> None:
        """Real robot: the ur_robot_driver transport; ``self.dt`` becomes the measured control period.

        Raises TransportError when no driver answers within ``driver_timeout`` s.
        """
        import rospy

        from base_controllers.transports.ur_driver_transport import UrDriverTransport

        transport = UrDriverTransport(
            self.joint_names, self.robot_name, self._tool_rotation, float(self.params["driver_timeout"])
        )
        self.transport = self._ur_driver = transport
        self.dt = transport.connect()
        rospy.loginfo(
            f"ur driver at /{self.robot_name}: control period measured {self.dt * 1e3:.3f} ms "
            f"({1.0 / self.dt:.0f} Hz); set-points at most {self.params['real_robot_max_joint_speed']} rad/s"
        )

    def _tool_rotation(self, q: np.ndarray) -> np.ndarray:
        """World (= base, world-aligned) rotation of the tool frame at ``q`` (own data: the state is left alone)."""
        return self.robot.framePlacement(q, self.ee_frame_id, update_kinematics=True).rotation.copy()

    def initVars(self) -> None:
        """State, references and logs (Locosim's names: q, qd, tau, q_des, qd_des, tau_ffwd, x_ee, ...)."""
        n = len(self.joint_names)
        self.q = np.zeros(n)
        self.qd = np.zeros(n)
        self.tau = np.zeros(n)
        self.q_des = np.array(self.params["q_0"], dtype=float)
        self.qd_des = np.zeros(n)
        self.tau_ffwd = np.zeros(n)
        self.wrench = np.zeros(6)
        self.x_ee = np.zeros(3)
        self.w_R_e = np.eye(3)
        self.g = np.zeros(n)
        # J6, J and h: computed on first use after each updateKinematicsDynamics, at its (q, qd).
        self._model_state = (self.q, self.qd)
        self._J6: np.ndarray | None = np.zeros((6, n))
        self._J: np.ndarray | None = np.zeros((3, n))
        self._h: np.ndarray | None = np.zeros(n)
        self.time = 0.0
        self.start_time = 0.0
        self.ticks = 0
        self.missed_ticks = 0
        self._last_state_time: float | None = None
        self._last_valid_command: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._motion_feedforward = self.params["control_type"] == "torque"
        # The motion torques added to the last command sent (N m): part of the measured tau, not a contact.
        self.motion_tau = np.zeros(n)
        self._commands_since_bound = SET_POINT_BOUND_PERIOD
        self.log = LogBuffer(int(self.params["buffer_size"]))

    @property
    def drives_ros_simulator(self) -> bool:
        """True when the robot is ``ros_impedance_controller`` over ROS (not the real robot, not in process)."""
        return self.use_ros and not self.params.get("real_robot", False)

    def _call_physics_service(self, name: str, timeout: float) -> None:
        """Call the simulator's std_srvs/Empty service ``name``; TransportError when it does not answer."""
        import rospy
        from std_srvs.srv import Empty

        try:
            rospy.wait_for_service(name, timeout=timeout)
            rospy.ServiceProxy(name, Empty)()
        except (rospy.ROSException, rospy.ServiceException) as exc:
            raise TransportError(f"{name} did not answer ({exc}): is the simulator running?") from exc

    def pause_simulation(self) -> None:
        """End of a run on the ROS simulator: pause its physics (Gazebo's pause_physics).

        Nothing waits for this controller's commands any more and the arm
        stands still; the next controller's ``startupProcedure`` resumes it.
        """
        if self.drives_ros_simulator and not self.is_shutdown():
            self._call_physics_service(PAUSE_SERVICE, PAUSE_TIMEOUT)

    def startupProcedure(self) -> None:
        """Wait for the robot, hold where it is; in torque mode set the PD gains through /set_pids.

        Real robot: the wrist sensor is zeroed first (``zero_ftsensor``), as Locosim's start-up does.
        A ROS simulator paused by the controller that ran before is resumed first.
        """
        if self.real_robot:
            if self.params["zero_ftsensor"] and self._ur_driver is not None:
                self._ur_driver.zero_ftsensor()
            # Start the stream by holding where the arm is; the next state is the first control tick's.
            first = self._robot_transport().wait_for_state(FIRST_STATE_TIMEOUT)
            self._robot_transport().send_command(first.q, np.zeros_like(first.q), np.zeros_like(first.q))
        elif self.drives_ros_simulator:
            self._call_physics_service(UNPAUSE_SERVICE, FIRST_STATE_TIMEOUT)
        self._receive_jstate(self._robot_transport().wait_for_state(FIRST_STATE_TIMEOUT))
        self.updateKinematicsDynamics()
        self.start_time = self.time
        self.q_des = self.q.copy()
        self._last_valid_command = (self.q.copy(), np.zeros(len(self.joint_names)), self.g.copy())
        self.limiter.reset(self.q)
        if self.params["control_type"] == "torque":
            self.setPdGains(self.params["kp"], self.params["kd"], self.params["ki"])

    def setPdGains(self, kp: np.ndarray, kd: np.ndarray, ki: np.ndarray | None = None) -> None:
        """Joint gains of the simulator's torque loop (Locosim's PidManager), TransportError if refused."""
        ki = np.zeros(len(self.joint_names)) if ki is None else ki
        if not self._robot_transport().set_pids(
            kp=np.asarray(kp, float), kd=np.asarray(kd, float), ki=np.asarray(ki, float)
        ):
            raise TransportError("the simulator refused the PD gains (/set_pids ack false)")
        tracking = bool(np.any(np.asarray(kp, float) > 0.0) or np.any(np.asarray(kd, float) > 0.0))
        self._motion_feedforward = self.params["control_type"] == "torque" and tracking

    # ------------------------------------------------------------------ I/O
    def _robot_transport(self) -> RobotTransport:
        """The transport, or TransportError before ``startSimulator``/``loadModelAndPublishers`` gave one."""
        if self.transport is None:
            raise TransportError("no transport: call startSimulator() and loadModelAndPublishers() first")
        return self.transport

    def _receive_jstate(self, sample: JointStateSample) -> None:
        """Store one measurement (Locosim's joint-state callback) and count missed ticks."""
        if self._last_state_time is not None:
            gap = sample.time - self._last_state_time
            if gap > 1.5 * self.dt:
                self.missed_ticks += int(round(gap / self.dt)) - 1
        self._last_state_time = sample.time
        self.time = sample.time
        self.q = sample.q
        self.qd = sample.qd
        self.tau = sample.tau
        self.wrench = sample.wrench

    def wait_next_state(self) -> None:
        """End of a tick: block until the joint state of the next tick arrives; a progress line now and then."""
        self._receive_jstate(self._robot_transport().wait_for_state(TICK_TIMEOUT))
        self.ticks += 1
        self.progress.update(self.time, self.phase, self.phase_start, self.phase_duration)

    def send_des_jstate(self, q_des: np.ndarray, qd_des: np.ndarray, tau_ffwd: np.ndarray) -> None:
        """Send joint set-points (rad, rad/s) and feed-forward torques (N m).

        A non-finite or wrongly sized command is not sent: the last valid one
        is repeated instead, so a bug in a controller never moves the arm.
        Position set-points go through ``self.limiter`` (80 % of the URDF joint
        speed limits, an acceleration the drives can give): a step in the
        reference (the lab's 1.3 jump to IK(p_d)) becomes a smooth motion,
        never a jump. In torque mode with tracking gains, ``tau_ffwd`` also
        gets the torques of the set-point's own motion,
        M(q) qdd_des + C(q, qd_des) qd_des (``motion_torques``): Locosim's PD
        (damping ratio about 0.3 on the shoulder) then only corrects errors
        and does not ring when a motion stops.
        """
        n = len(self.joint_names)
        command = (np.asarray(q_des, dtype=float), np.asarray(qd_des, dtype=float), np.asarray(tau_ffwd, dtype=float))
        if not _valid_command(command, n):
            self._warn_bad_command(command)
            if self._last_valid_command is None:
                command = (self.q.copy(), np.zeros(n), self.g.copy())
            else:
                command = self._last_valid_command
        else:
            self._refresh_acceleration_bound()
            q_limited, qd_limited = self.limiter(command[0], command[1])
            self.motion_tau = self.motion_torques(qd_limited) if self._motion_feedforward else np.zeros(n)
            command = (q_limited, qd_limited, command[2] + self.motion_tau)
        self._last_valid_command = command
        self.q_des, self.qd_des, self.tau_ffwd = command
        self._robot_transport().send_command(*command)

    def motion_torques(self, qd_des: np.ndarray) -> np.ndarray:
        """Joint torques (N m) of a set-point moving at ``qd_des`` (rad/s) at the measured q, gravity left out.

        RNEA(q, qd_des, qdd_des) - g(q): M(q) qdd_des + C(q, qd_des) qd_des,
        with qdd_des the change of the velocity set-point since the last tick
        over dt.
        """
        qdd_des = (qd_des - self.qd_des) / self.dt
        return pin.rnea(self.model, self.data, self.q, qd_des, qdd_des) - self.g

    def _refresh_acceleration_bound(self) -> None:
        """Give the limiter ``feasible_set_point_acceleration`` every SET_POINT_BOUND_PERIOD commands."""
        if self._commands_since_bound >= SET_POINT_BOUND_PERIOD:
            self.limiter.set_acceleration(self.feasible_set_point_acceleration())
            self._commands_since_bound = 0
        self._commands_since_bound += 1

    def feasible_set_point_acceleration(self) -> np.ndarray:
        """Joint acceleration bounds of the set-points at the measured state, rad/s^2.

        SET_POINT_ACCELERATION scaled down until every joint's drive needs at
        most SET_POINT_EFFORT_SHARE of its effort limit against M(q) (mass
        matrix, only its absolute values matter), g(q) and the velocity
        torques C(q, qd) qd (``self.h``).
        """
        # crba fills the upper triangle (Pinocchio 3) or the whole matrix (Pinocchio 4): the upper one, mirrored.
        crba = np.abs(pin.crba(self.model, self.data, self.q))
        mass = crba * self._upper + (crba * self._strict_upper).T  # np.triu(crba) + np.triu(crba, 1).T
        return feasible_acceleration(
            mass,
            self.h,
            self._effort_limits,
            self._nominal_acceleration,
            SET_POINT_EFFORT_SHARE,
            SET_POINT_ACCELERATION_FLOOR,
        )

    def _log(self, level: int, message: str, throttle: float = 0.0) -> None:
        """``message`` at ``level`` (``logging.INFO``, ``WARNING``, ``ERROR``): to rospy's log over ROS,
        else to the Python logger ``LOGGER``; over ROS at most once every ``throttle`` s when positive."""
        if not self.use_ros:
            self.LOGGER.log(level, message)
            return
        import rospy

        name = _ROSPY_LOG[level]
        if throttle > 0.0:
            getattr(rospy, f"{name}_throttle")(throttle, message)
        else:
            getattr(rospy, name)(message)

    def info(self, message: str) -> None:
        """An information line in the node's log (rospy over ROS, ``LOGGER`` in process)."""
        self._log(logging.INFO, message)

    def warn(self, message: str) -> None:
        """A warning in the node's log (rospy over ROS, ``LOGGER`` in process)."""
        self._log(logging.WARNING, message)

    def _warn_bad_command(self, command: tuple[np.ndarray, ...]) -> None:
        message = f"refusing a non-finite or malformed command: {[c.tolist() for c in command]}"
        self._log(logging.ERROR, message, throttle=1.0)

    def is_shutdown(self) -> bool:
        return self.transport is not None and self.transport.is_shutdown()

    # ------------------------------------------------------------------ model
    def updateKinematicsDynamics(self) -> None:
        """x_ee, w_R_e (base frame), g(q), J6 / J (LOCAL_WORLD_ALIGNED), h = g + C qd at the current state.

        x_ee, w_R_e and g, which every tick uses, are computed here; J6, J and
        h when first read (the same numbers: the same Pinocchio calls at this
        call's q and qd): most ticks never read them.
        """
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, self.q)
        placement = pin.updateFramePlacement(model, data, self.ee_frame_id)
        self.x_ee = placement.translation.copy()
        self.w_R_e = placement.rotation.copy()
        self.g = pin.computeGeneralizedGravity(model, data, self.q).copy()
        self._model_state = (self.q, self.qd)
        self._J6 = self._J = self._h = None

    @property
    def J6(self) -> np.ndarray:
        """Frame Jacobian of ``ee_frame`` (6 x n, LOCAL_WORLD_ALIGNED, linear rows first) at the model's state."""
        if self._J6 is None:
            q, _ = self._model_state
            pin.computeJointJacobians(self.model, self.data, q)
            self._J6 = pin.getFrameJacobian(
                self.model, self.data, self.ee_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
        return self._J6

    @J6.setter
    def J6(self, value: np.ndarray) -> None:
        self._J6 = value

    @property
    def J(self) -> np.ndarray:
        """The linear rows of ``J6`` (3 x n, m/rad)."""
        if self._J is None:
            self._J = self.J6[:3]
        return self._J

    @J.setter
    def J(self, value: np.ndarray) -> None:
        self._J = value

    @property
    def h(self) -> np.ndarray:
        """Gravity and velocity torques g(q) + C(q, qd) qd at the model's state, N m."""
        if self._h is None:
            q, qd = self._model_state
            self._h = pin.nonLinearEffects(self.model, self.data, q, qd).copy()
        return self._h

    @h.setter
    def h(self, value: np.ndarray) -> None:
        self._h = value

    # ------------------------------------------------------------------ procedures
    def homing_procedure(
        self, dt: float, v_des: float, q_home: np.ndarray, rate: StateRate, tolerance: float = 1e-3
    ) -> None:
        """Drive q_des from the measured q to ``q_home`` at joint speed ``v_des`` (rad/s), never a step.

        Every joint moves along the straight line in joint space with a
        trapezoid-free constant speed profile, all joints arriving together;
        ends when the measured error is below ``tolerance`` rad (or after the
        motion time plus 2 s of settling).
        """
        if self.real_robot:
            v_des = min(v_des, float(self.params["real_robot_homing_velocity"]))
        q_start = self.q.copy()
        q_home = np.asarray(q_home, dtype=float)
        delta = q_home - q_start
        motion_time = float(np.max(np.abs(delta))) / v_des if v_des > 0 else 0.0
        t0 = self.time
        self.phase, self.phase_start, self.phase_duration = "homing", t0, motion_time
        while not self.is_shutdown():
            elapsed = self.time - t0
            s = 1.0 if motion_time <= 0.0 else min(elapsed / motion_time, 1.0)
            q_des = q_start + s * delta
            qd_des = delta / motion_time if 0.0 < s < 1.0 else np.zeros_like(delta)
            self.updateKinematicsDynamics()
            self.send_des_jstate(q_des, qd_des, self.g)
            self.logData()
            rate.sleep()
            if s >= 1.0 and (np.max(np.abs(self.q - q_home)) < tolerance or elapsed > motion_time + 2.0):
                break

    def _log_signals(self) -> dict:
        """The signals logged every tick; a subclass adds its own to this dict."""
        return {
            "time": self.time,
            "q": self.q,
            "qd": self.qd,
            "tau": self.tau,
            "q_des": self.q_des,
            "qd_des": self.qd_des,
            "tau_ffwd": self.tau_ffwd,
            "x_ee": self.x_ee,
            "wrench": self.wrench,
        }

    def logData(self) -> None:
        """Append this tick's signals to ``self.log`` (Locosim's ``*_log`` arrays)."""
        self.log.append(**self._log_signals())

    def deregister_node(self) -> None:
        """Stop: release the transport and any simulator this controller started."""
        if self.transport is not None:
            self.transport.shutdown()
        if self._launch is not None:
            self._launch.shutdown()
            self._launch = None
