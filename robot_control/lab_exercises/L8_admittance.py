#!/usr/bin/env python3
"""Lab 8 node: position control (1.1-1.5), admittance (2.3-2.4), payload estimation (2.5), potential fields (3).

Run it the ROS way::

    roslaunch launch/L8_admittance.launch exercise:=2.3 Kx:=600

or in process, without a master (tests, sweeps)::

    from lab_exercises.L8_admittance import run_lab
    summary = run_lab({"exercise": "1.5", "duration": 5.0}, transport="in_process")

The exercise is chosen by the ``exercise`` parameter; every value of
``L8_conf.lab_params`` and ``params.robot_params['ur5']`` can be overridden by
a private parameter of the same name. Each exercise is a class of
``L8_exercises/`` (``L8_exercises/registry.py`` maps the ids to them): its
preparation, reference, figures and plots; this node runs the loop common to
all. Frames: Cartesian references of section 1-2 are in the base frame
(``base_link``), the goal and obstacles of section 3 in the world frame. At
the end (duration reached or Ctrl-C) the node writes its plots and
``summary.json`` under ``results/L8_<exercise>/`` (``L8_results.py``).
"""

from __future__ import annotations

import gc
import logging
import math
import signal
import sys
import time as wallclock
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

import base_controllers.params as conf
from base_controllers.base_controller_fixed import BaseControllerFixed
from base_controllers.components.inverse_kinematics.inv_kinematics_pinocchio import robotKinematics
from base_controllers.transports.robot_transport import TransportError
from base_controllers.utils import deferred_signals
from base_controllers.utils.parameters import ConfigError, apply_overrides, refuse_unknown
from base_controllers.utils.results import SigtermWatch
from lab_exercises import L8_conf as lab_conf
from lab_exercises import L8_results
from lab_exercises.L8_exercises.registry import exercise_class
from lab_exercises.L8_results import PLOT_SAMPLES, StridedLog, headline  # noqa: F401  (the lab's public names)

if TYPE_CHECKING:
    from lab_exercises.L8_ros_io import LabPublishers

if TYPE_CHECKING:
    from lab_exercises.L8_ros_io import LabPublishers

logger = logging.getLogger("L8_admittance")

ROBOT = "ur5"
#: Node options that are not exercise values (set by the launch file).
NODE_OPTIONS = {"start_simulator", "world", "robot_name", "checked_config", "end_launch"}
#: Parameters this lab had and no longer has, with the reason given when one is set.
REMOVED_PARAMETERS = {
    "control_mode": "the lab streams joint set-points only (Locosim's 'point'); there is no 'trajectory' mode",
    "gripper_sim": "no gripper is simulated (the lab's tool is the bare tool0 flange)",
    "w_postural": "the 3D IK's postural task has strict priority below the position task: no weight to set",
}
#: Where the simulator starts the arm in process: the default ``q_init`` of
#: ros_impedance_controller_ur5.launch, away from q_0 so that homing (1.1) has work to do, rad.
SIMULATOR_START = np.array([0.0, -0.8, 1.0, -1.8, -1.57, 0.0])


def load_parameters(lookup: Callable[[str], Any], given: set[str] | None = None) -> tuple[dict, dict]:
    """Lab and robot parameters: defaults overridden through ``lookup(name)`` (None = not given).

    Raises:
        ConfigError: an unknown or removed name in ``given``, a malformed / out-of-range value, or an
            exercise that cannot run with the robot's values (e.g. 3 in position mode).
    """
    robot_defaults = conf.robot_params[ROBOT]
    if given is not None:
        _refuse_removed(given)
        refuse_unknown(
            given, set(lab_conf.lab_params) | set(robot_defaults) | NODE_OPTIONS, "the lab node's parameters"
        )
    lab = apply_overrides(lab_conf.lab_params, lookup, lab_conf.CONSTRAINTS)
    robot = apply_overrides(robot_defaults, lookup, conf.robot_constraints())
    _check_gains(lab)
    exercise_class(lab["exercise"]).check_config(lab["exercise"], lab, robot)
    if robot["real_robot"] and robot["control_type"] == "torque":
        raise ConfigError(
            "parameter 'control_type': torque is refused with real_robot true: ur_robot_driver takes "
            "joint positions only (joint_group_pos_controller); use control_type position"
        )
    return lab, robot


def _refuse_removed(given: set[str]) -> None:
    for name in sorted(given & set(REMOVED_PARAMETERS)):
        raise ConfigError(f"parameter '{name}' was removed: {REMOVED_PARAMETERS[name]}")


def _check_gains(lab: dict) -> None:
    for name, positive_definite in (("Kx", True), ("Dx", False)):
        matrix = lab[name]
        if not np.allclose(matrix, matrix.T):
            raise ConfigError(f"parameter '{name}': {matrix.tolist()} is not symmetric")
        eigenvalues = np.linalg.eigvalsh(matrix)
        if positive_definite and eigenvalues.min() <= 0.0:
            raise ConfigError(f"parameter '{name}': {matrix.tolist()} must be positive definite (a stiffness > 0)")
        if eigenvalues.min() < 0.0:
            raise ConfigError(f"parameter '{name}': {matrix.tolist()} must be positive semi-definite")


class LabAdmittanceController(BaseControllerFixed):
    """The lab: one controller, the exercise chosen by ``lab['exercise']`` (its class: ``self.family``).

    Args:
        lab: validated ``L8_conf.lab_params`` values.
        robot_params: validated ``params.robot_params['ur5']`` values.
        transport: ``"ros"`` or ``"in_process"``.
        sim_options: simulator options in process (``payload_mass``, ``q_init``, ...).
        world: the world the simulator runs (its obstacles are the planner's);
            default the exercise's (tavolo_obstacles for 3, else tavolo).

    Raises:
        ConfigError: an exercise id that is not in the registry (the message names the valid ones).
    """

    LOGGER = logger

    def __init__(
        self,
        lab: dict,
        robot_params: dict,
        transport: str = "ros",
        sim_options: dict | None = None,
        world: str | None = None,
    ) -> None:
        self.lab = lab
        self.exercise: str = lab["exercise"]
        family = exercise_class(self.exercise)
        self.world_name: str = world or family.default_world
        super().__init__(ROBOT, robot_params, transport, sim_options)
        self.family = family(self)
        self.publishers: LabPublishers | None = None

    # ------------------------------------------------------------------ set-up
    def initVars(self) -> None:
        super().initVars()
        self.q0 = np.array(self.params["q_0"], dtype=float)
        self.p_nominal = np.zeros(3)
        self.p_reference = np.zeros(3)
        self.contact_force = np.zeros(3)
        self.payload_estimate = math.nan
        self.goal_error = math.nan
        self.obstacle_distances = np.full((5, 2), math.nan)
        self.ik_success = True
        self.ik_failures = 0
        self.out_of_workspace = False
        self.exercise_start = 0.0
        self.p_target = np.zeros(3)

    def startSimulator(
        self, world_name: str | None = None, use_torque_control: bool = True, additional_args: list[str] | None = None
    ) -> None:
        """Locosim's ``startSimulator``; the world given becomes the lab's (the planner reads its obstacles)."""
        if world_name:
            self.world_name = world_name
        super().startSimulator(self.world_name, use_torque_control, additional_args)

    def loadModelAndPublishers(self) -> None:
        """Model, components and publishers: everything the exercise needs, imported and built before the first command."""
        super().loadModelAndPublishers()
        self.ikin = robotKinematics(self.robot, self.ee_frame)
        self.family.load()
        if self.use_ros:
            from lab_exercises.L8_ros_io import LabPublishers

            self.publishers = LabPublishers(self)

    # ------------------------------------------------------------------ helpers
    def world(self, p_base: np.ndarray) -> np.ndarray:
        """World point of a base-frame point, m."""
        return self.base_offset + p_base

    def fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Base-frame position and orientation of the tool at ``q`` (own data, leaves the state alone)."""
        placement = self.robot.framePlacement(q, self.ee_frame_id, update_kinematics=True)
        return placement.translation.copy(), placement.rotation.copy()

    def ik_position(self, p_des: np.ndarray, q_guess: np.ndarray, q_postural: np.ndarray) -> np.ndarray:
        """3D IK of tool0 to ``p_des`` (base frame, m) from ``q_guess``, posture towards ``q_postural``, rad."""
        q, success, out = self.ikin.endeffectorInverseKinematicsLineSearch(
            p_des,
            self.ee_frame,
            q_guess,
            verbose=False,
            use_error_as_termination_criteria=False,
            postural_task=True,
            q_postural=q_postural,
        )
        self._note_ik(success, out)
        return q

    def ik_frame(self, p_des: np.ndarray, R_des: np.ndarray, q_guess: np.ndarray) -> np.ndarray:
        """6D IK of tool0 to (``p_des`` m, ``R_des``), base frame, from ``q_guess``, rad."""
        q, success, out = self.ikin.endeffectorFrameInverseKinematicsLineSearch(p_des, R_des, self.ee_frame, q_guess)
        self._note_ik(success, out)
        return q

    def _note_ik(self, success: bool, out_of_workspace: bool) -> None:
        """Track IK results: ``ik_success`` is the last call's, ``ik_failures`` counts the failed calls."""
        if not success and self.ik_failures == 0:
            self.warn(
                f"IK did not reach the target (out of workspace: {out_of_workspace}); "
                "commanding the closest reachable configuration"
            )
        self.ik_failures += 0 if success else 1
        self.ik_success = bool(success)
        self.out_of_workspace = self.out_of_workspace or bool(out_of_workspace)

    def set_point_velocity(self, q_des: np.ndarray) -> np.ndarray:
        """Velocity set-point of a tracked reference: the backward difference of successive IK solutions, rad/s."""
        return (q_des - self.q_des) / self.dt

    def measured_force(self) -> np.ndarray:
        """The force of the wrist F/T sensor's last reading, world axes, N."""
        return np.array(self.wrench[:3], dtype=float)

    # ------------------------------------------------------------------ exercise stages
    def setupExercise(self) -> None:
        """What the exercise computes once from its parameters (targets, IK, polynomials), before the first command."""
        self.p0, self.R0 = self.fk(self.q0)
        self.p_target = self.p0.copy()
        self.R_target = self.R0.copy()
        self.family.setup()

    def prepareExercise(self) -> None:
        """The start of the exercise, after homing to q_0: its clock, then the exercise's own (bias, push, gains)."""
        self.exercise_start = self.time
        self.phase, self.phase_start, self.phase_duration = self.exercise, self.time, self.lab["duration"]
        self.p_nominal = self.p_target.copy()
        self.p_reference = self.p_target.copy()
        if self.is_shutdown():
            return  # Ctrl-C during homing: no exercise, no service call
        self.family.prepare()

    def computeReference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_des, qd_des, tau_ffwd) of the running exercise at ``t`` s after its start."""
        return self.family.reference(t)

    # ------------------------------------------------------------------ logging
    def _log_signals(self) -> dict:
        signals = super()._log_signals()
        signals.update(
            p_nominal=self.p_nominal,
            p_reference=self.p_reference,
            contact_force=self.contact_force,
            payload_estimate=self.payload_estimate,
            goal_error=self.goal_error,
            obstacle_distances=self.obstacle_distances,
        )
        return signals

    def logData(self) -> None:
        super().logData()
        if self.publishers is not None:
            self.publishers.publish(self.ticks)

    # ------------------------------------------------------------------ run
    def run(self) -> dict:
        """Home to q_0, run the exercise until ``duration`` (or shutdown), write the results; the summary.

        The summary's ``wall_time`` and ``cpu_time`` (s) count from the
        robot's first joint state, like ``sim_time``: waiting for the
        simulator to start is not part of the run's pace.
        """
        wall_start, cpu_start = wallclock.perf_counter(), wallclock.process_time()
        duration = self.lab["duration"]
        error: str | None = None
        try:
            self.setupExercise()
            self.startupProcedure()
            wall_start, cpu_start = wallclock.perf_counter(), wallclock.process_time()
            self.p_nominal = self.x_ee.copy()
            self.p_reference = self.x_ee.copy()
            # Everything built so far lives to the end: out of the collector's way during the loop.
            gc.collect()
            gc.freeze()
            self.homing_procedure(self.dt, self.lab["homing_velocity"], self.q0, self.rate)
            self.updateKinematicsDynamics()
            self.prepareExercise()
            while not self.is_shutdown():
                t = self.time - self.exercise_start
                if duration > 0.0 and t >= duration:
                    break
                self.updateKinematicsDynamics()
                q_des, qd_des, tau_ffwd = self.computeReference(t)
                self.send_des_jstate(q_des, qd_des, tau_ffwd)
                self.logData()
                self.rate.sleep()
        except TransportError as exc:
            if not self.is_shutdown():
                error = str(exc)
                self.warn(f"stopping: {exc}")
        except KeyboardInterrupt:
            self.info("interrupted: writing the results")
        wall_time = wallclock.perf_counter() - wall_start
        cpu_time = wallclock.process_time() - cpu_start
        self.endRun(error)
        summary = self.summary(wall_time, error, cpu_time)
        with SigtermWatch() as sigterm:  # roslaunch's SIGTERM, 15 s after Ctrl-C: the record first, plots after
            folder = self.writeResults(summary)
            for line in headline(summary):
                self.info(line)
            self.writePlots(summary, folder, sigterm)
        self.info(f"results: {folder}")
        return summary

    def endRun(self, error: str | None) -> None:
        """After the last command: pause the ROS simulator (a normal end), release the robot's topics.

        The results are written after this, so that nothing waits for this
        node's commands while it plots.
        """
        gc.unfreeze()
        if error is None:
            try:
                self.pause_simulation()
            except TransportError as exc:
                self.warn(f"the simulator was not paused: {exc}")
        if self.use_ros and self.transport is not None:
            self.transport.shutdown()

    # ------------------------------------------------------------------ results (L8_results)
    def results_dir(self) -> Path:
        """The results folder, absolute and normalised (no ``..``)."""
        return L8_results.results_dir(self)

    def summary(self, wall_time: float, error: str | None, cpu_time: float | None = None) -> dict:
        """Figures of the run, SI units (see README: what summary.json holds)."""
        return L8_results.run_summary(self, wall_time, error, cpu_time)

    def writeResults(self, summary: dict) -> Path:
        """The record of the run into ``results_dir()``: summary.json and the logged signals (``L8_results.write_record``)."""
        return L8_results.write_record(self, summary)

    def writePlots(self, summary: dict, folder: Path, sigterm: SigtermWatch | None = None) -> list[str]:
        """The plots (PNG) into ``folder``, then summary.json again listing them (``L8_results.write_plot_files``)."""
        return L8_results.write_plot_files(self, summary, folder, sigterm)


def run_lab(overrides: dict | None = None, transport: str = "in_process", sim_options: dict | None = None) -> dict:
    """Run one exercise in process (no ROS master): validated ``overrides``, the summary returned.

    ``sim_options`` go to the simulator core (e.g. ``{"payload_mass": 1.5}``);
    the world (``sim_options["world"]``) defaults to the exercise's (tavolo_obstacles for exercise 3).
    """
    overrides = dict(overrides or {})
    lab, robot = load_parameters(lambda name: overrides.get(name), set(overrides))
    options: dict[str, Any] = {"world": exercise_class(lab["exercise"]).default_world, "q_init": SIMULATOR_START.copy()}
    if lab["payload_mass"] > 0.0:
        options["payload_mass"] = lab["payload_mass"]
    options.update(sim_options or {})
    world = options.pop("world")
    controller = LabAdmittanceController(lab, robot, transport, options, world=world)
    controller.startSimulator(world, use_torque_control=robot["control_type"] == "torque")
    controller.loadModelAndPublishers()
    try:
        return controller.run()
    finally:
        controller.deregister_node()


def main() -> int:
    """ROS entry point: parameters from the private namespace, exit code 2 on bad configuration."""
    import rospy

    from ros_impedance_controller.world_description import WorldError

    # The lab's clock is the stamp of each joint state (simulated time): the node does not
    # subscribe /clock (one message less to read on every 1 kHz tick); its log lines and
    # throttles run on the wall clock, as the simulator's do.
    rospy.init_node("L8_admittance", anonymous=False, disable_rostime=True)
    for signum in (signal.SIGINT, signal.SIGTERM):  # rospy's shutdown beside the loop, not inside a publish
        deferred_signals.defer(signum)
    prefix = rospy.get_name() + "/"
    given = {name[len(prefix) :] for name in rospy.get_param_names() if name.startswith(prefix)}
    given = {name for name in given if "/" not in name}

    def lookup(name: str) -> Any:
        return rospy.get_param("~" + name) if name in given else None

    try:
        lab, robot = load_parameters(lookup, given)
    except ConfigError as exc:
        rospy.logfatal(f"L8_admittance: refusing to start: {exc}")
        return 2
    world = rospy.get_param("~world", "") or None
    controller = LabAdmittanceController(lab, robot, "ros", world=world)
    end_launch_at_the_end = bool(rospy.get_param("~end_launch", False))
    if rospy.get_param("~start_simulator", True):
        controller.startSimulator(controller.world_name, use_torque_control=robot["control_type"] == "torque")
    try:
        controller.loadModelAndPublishers()
    except WorldError as exc:
        rospy.logfatal(f"L8_admittance: refusing to start: parameter 'world': {exc}")
        controller.deregister_node()
        return 2
    except TransportError as exc:
        rospy.logfatal(f"L8_admittance: {exc}")
        controller.deregister_node()
        return 1
    try:
        summary = controller.run()
    finally:
        controller.deregister_node()
    if summary.get("error"):
        rospy.logerr(f"L8_admittance: {summary['error']}")
        return 1
    if end_launch_at_the_end and not rospy.is_shutdown():  # after Ctrl-C roslaunch is ending already
        from lab_exercises.L8_ros_io import end_launch

        end_launch()
    return 0


if __name__ == "__main__":
    sys.exit(main())
