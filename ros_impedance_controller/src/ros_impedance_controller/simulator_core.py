"""The simulator core: a fixed-base robot in PyBullet, stepped one command period at a time (no rospy).

``PyBulletSimulator(config).step(q_des, qd_des, tau_ffwd)`` integrates
``config.dt`` seconds and returns the measured ``SimState``. Frames: the
robot's root link (``base_link``) sits world-aligned at ``config.spawn``;
every pose, force and point here is in world coordinates unless a
reference link is named.

Physics choices (see the project's FACTS notes):

* inertias are taken from the URDF (``URDF_USE_INERTIA_FROM_FILE``); without
  it PyBullet derives them from the collision meshes and the dynamics no
  longer match Pinocchio's;
* PyBullet's default joint velocity motors are switched off, the default
  link damping is zeroed; URDF ``<dynamics damping>`` is PyBullet's joint
  damping and ``<dynamics friction>`` a Coulomb friction (a velocity motor
  with target 0 whose force is the friction torque);
* in torque mode the PID is recomputed on each of the ``substeps`` physics
  sub-steps (a drive closes its loop faster than the command arrives);
* in position mode a cascade servo tracks q_des / qd_des and tau_ffwd is
  ignored: the position error gives a velocity command within the joint
  speed limits and within the speed the drive can brake from
  (``CascadePositionServo``), which PyBullet's velocity motor, limited to
  the URDF efforts, follows;
* in both modes PyBullet clamps the joint speeds (``maxJointVelocity``, one
  value per body: the lowest URDF velocity limit), as a real drive cannot
  turn faster;
* the wrist force/torque sensor is PyBullet's reaction at
  ``config.sensor_joint``, turned into the wrench that the environment
  applies on the tool (``ft_sensor``).
"""
from __future__ import annotations

import math
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pybullet as pb

from .body_wrench import BodyWrench, WrenchSchedule
from .ft_sensor import environment_wrench
from .joint_controller import CascadePositionServo, JointPIDController
from .sim_config import ControlType, SimConfig
from .sim_state import SimState
from .urdf_resources import resolve_package_uris
from .world_builder import spawn_world
from .world_description import World, load_world

__all__ = ["ControlType", "PyBulletSimulator", "SimConfig", "SimState", "SimulatorError"]

#: Joint types PyBullet can drive here.
_ACTUATED_TYPES = (pb.JOINT_REVOLUTE, pb.JOINT_PRISMATIC)
#: Velocity (rad/s) below which the position-mode Coulomb friction is scaled down linearly.
_FRICTION_SMOOTHING_VELOCITY = 1e-3
#: Share of a joint's own braking capacity (effort limit less gravity, over its inertia) that the
#: position servo plans with: the rest is left for the coupling with the other joints.
_BRAKING_SHARE = 0.5
#: Smallest deceleration (rad/s^2) the position servo plans with (a joint its drive cannot hold).
_MIN_BRAKING = 1.0
#: Joint speed limit (rad/s) where the URDF gives none (PyBullet's default maxJointVelocity).
_NO_SPEED_LIMIT = 100.0
#: Prefix of Gazebo-style scoped link names ("ur5::tool0").
_SCOPE_SEPARATOR = "::"
#: The dtype of the command arrays the fast path takes as they are (numpy's builtin dtypes are singletons).
_FLOAT64 = np.dtype(np.float64)


class SimulatorError(RuntimeError):
    """The simulator cannot be built or driven as asked."""


def _accumulate(mean: Sequence[float], sample: Sequence[float], k: int, count: int) -> Sequence[float]:
    """Running mean of ``count`` samples after adding sample ``k`` (0-based) to the mean of the first k."""
    if count == 1:
        return sample
    if k == 0:
        return [v / count for v in sample]
    return [m + v / count for m, v in zip(mean, sample)]


def _plain_float_list(value: object, size: int) -> list[float] | None:
    """``value`` as a new list when it already holds ``size`` Python floats; else None.

    Taken as they are: a 1-D float64 array, a list or a tuple of floats. For
    anything else (ints, numpy scalars, other shapes) the caller converts with
    numpy; both give the same floats, this skips numpy's conversion (about a
    microsecond a vector) in the common case.
    """
    kind = type(value)
    if kind is np.ndarray:
        if value.dtype is _FLOAT64 and value.shape == (size,):
            return value.tolist()
    elif (kind is list or kind is tuple) and len(value) == size and all(type(v) is float for v in value):
        return list(value)
    return None


class PyBulletSimulator:
    """A fixed-base robot in its own PyBullet client, driven by joint commands.

    One instance owns one PyBullet connection (``close()`` or use as a
    context manager). Stepping is deterministic: the same configuration and
    the same commands give the same states.
    """

    def __init__(self, config: SimConfig) -> None:
        self._config = config
        self._client = pb.connect(pb.GUI if config.gui else pb.DIRECT)
        if self._client < 0:
            raise SimulatorError("cannot connect to PyBullet" + (" with a GUI (is there a display?)" if config.gui else ""))
        self._tmpdir = tempfile.TemporaryDirectory(prefix="pybullet_urdf_")
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ building

    def _build(self) -> None:
        cfg = self._config
        client = self._client
        pb.resetSimulation(physicsClientId=client)
        pb.setGravity(0.0, 0.0, -cfg.gravity, physicsClientId=client)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=cfg.sub_dt,
            numSubSteps=0,
            deterministicOverlappingPairs=1,
            jointFeedbackMode=pb.JOINT_FEEDBACK_IN_WORLD_SPACE,
            physicsClientId=client,
        )
        if cfg.gui:
            pb.configureDebugVisualizer(pb.COV_ENABLE_GUI, 0, physicsClientId=client)
            pb.resetDebugVisualizerCamera(2.2, 45.0, -25.0, list(cfg.spawn[:2]) + [1.0], physicsClientId=client)
        self._robot = self._load_robot()
        self._index_robot()
        self._configure_dynamics()
        self._pid = JointPIDController(cfg.joint_names, cfg.kp, cfg.ki, cfg.kd, self._effort_limits)
        for i, joint in enumerate(self._joints):
            pb.resetJointState(self._robot, joint, float(cfg.q_init[i]), 0.0, physicsClientId=client)
        pb.enableJointForceTorqueSensor(self._robot, self._sensor_joint, True, physicsClientId=client)
        self._payload_index = self._links[cfg.payload_link]
        # PyBullet builds its inverse-dynamics model of a body at the first call and never
        # updates it: build it now, with the URDF's payload mass, and add the difference later.
        self._model_payload_mass = float(pb.getDynamicsInfo(self._robot, self._payload_index, physicsClientId=client)[0])
        zeros = [0.0] * len(self._dof_joints)
        pb.calculateInverseDynamics(self._robot, zeros, zeros, zeros, physicsClientId=client)
        self._payload_mass = self._model_payload_mass
        self.set_payload_mass(cfg.payload_mass)
        self._world = load_world(cfg.world) if cfg.world else World(name="empty", objects=())
        self._world_bodies = spawn_world(client, self._world)
        self._wrenches = WrenchSchedule()
        self._steps = 0
        self._read_joints_and_sensor()
        n = len(self._joints)
        self._state = SimState(time=0.0, q=np.array(self._q), qd=np.array(self._qd), tau=np.zeros(n), wrench=np.zeros(6))

    def _load_robot(self) -> int:
        cfg = self._config
        if not cfg.urdf_path.is_file():
            raise SimulatorError(f"URDF not found: {cfg.urdf_path}")
        text = resolve_package_uris(cfg.urdf_path.read_text())
        resolved = Path(self._tmpdir.name) / cfg.urdf_path.name
        resolved.write_text(text)
        robot = pb.loadURDF(
            str(resolved),
            basePosition=list(cfg.spawn),
            baseOrientation=[0.0, 0.0, 0.0, 1.0],
            useFixedBase=True,
            flags=pb.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=self._client,
        )
        if robot < 0:
            raise SimulatorError(f"PyBullet could not load {cfg.urdf_path}")
        return robot

    def _index_robot(self) -> None:
        cfg = self._config
        client = self._client
        joints: dict[str, tuple] = {}
        self._links: dict[str, int] = {pb.getBodyInfo(self._robot, physicsClientId=client)[0].decode(): -1}
        for j in range(pb.getNumJoints(self._robot, physicsClientId=client)):
            info = pb.getJointInfo(self._robot, j, physicsClientId=client)
            joints[info[1].decode()] = info
            self._links[info[12].decode()] = j
        missing = [name for name in cfg.joint_names if name not in joints]
        if missing:
            raise SimulatorError(f"joints {missing} are not in {cfg.urdf_path.name}; it has {sorted(joints)}")
        fixed = [name for name in cfg.joint_names if joints[name][2] not in _ACTUATED_TYPES]
        if fixed:
            raise SimulatorError(f"joints {fixed} are not revolute or prismatic")
        self._joints = [int(joints[name][0]) for name in cfg.joint_names]
        # PyBullet's degrees of freedom (inverse dynamics order): the movable joints by index.
        self._dof_joints = sorted(int(info[0]) for info in joints.values() if info[2] != pb.JOINT_FIXED)
        self._dof_of_joint = [self._dof_joints.index(j) for j in self._joints]
        self._other_dofs = [(j, d) for d, j in enumerate(self._dof_joints) if j not in self._joints]
        limits = np.array([float(joints[name][10]) for name in cfg.joint_names])
        self._effort_limits = np.where(limits > 0.0, limits, np.inf)
        speeds = np.array([float(joints[name][11]) for name in cfg.joint_names])
        self._speed_limits = np.where(speeds > 0.0, speeds, _NO_SPEED_LIMIT)
        self._urdf_damping = np.array([float(joints[name][6]) for name in cfg.joint_names])
        self._urdf_friction = np.array([float(joints[name][7]) for name in cfg.joint_names])
        if cfg.sensor_joint not in joints:
            raise SimulatorError(f"sensor joint {cfg.sensor_joint!r} is not in {cfg.urdf_path.name}")
        self._sensor_joint = int(joints[cfg.sensor_joint][0])
        # The sensor joint last: _read_joints_and_sensor relies on it.
        self._read_indices = self._joints + [self._sensor_joint]
        self._sensor_child = self._sensor_joint
        for name in (cfg.tool_link, cfg.payload_link):
            if name not in self._links:
                raise SimulatorError(f"link {name!r} is not in {cfg.urdf_path.name}")
        if self._links[cfg.tool_link] != self._sensor_child:
            raise SimulatorError(f"sensor joint {cfg.sensor_joint!r} does not carry link {cfg.tool_link!r}")
        local_com = pb.getDynamicsInfo(self._robot, self._sensor_child, physicsClientId=client)[3]
        self._sensor_com_offset = np.asarray(local_com, dtype=float)
        self._sensor_at_origin = not self._sensor_com_offset.any()

    def _configure_dynamics(self) -> None:
        cfg = self._config
        client = self._client
        self._damping = cfg.joint_damping if cfg.joint_damping is not None else self._urdf_damping
        self._friction = cfg.joint_friction if cfg.joint_friction is not None else self._urdf_friction
        for link in self._links.values():
            pb.changeDynamics(self._robot, link, linearDamping=0.0, angularDamping=0.0, physicsClientId=client)
        for i, joint in enumerate(self._joints):
            pb.changeDynamics(self._robot, joint, jointDamping=float(self._damping[i]), physicsClientId=client)
        # PyBullet keeps one maxJointVelocity per body (the last one set): the lowest limit, for every joint.
        pb.changeDynamics(self._robot, self._joints[0], maxJointVelocity=float(self._speed_limits.min()),
                          physicsClientId=client)
        # Off goes PyBullet's default velocity motor; in torque mode the same motor,
        # with target 0 and the friction torque as its force, is the Coulomb friction.
        self._torque_mode = cfg.control_type is ControlType.TORQUE
        self._has_friction = bool(np.any(self._friction > 0.0))
        self._friction_list = self._friction.tolist()
        n = len(self._joints)
        self._servo = CascadePositionServo(cfg.position_gain / cfg.sub_dt, self._speed_limits)
        self._servo_velocity_gains = [cfg.velocity_gain] * n
        self._servo_forces = np.minimum(self._effort_limits, 1e9).tolist()
        self._servo_linear_range = min(self._servo.linear_range([_MIN_BRAKING]))
        friction = self._friction if self._torque_mode else np.zeros(n)
        pb.setJointMotorControlArray(
            self._robot,
            self._joints,
            pb.VELOCITY_CONTROL,
            targetVelocities=[0.0] * len(self._joints),
            forces=friction.tolist(),
            physicsClientId=client,
        )

    # ------------------------------------------------------------------ properties

    @property
    def config(self) -> SimConfig:
        """The configuration this simulator was built from."""
        return self._config

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Order of every joint vector (commands, states, gains)."""
        return self._config.joint_names

    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self._state.time

    @property
    def dt(self) -> float:
        """Command period, s."""
        return self._config.dt

    @property
    def effort_limits(self) -> np.ndarray:
        """Joint effort limits of the URDF, N m (inf where the URDF gives none)."""
        return self._effort_limits.copy()

    @property
    def speed_limits(self) -> np.ndarray:
        """Joint speed limits of the URDF, rad/s: no joint ever turns faster."""
        return self._speed_limits.copy()

    @property
    def gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(kp, ki, kd) of the torque-mode joint loop, ``joint_names`` order."""
        return self._pid.gains

    @property
    def payload_mass(self) -> float:
        """Mass attached at the tool, kg."""
        return self._payload_mass

    @property
    def joint_damping(self) -> np.ndarray:
        """Viscous joint damping in effect, N m s/rad."""
        return self._damping.copy()

    @property
    def joint_friction(self) -> np.ndarray:
        """Coulomb joint friction in effect, N m."""
        return self._friction.copy()

    @property
    def world(self) -> World:
        """The static world around the robot."""
        return self._world

    @property
    def world_bodies(self) -> dict[str, int]:
        """PyBullet body id of each world object, by name."""
        return dict(self._world_bodies)

    @property
    def robot_id(self) -> int:
        """PyBullet body id of the robot."""
        return self._robot

    @property
    def client(self) -> int:
        """PyBullet physics client id of this simulator."""
        return self._client

    def get_state(self) -> SimState:
        """The state after the last step (at time 0: the initial configuration, no torque, no wrench)."""
        return self._state

    def link_pose(self, link_name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position (m) and rotation matrix of the URDF frame of robot link ``link_name``."""
        return self._link_frame(self._link_index(link_name))

    # ------------------------------------------------------------------ stepping

    def step(self, q_des: Sequence[float], qd_des: Sequence[float], tau_ffwd: Sequence[float]) -> SimState:
        """Advance one command period ``dt`` with the given joint references; return the new state.

        ``q_des`` (rad), ``qd_des`` (rad/s), ``tau_ffwd`` (N m) in
        ``joint_names`` order. Raises ValueError on a wrong size or a
        non-finite value (nothing is stepped then).

        The per-step path works on Python lists and tuples: numpy costs about a
        microsecond per call on six numbers, and this runs on every sub-step.
        """
        q_des_v = self._command_vector("q_des", q_des)
        qd_des_v = self._command_vector("qd_des", qd_des)
        tau_ffwd_v = self._command_vector("tau_ffwd", tau_ffwd)
        if self._torque_mode:
            tau, wrench = self._step_torque(q_des_v, qd_des_v, tau_ffwd_v)
        else:
            tau, wrench = self._step_position(q_des_v, qd_des_v)
        self._steps += 1
        self._state = SimState(
            time=self._steps * self._config.dt,
            q=np.array(self._q),
            qd=np.array(self._qd),
            tau=np.array(tau),
            wrench=np.array(wrench),
        )
        return self._state

    def _step_torque(
        self, q_des: list[float], qd_des: list[float], tau_ffwd: list[float]
    ) -> tuple[Sequence[float], Sequence[float]]:
        """Torque mode: the PID closed on every sub-step; mean torque and mean sensor wrench."""
        cfg = self._config
        tau_mean: Sequence[float] = []
        wrench_mean: Sequence[float] = []
        for k in range(cfg.substeps):
            tau = self._pid.torque(self._q, self._qd, q_des, qd_des, tau_ffwd, cfg.sub_dt)
            pb.setJointMotorControlArray(
                self._robot, self._joints, pb.TORQUE_CONTROL, forces=tau, physicsClientId=self._client
            )
            wrench = self._physics_substep(k)
            tau_mean = _accumulate(tau_mean, tau, k, cfg.substeps)
            wrench_mean = _accumulate(wrench_mean, wrench, k, cfg.substeps)
        return tau_mean, wrench_mean

    def _step_position(self, q_des: list[float], qd_des: list[float]) -> tuple[Sequence[float], Sequence[float]]:
        """Position mode: the cascade servo tracks the references; mean servo torque and sensor wrench."""
        cfg = self._config
        tau_mean: Sequence[float] = []
        wrench_mean: Sequence[float] = []
        for k in range(cfg.substeps):
            command = self._servo.velocity_command(self._q, q_des, qd_des, self._servo_braking(q_des))
            pb.setJointMotorControlArray(
                self._robot,
                self._joints,
                pb.VELOCITY_CONTROL,
                targetVelocities=command,
                velocityGains=self._servo_velocity_gains,
                forces=self._servo_forces,
                physicsClientId=self._client,
            )
            if self._has_friction:
                self._apply_servo_friction()
            wrench = self._physics_substep(k)
            tau_mean = _accumulate(tau_mean, self._motor_torques, k, cfg.substeps)
            wrench_mean = _accumulate(wrench_mean, wrench, k, cfg.substeps)
        return tau_mean, wrench_mean

    def _servo_braking(self, q_des: Sequence[float]) -> list[float] | None:
        """Deceleration (rad/s^2) each joint can brake with now; None while every error is tiny.

        ``_BRAKING_SHARE`` of (effort limit - |gravity torque|) / own inertia
        (the mass-matrix diagonal), at least ``_MIN_BRAKING``. While every
        position error is within the servo's linear range for the smallest
        deceleration (the usual tracking), the braking bound cannot act and is
        not computed.
        """
        bound = self._servo_linear_range
        if all(-bound <= d - m <= bound for d, m in zip(q_des, self._q)):
            return None
        gravity = self.gravity_torques()
        mass = pb.calculateMassMatrix(self._robot, self._dof_positions(self._q), physicsClientId=self._client)
        braking = []
        for i, dof in enumerate(self._dof_of_joint):
            spare = _BRAKING_SHARE * (self._effort_limits[i] - abs(gravity[i])) / mass[dof][dof]
            braking.append(max(spare, _MIN_BRAKING))
        return braking

    def _physics_substep(self, k: int) -> list[float]:
        """Apply the scheduled wrenches, step the physics once, read joints and sensor; return the sensor wrench."""
        if self._wrenches:
            self._apply_wrenches(self._steps * self._config.dt + k * self._config.sub_dt)
        pb.stepSimulation(physicsClientId=self._client)
        return self._read_joints_and_sensor()

    def _command_vector(self, name: str, value: Sequence[float]) -> list[float]:
        """``value`` as a list of one finite float per joint, or ValueError naming ``name``."""
        count = len(self._joints)
        values = _plain_float_list(value, count)
        if values is None:
            values = np.asarray(value, dtype=float).reshape(-1).tolist()
            if len(values) != count:
                raise ValueError(f"{name} must have {count} values (joints {list(self.joint_names)}), got {len(values)}")
        # A sum of finite numbers is finite unless it overflows: then look at each value.
        if not math.isfinite(sum(values)) and not all(math.isfinite(v) for v in values):
            raise ValueError(f"{name} must be finite, got {values}")
        return values

    def _read_joints_and_sensor(self) -> list[float]:
        """Refresh the cached joint positions, velocities and motor torques (tuples); return the sensor wrench.

        One PyBullet call reads the actuated joints and, last, the sensor joint.
        """
        states = pb.getJointStates(self._robot, self._read_indices, physicsClientId=self._client)
        self._q, self._qd, _, self._motor_torques = zip(*states[:-1])
        reaction = states[-1][2]
        if self._sensor_at_origin:
            return [-r for r in reaction]
        link = pb.getLinkState(self._robot, self._sensor_child, computeForwardKinematics=True, physicsClientId=self._client)
        return environment_wrench(np.asarray(reaction), np.asarray(link[0]), np.asarray(link[4])).tolist()

    def _apply_joint_torques(self, tau: Sequence[float]) -> None:
        pb.setJointMotorControlArray(
            self._robot, self._joints, pb.TORQUE_CONTROL, forces=list(tau), physicsClientId=self._client
        )

    def _apply_servo_friction(self) -> None:
        """Coulomb friction as a torque opposing motion (the servo motor is busy tracking)."""
        scale = _FRICTION_SMOOTHING_VELOCITY
        self._apply_joint_torques(
            [-f * max(-1.0, min(1.0, v / scale)) for f, v in zip(self._friction_list, self._qd)]
        )

    def _dof_positions(self, positions: Sequence[float]) -> list[float]:
        """PyBullet's degrees of freedom (inverse-dynamics order): ``positions`` of the driven joints, the others as they are."""
        dof_positions = [0.0] * len(self._dof_joints)
        for joint, dof in self._other_dofs:
            dof_positions[dof] = pb.getJointState(self._robot, joint, physicsClientId=self._client)[0]
        for i, dof in enumerate(self._dof_of_joint):
            dof_positions[dof] = positions[i]
        return dof_positions

    def gravity_torques(self, q: Sequence[float] | None = None) -> np.ndarray:
        """Joint torques (N m, ``joint_names`` order) that hold the robot at rest at ``q`` against gravity.

        ``q`` in rad (default: the measured positions). PyBullet's inverse
        dynamics at zero velocity and acceleration, plus the weight of the
        payload in force now (J^T (0, 0, m g) with the payload point's
        Jacobian: PyBullet's inverse-dynamics model keeps the masses it was
        built with). Raises ValueError on a wrong size or a non-finite value.
        """
        positions = self._q if q is None else self._command_vector("q", q)
        dof_positions = self._dof_positions(positions)
        zeros = [0.0] * len(dof_positions)
        tau = pb.calculateInverseDynamics(self._robot, dof_positions, zeros, zeros, physicsClientId=self._client)
        extra_mass = self._payload_mass - self._model_payload_mass
        if extra_mass != 0.0:
            linear, _ = pb.calculateJacobian(
                self._robot, self._payload_index, [0.0, 0.0, 0.0], dof_positions, zeros, zeros, physicsClientId=self._client
            )
            weight = extra_mass * self._config.gravity
            tau = [t + weight * jz for t, jz in zip(tau, linear[2])]
        return np.array([tau[dof] for dof in self._dof_of_joint])

    # ------------------------------------------------------------------ links and wrenches

    def _link_index(self, body_name: str) -> int:
        name = body_name.split(_SCOPE_SEPARATOR)[-1]
        if name not in self._links:
            raise ValueError(f"unknown link {body_name!r}; the robot has {sorted(self._links)}")
        return self._links[name]

    def _link_frame(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        client = self._client
        if link == -1:
            com_pos, com_orn = pb.getBasePositionAndOrientation(self._robot, physicsClientId=client)
            local = pb.getDynamicsInfo(self._robot, -1, physicsClientId=client)
            inv_pos, inv_orn = pb.invertTransform(local[3], local[4])
            pos, orn = pb.multiplyTransforms(com_pos, com_orn, inv_pos, inv_orn)
        else:
            state = pb.getLinkState(self._robot, link, computeForwardKinematics=True, physicsClientId=client)
            pos, orn = state[4], state[5]
        rotation = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return np.array(pos), rotation

    def apply_body_wrench(
        self,
        body_name: str,
        force: Sequence[float],
        torque: Sequence[float],
        reference_frame: str = "world",
        reference_point: Sequence[float] = (0.0, 0.0, 0.0),
        start_time: float | None = None,
        duration: float = -1.0,
    ) -> BodyWrench:
        """Push robot link ``body_name`` (``tool0`` or ``ur5::tool0``), as Gazebo's apply_body_wrench.

        ``force`` (N) and ``torque`` (N m, a pure couple) are in the axes of
        ``reference_frame``: "world" (or "") or a robot link, whose frame the
        wrench then follows. The force acts at ``reference_point`` (m): with
        "world", an offset from the origin of ``body_name`` in world axes;
        with a link, a point of that link's frame. Zero reproduces Gazebo's
        behaviour in both cases. It starts at ``start_time`` (s of simulated
        time; None or 0 = now) and lasts ``duration`` s (negative = until
        ``clear_body_wrenches``). Raises ValueError on an unknown link or a
        non-finite value.
        """
        link = self._link_index(body_name)
        frame_link = None if reference_frame in ("", "world") else self._link_index(reference_frame)
        values = {}
        for name, value in (("force", force), ("torque", torque), ("reference_point", reference_point)):
            vector = np.asarray(value, dtype=float).reshape(-1)
            if vector.shape != (3,) or not np.all(np.isfinite(vector)):
                raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
            values[name] = vector
        start = self.time if start_time is None or start_time == 0.0 else float(start_time)
        if not (math.isfinite(start) and math.isfinite(duration)):
            raise ValueError(f"start_time and duration must be finite, got {start_time!r}, {duration!r}")
        wrench = BodyWrench(
            body_name=body_name.split(_SCOPE_SEPARATOR)[-1],
            link_index=link,
            force=values["force"],
            torque=values["torque"],
            point=values["reference_point"],
            frame_link=frame_link,
            start_time=start,
            duration=float(duration),
        )
        self._wrenches.add(wrench)
        return wrench

    def clear_body_wrenches(self, body_name: str | None = None) -> int:
        """Stop the wrenches on ``body_name`` (all when None); return how many were removed."""
        name = None if body_name is None else body_name.split(_SCOPE_SEPARATOR)[-1]
        return self._wrenches.clear(name)

    def _link_origin(self, link: int) -> list[float]:
        """World position (m) of the URDF frame of robot link ``link``, without its rotation."""
        if link == -1:
            return self._link_frame(link)[0].tolist()
        state = pb.getLinkState(self._robot, link, computeForwardKinematics=True, physicsClientId=self._client)
        return list(state[4])

    def _apply_wrenches(self, t: float) -> None:
        """Apply the wrenches acting at ``t`` s (world-frame ones on Python floats: this runs every sub-step)."""
        client = self._client
        for wrench in self._wrenches.active(t):
            if wrench.frame_link is None:
                force, torque = wrench.force.tolist(), wrench.torque
                point = [o + d for o, d in zip(self._link_origin(wrench.link_index), wrench.point.tolist())]
            else:
                origin, rotation = self._link_frame(wrench.frame_link)
                force, torque = (rotation @ wrench.force).tolist(), rotation @ wrench.torque
                point = (origin + rotation @ wrench.point).tolist()
            pb.applyExternalForce(self._robot, wrench.link_index, force, point, pb.WORLD_FRAME, physicsClientId=client)
            if torque.any():
                pb.applyExternalTorque(self._robot, wrench.link_index, torque.tolist(), pb.WORLD_FRAME, physicsClientId=client)

    # ------------------------------------------------------------------ configuration

    def set_pids(self, joint_names: Sequence[str], kp: Sequence[float], ki: Sequence[float], kd: Sequence[float]) -> None:
        """Set torque-mode gains of the named joints (Locosim's /set_pids).

        All or nothing: ValueError on an unknown joint or a negative or
        non-finite gain, and the gains stay as they were.
        """
        self._pid.set_gains(joint_names, kp, ki, kd)

    def set_model_configuration(self, joint_names: Sequence[str], positions: Sequence[float]) -> None:
        """Teleport the named joints to ``positions`` (rad), at rest; the others keep their state.

        The torque-mode integral is reset. ValueError (nothing changed) on an
        unknown joint, mismatched lengths or a non-finite position.
        """
        names = list(joint_names)
        values = np.asarray(positions, dtype=float).reshape(-1)
        if values.size != len(names):
            raise ValueError(f"set_model_configuration: {len(names)} joint names but {values.size} positions")
        unknown = [name for name in names if name not in self.joint_names]
        if unknown:
            raise ValueError(f"set_model_configuration: unknown joint(s) {unknown}; known: {list(self.joint_names)}")
        if not np.all(np.isfinite(values)):
            raise ValueError(f"set_model_configuration: positions must be finite, got {values.tolist()}")
        for name, value in zip(names, values):
            joint = self._joints[self.joint_names.index(name)]
            pb.resetJointState(self._robot, joint, float(value), 0.0, physicsClientId=self._client)
        self._pid.reset_integral()
        self._read_joints_and_sensor()
        self._state = SimState(
            time=self._state.time, q=np.array(self._q), qd=np.array(self._qd), tau=self._state.tau, wrench=self._state.wrench
        )

    def set_payload_mass(self, mass: float) -> None:
        """Attach a point mass of ``mass`` kg at the payload link (0 removes it)."""
        if not (math.isfinite(mass) and mass >= 0.0):
            raise ValueError(f"payload mass must be a non-negative number of kg, got {mass!r}")
        pb.changeDynamics(
            self._robot,
            self._payload_index,
            mass=float(mass),
            localInertiaDiagonal=[0.0, 0.0, 0.0],
            physicsClientId=self._client,
        )
        self._payload_mass = float(mass)

    # ------------------------------------------------------------------ lifetime

    def close(self) -> None:
        """Disconnect from PyBullet and remove the temporary URDF; idempotent."""
        if self._client >= 0:
            try:
                pb.disconnect(physicsClientId=self._client)
            except pb.error:
                pass
            self._client = -1
        self._tmpdir.cleanup()

    def __enter__(self) -> "PyBulletSimulator":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
