#!/usr/bin/env python3
"""Lab 8 node: position control (1.1-1.5), admittance (2.3-2.4), payload estimation (2.5), potential fields (3).

Run it the ROS way::

    roslaunch launch/L8_admittance.launch exercise:=2.3 Kx:=600

or in process, without a master (tests, sweeps)::

    from lab_exercises.L8_admittance import run_lab
    summary = run_lab({"exercise": "1.5", "duration": 5.0}, transport="in_process")

The exercise is chosen by the ``exercise`` parameter; every value of
``L8_conf.lab_params`` and ``params.robot_params['ur5']`` can be overridden by
a private parameter of the same name. Frames: Cartesian references of section
1-2 are in the base frame (``base_link``), the goal and obstacles of section 3
in the world frame. At the end (duration reached or Ctrl-C) the node writes
its plots and ``summary.json`` under ``results/L8_<exercise>/``.
"""
from __future__ import annotations

import copy
import gc
import logging
import math
import sys
import time as wallclock
from pathlib import Path
from typing import Any
from collections.abc import Callable

import numpy as np

import base_controllers.params as conf
from base_controllers.base_controller_fixed import BaseControllerFixed
from base_controllers.components.inverse_kinematics.inv_kinematics_pinocchio import robotKinematics
from base_controllers.transports.robot_transport import TransportError
from base_controllers.utils.math_tools import computeOrientationError, eul2Rot, rot2eul
from base_controllers.utils.parameters import ConfigError, apply_overrides, refuse_unknown
from base_controllers.utils.results import write_json_atomic
from base_controllers.utils.robot_model import repository_root
from lab_exercises import L8_conf as lab_conf
from lab_exercises.L8_plots import write_plots

logger = logging.getLogger("L8_admittance")

ROBOT = "ur5"
#: Exercises of section 2 (admittance), of the Cartesian position exercises, and of the planner.
ADMITTANCE_EXERCISES = ("2.3", "2.4")
CARTESIAN_EXERCISES = ("1.3", "1.4", "1.5")
PLANNER_EXERCISE = "3"
#: Obstacles of the world tavolo_obstacles (ERRATA), world frame, m.
CUBE_SIDE = 0.25
CUBE_CENTER = np.array([0.125, 0.75, 0.975])
CYLINDER_RADIUS = 0.125
CYLINDER_HEIGHT = 0.3
CYLINDER_CENTER = np.array([0.6, 0.25, 1.0])
#: Node options that are not exercise values (set by the launch file).
NODE_OPTIONS = {"start_simulator", "world", "robot_name", "checked_config", "end_launch"}
#: Most samples per signal the plots draw. Plotting costs time in proportion to the samples,
#: and after Ctrl-C roslaunch allows 15 s before SIGTERM: a 12-minute run took 15.4 s in full.
#: 20 s at 1 kHz are drawn in full; longer runs every k-th sample.
PLOT_SAMPLES = 20000
#: Where the simulator starts the arm in process: the default ``q_init`` of
#: ros_impedance_controller_ur5.launch, away from q_0 so that homing (1.1) has work to do, rad.
SIMULATOR_START = np.array([0.0, -0.8, 1.0, -1.8, -1.57, 0.0])


def load_parameters(lookup: Callable[[str], Any], given: set[str] | None = None) -> tuple[dict, dict]:
    """Lab and robot parameters: defaults overridden through ``lookup(name)`` (None = not given).

    Raises:
        ConfigError: an unknown name in ``given``, or a malformed / out-of-range value.
    """
    robot_defaults = conf.robot_params[ROBOT]
    if given is not None:
        refuse_unknown(given, set(lab_conf.lab_params) | set(robot_defaults) | NODE_OPTIONS, "the lab node's parameters")
    lab = apply_overrides(lab_conf.lab_params, lookup, lab_conf.CONSTRAINTS)
    robot = apply_overrides(robot_defaults, lookup, conf.robot_constraints())
    _check_gains(lab)
    if robot["real_robot"]:
        _refuse_on_real_robot(lab, robot)
    if lab["exercise"] == PLANNER_EXERCISE and robot["control_type"] != "torque":
        raise ConfigError("parameter 'control_type': exercise 3 (potential fields) needs control_type torque")
    return lab, robot


def _refuse_on_real_robot(lab: dict, robot: dict) -> None:
    """What a UR5e through ur_robot_driver cannot do, refused at start-up (Locosim refuses torque mode too)."""
    if lab["exercise"] == PLANNER_EXERCISE:
        raise ConfigError("parameter 'exercise': exercise 3 (potential fields) is refused with real_robot true: it "
                          "commands joint torques, and ur_robot_driver takes joint positions only")
    if robot["control_type"] == "torque":
        raise ConfigError("parameter 'control_type': torque is refused with real_robot true: ur_robot_driver takes "
                          "joint positions only (joint_group_pos_controller); use control_type position")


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


class StridedLog:
    """Every ``stride``-th row of a log (same interface as ``LogBuffer`` for reading): what the plots draw."""

    def __init__(self, log: Any, stride: int) -> None:
        self._log = log
        self._stride = max(int(stride), 1)

    def __len__(self) -> int:
        return len(range(0, len(self._log), self._stride))

    def __getitem__(self, name: str) -> np.ndarray:
        return self._log[name][:: self._stride]

    def __contains__(self, name: str) -> bool:
        return name in self._log


class LabAdmittanceController(BaseControllerFixed):
    """The lab: one controller, the exercise chosen by ``lab['exercise']``.

    Args:
        lab: validated ``L8_conf.lab_params`` values.
        robot_params: validated ``params.robot_params['ur5']`` values.
        transport: ``"ros"`` or ``"in_process"``.
        sim_options: simulator options in process (``world``, ``payload_mass``).
    """

    def __init__(self, lab: dict, robot_params: dict, transport: str = "ros",
                 sim_options: dict | None = None) -> None:
        self.lab = lab
        self.exercise: str = lab["exercise"]
        super().__init__(ROBOT, robot_params, transport, sim_options)
        self.publishers = None

    # ------------------------------------------------------------------ set-up
    def initVars(self) -> None:
        super().initVars()
        self.q0 = np.array(self.params["q_0"], dtype=float)
        self.p_nominal = np.zeros(3)
        self.p_reference = np.zeros(3)
        self.contact_force = np.zeros(3)
        self.payload_estimate = math.nan
        self.goal_error = math.nan
        self.min_distance = math.nan
        self.goal_clearance = math.nan
        self.obstacle_distances = np.full((5, 2), math.nan)
        self.ik_success = True
        self.ik_failures = 0
        self.out_of_workspace = False
        self.force_bias = np.zeros(3)
        self.exercise_start = 0.0
        self.push_applied = False
        self.p_target = np.zeros(3)

    def loadModelAndPublishers(self) -> None:
        """Model, components and publishers: everything the exercise needs, imported and built before the first command."""
        super().loadModelAndPublishers()
        self.ikin = robotKinematics(self.robot, self.ee_frame)
        if self.exercise == "2.5" or (self.exercise in ADMITTANCE_EXERCISES and self.params["control_type"] == "torque"):
            # filterpy and scipy.stats: about 1 s to import on a warm machine, more on a cold one.
            from base_controllers.components.payload_estimator import estimateContactForce

            self._estimate_contact_force = estimateContactForce
        if self.exercise in ADMITTANCE_EXERCISES:
            from base_controllers.components.admittance_controller import AdmittanceControl

            admittance_conf = {"dt": self.dt, "max_displacement": self.lab["max_displacement"]}
            self.admit = AdmittanceControl(self.ikin, self.lab["Kx"], self.lab["Dx"], admittance_conf)
            self.admit.setPosturalTask(self.q0)
        if self.exercise == "2.5":
            from base_controllers.components.payload_estimator import PayloadEstimator

            self.payload_filter = PayloadEstimator(
                dt=self.dt,
                process_noise=self.lab["payload_process_noise"],
                measurement_noise=self.lab["payload_measurement_noise"],
            )
        if self.exercise == PLANNER_EXERCISE:
            self._create_planner()
        if self.use_ros:
            from lab_exercises.L8_ros_io import LabPublishers

            self.publishers = LabPublishers(self)

    def _create_planner(self) -> None:
        from base_controllers.components.obstacle_avoidance.obstacle_avoidance import ObstacleAvoidance

        lab = self.lab
        self.planner = ObstacleAvoidance(
            robot=self.robot,
            k_a=lab["k_a"],
            d=lab["d_attr"],
            k_r=lab["k_r"],
            d0=lab["d_0"],
            damping=lab["planner_damping"],
            base_offset=self.base_offset,
        )
        self.planner.setCubeParameters(CUBE_SIDE, CUBE_CENTER)
        self.planner.setCylinderParameters(CYLINDER_RADIUS, CYLINDER_HEIGHT, CYLINDER_CENTER)

    # ------------------------------------------------------------------ helpers
    def world(self, p_base: np.ndarray) -> np.ndarray:
        """World point of a base-frame point, m."""
        return self.base_offset + p_base

    def fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Base-frame position and orientation of the tool at ``q`` (own data, leaves the state alone)."""
        placement = self.robot.framePlacement(q, self.ee_frame_id, update_kinematics=True)
        return placement.translation.copy(), placement.rotation.copy()

    def _ik_position(self, p_des: np.ndarray, q_guess: np.ndarray, q_postural: np.ndarray) -> np.ndarray:
        q, success, out = self.ikin.endeffectorInverseKinematicsLineSearch(
            p_des, self.ee_frame, q_guess, verbose=False, use_error_as_termination_criteria=False,
            postural_task=True, q_postural=q_postural,
        )
        self._note_ik(success, out)
        return q

    def _ik_frame(self, p_des: np.ndarray, R_des: np.ndarray, q_guess: np.ndarray) -> np.ndarray:
        q, success, out = self.ikin.endeffectorFrameInverseKinematicsLineSearch(p_des, R_des, self.ee_frame, q_guess)
        self._note_ik(success, out)
        return q

    def _note_ik(self, success: bool, out_of_workspace: bool) -> None:
        """Track IK results: ``ik_success`` is the last call's, ``ik_failures`` counts the failed calls."""
        if not success and self.ik_failures == 0:
            self._warn(f"IK did not reach the target (out of workspace: {out_of_workspace}); "
                       "commanding the closest reachable configuration")
        self.ik_failures += 0 if success else 1
        self.ik_success = bool(success)
        self.out_of_workspace = self.out_of_workspace or bool(out_of_workspace)

    def _warn(self, message: str) -> None:
        if self.use_ros:
            import rospy

            rospy.logwarn(message)
        else:
            logger.warning(message)

    def _info(self, message: str) -> None:
        if self.use_ros:
            import rospy

            rospy.loginfo(message)
        else:
            logger.info(message)

    # ------------------------------------------------------------------ exercise set-up
    def setupExercise(self) -> None:
        """What each exercise computes once from its parameters (targets, IK, polynomials), before the first command."""
        lab = self.lab
        self.p0, self.R0 = self.fk(self.q0)
        self.p_target = self.p0.copy()
        self.q_target = self.q0.copy()
        self.R_target = self.R0.copy()
        if self.exercise == "1.3":
            self.q_target = self._ik_position(lab["ee_reference"], self.q0, self.q0)
            self.p_target = lab["ee_reference"].copy()
        elif self.exercise == "1.4":
            self.R_target = eul2Rot(lab["ee_orient_reference"])
            self.q_target = self._ik_frame(lab["ee_reference"], self.R_target, self._ik_position_first())
            self.p_target = lab["ee_reference"].copy()
        elif self.exercise == "1.5":
            self._prepare_polynomials()
        if self.exercise == PLANNER_EXERCISE:
            self._check_goal()

    def prepareExercise(self) -> None:
        """The start of the exercise, after homing to q_0: its clock, the sensor bias, the push, the planner's gains."""
        self.exercise_start = self.time
        self.phase, self.phase_start, self.phase_duration = self.exercise, self.time, self.lab["duration"]
        self.p_nominal = self.p_target.copy()
        self.p_reference = self.p_target.copy()
        if self.is_shutdown():
            return  # Ctrl-C during homing: no exercise, no service call
        if self.exercise in ADMITTANCE_EXERCISES:
            # The real robot's sensor was zeroed by the driver at start-up (zero_ftsensor); the simulator's is
            # unbiased, its reading after homing is taken as the bias instead.
            in_position = self.params["control_type"] == "position" and not self.real_robot
            self.force_bias = self._measured_force_raw() if in_position else np.zeros(3)
            self.applyForce()
        if self.exercise == PLANNER_EXERCISE:
            zeros = np.zeros(len(self.joint_names))
            self.setPdGains(zeros, zeros, zeros)

    def _ik_position_first(self) -> np.ndarray:
        """1.4's start for the 6D IK: the 3D solution of 1.3 (position, postural task towards q_0), rad.

        Started from q_0 itself, the 6D IK of the lab's pose ends with the elbow
        flipped (q_2 = -1.18 rad), and the joint motion there takes the tool
        through the table; from the 3D solution it keeps q_0's elbow-up branch.
        """
        return self._ik_position(self.lab["ee_reference"], self.q0, self.q0)

    def _prepare_polynomials(self) -> None:
        """1.5: polynomials from FK(q_0) to the Cartesian reference (position, Euler angles)."""
        from base_controllers.components.polynomial_trajectory import EulerOrientationTrajectory, PolynomialTrajectory

        lab = self.lab
        self.R_target = eul2Rot(lab["ee_orient_reference"])
        duration, kind = lab["poly_duration"], lab["poly_type"]
        self.position_poly = PolynomialTrajectory(self.p0, lab["ee_reference"], duration, kind)
        self.orientation_poly = EulerOrientationTrajectory(rot2eul(self.R0), lab["ee_orient_reference"], duration, kind)

    def _check_goal(self) -> None:
        """Exercise 3: the goal's distance to the obstacles (m); a warning when it lies in one (unreachable)."""
        goal = self.lab["des_ee_goal"]
        clearances = {name: self.planner.getDistance(name, goal)[0] for name in self.planner.obstacle_names}
        self.goal_clearance = min(clearances.values(), default=math.inf)
        inside = [name for name, distance in clearances.items() if distance <= 0.0]
        if inside:
            self._warn(f"des_ee_goal {goal.tolist()} is inside obstacle {', '.join(inside)}: tool0 cannot reach it, "
                       "the fields hold it outside (goal_error stays > 0)")

    # ------------------------------------------------------------------ references
    def computeReference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_des, qd_des, tau_ffwd) of the running exercise at ``t`` s after its start."""
        lab = self.lab
        zeros = np.zeros(len(self.joint_names))
        ex = self.exercise
        if ex in ("1.1", "2.5"):
            if ex == "2.5":
                self._update_payload(t)
            return self.q0, zeros, self.g
        if ex == "1.2":
            q, qd = self._sinusoid(t)
            return q, qd, self.g
        if ex in ("1.3", "1.4"):
            return self.q_target, zeros, self.g
        if ex == "1.5":
            p, _, _ = self.position_poly.evaluate(t)
            self.p_nominal = p
            if lab["poly_orientation"]:
                self.R_target = self.orientation_poly.evaluate(t)[0]
                q = self._ik_frame(p, self.R_target, self.q_des)
            else:
                q = self._ik_position(p, self.q_des, self.q0)
            return q, self._set_point_velocity(q), self.g
        if ex in ADMITTANCE_EXERCISES:
            q = self._admittance_reference(t)
            if self.params["control_type"] == "torque":
                # The force is estimated from the joint torques: a velocity set-point differenced from this
                # reference would enter the PD's kd term and the next estimate (a period-2 chatter).
                return q, zeros, self.g
            return q, self._set_point_velocity(q), self.g
        return self._planner_reference()

    def _set_point_velocity(self, q_des: np.ndarray) -> np.ndarray:
        """Velocity set-point of a tracked reference: the backward difference of successive IK solutions, rad/s."""
        return (q_des - self.q_des) / self.dt

    def _sinusoid(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        omega = 2.0 * math.pi * self.lab["frequency"]
        amplitude = self.lab["amplitude"]
        q = self.q0 + amplitude * math.sin(omega * t)
        qd = np.full(len(self.joint_names), amplitude * omega * math.cos(omega * t))
        return q, qd

    def _measured_force_raw(self) -> np.ndarray:
        return np.array(self.wrench[:3], dtype=float)

    def contactForce(self) -> np.ndarray:
        """The contact force the admittance uses, world frame, N.

        Position mode (real-robot style): the wrist F/T sensor minus its bias
        taken after homing. Torque mode: estimated from the joint torques,
        F = (J^T)^+ (h(q, qd) - tau) (lab 2.5's formula, with C qd when moving),
        tau without the motion torques the controller itself added (``motion_tau``).
        """
        if self.params["control_type"] == "position":
            return self._measured_force_raw() - self.force_bias
        return self._estimate_contact_force(self.robot, self.q, self.tau - self.motion_tau, self.ee_frame, qd=self.qd)

    def _admittance_reference(self, t: float) -> np.ndarray:
        q_postural = self.q0
        if self.exercise == "2.4":
            q_postural, _ = self._sinusoid(t)
            self.p_nominal, _ = self.fk(q_postural)
            self.admit.setPosturalTask(q_postural)
        self.contact_force = self.contactForce()
        q_des, self.p_reference = self.admit.computeAdmittanceReference(self.contact_force, self.p_nominal, self.q_des)
        return q_des

    def applyForce(self) -> None:
        """Push tool0 with ``push_force`` (world, N) from ``push_time`` for ``push_duration`` s (simulated).

        Called once at the start of the exercise: the simulator's service
        schedules the push at that simulated time, so the control loop never
        waits for a service during the exercise.
        """
        self.push_applied = True
        force = self.lab["push_force"]
        start = self.exercise_start + self.lab["push_time"]
        ok = self.transport.apply_body_wrench(f"{ROBOT}::tool0", force, np.zeros(3), self.lab["push_duration"],
                                              start_time=start)
        if ok:
            self._info(f"push of {force.tolist()} N on tool0 at t = {self.lab['push_time']} s for "
                       f"{self.lab['push_duration']} s")
        else:
            self._warn("no simulated push: the simulator refused it (on the real robot: push by hand)")

    def _update_payload(self, t: float) -> None:
        """2.5: the contact force from the joint torques, or on the real robot (efforts are motor currents,
        not torques) the zeroed wrist sensor's force in world axes; then the filtered payload mass."""
        if self.real_robot:
            self.contact_force = self._measured_force_raw()
        else:
            self.contact_force = self._estimate_contact_force(self.robot, self.q, self.tau - self.motion_tau,
                                                              self.ee_frame, qd=self.qd)
        if t >= self.lab["payload_settle_time"]:
            self.payload_estimate = float(self.payload_filter.update(self.contact_force))

    def _planner_reference(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        goal = self.lab["des_ee_goal"]
        self.planner.setJointState(self.q, self.qd)
        tau = self.planner.computeTorques(self.world(self.x_ee), goal)
        self.goal_error = float(np.linalg.norm(goal - self.world(self.x_ee)))
        distances = self.planner.distances()
        if distances.shape == self.obstacle_distances.shape:
            self.obstacle_distances = distances
        if distances.size:
            tick_min = float(np.min(distances))
            self.min_distance = tick_min if math.isnan(self.min_distance) else min(self.min_distance, tick_min)
        return self.q.copy(), np.zeros(len(self.joint_names)), tau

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
                self._warn(f"stopping: {exc}")
        except KeyboardInterrupt:
            self._info("interrupted: writing the results")
        wall_time = wallclock.perf_counter() - wall_start
        cpu_time = wallclock.process_time() - cpu_start
        self.endRun(error)
        summary = self.summary(wall_time, error, cpu_time)
        folder = self.writeResults(summary)
        for line in headline(summary):
            self._info(line)
        self._info(f"results: {folder}")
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
                self._warn(f"the simulator was not paused: {exc}")
        if self.use_ros and self.transport is not None:
            self.transport.shutdown()

    def results_dir(self) -> Path:
        """The results folder, absolute and normalised (no ``..``)."""
        given = self.lab["results_dir"]
        if given:
            return Path(given).expanduser().resolve()
        return (repository_root() / "results" / f"L8_{self.exercise}").resolve()

    def summary(self, wall_time: float, error: str | None, cpu_time: float | None = None) -> dict:
        """Figures of the run, SI units (see README: what summary.json holds).

        ``cpu_time``: CPU seconds of this process over ``wall_time`` (every
        thread: the loop and, over ROS, the subscriber threads; in process
        also the simulator).
        """
        sim_time = max(self.time - self.start_time, 0.0)
        data: dict[str, Any] = {
            "exercise": self.exercise,
            "control_type": self.params["control_type"],
            "transport": self.transport_kind,
            "real_robot": self.real_robot,
            "control_period": self.dt,
            "sim_time": sim_time,
            "start_time": self.start_time,
            "exercise_start": self.exercise_start,
            "wall_time": wall_time,
            "cpu_time": cpu_time,
            "real_time_factor": sim_time / wall_time if wall_time > 0 else None,
            "ticks": self.ticks,
            "missed_ticks": self.missed_ticks,
            "ik_success": self.ik_success,
            "ik_failures": self.ik_failures,
            "out_of_workspace": self.out_of_workspace,
            "error": error,
            "final_q": self.q,
            "final_joint_error": float(np.max(np.abs(self.q - self.q_des))),
        }
        data.update(self._exercise_figures())
        return data

    def _exercise_figures(self) -> dict:
        ex = self.exercise
        figures: dict[str, Any] = {}
        x_ee, R_e = self.fk(self.q)
        if ex in ("1.1", "2.5"):
            figures["final_joint_error"] = float(np.max(np.abs(self.q - self.q0)))
        if ex in CARTESIAN_EXERCISES:
            target = self.lab["ee_reference"]
            figures["final_position_error"] = float(np.linalg.norm(x_ee - target))
            figures["final_position"] = x_ee
            if ex == "1.4" or (ex == "1.5" and self.lab["poly_orientation"]):
                R_des = eul2Rot(self.lab["ee_orient_reference"])
                figures["final_orientation_error"] = float(np.linalg.norm(computeOrientationError(R_e, R_des)))
        if ex in ADMITTANCE_EXERCISES:
            figures.update(self._push_figures())
        if ex == "2.5":
            figures["payload_estimate"] = self.payload_estimate
            figures["payload_mass"] = float(self.sim_options.get("payload_mass", self.lab["payload_mass"]))
        if ex == PLANNER_EXERCISE:
            figures["goal_error"] = float(np.linalg.norm(self.lab["des_ee_goal"] - self.world(x_ee)))
            figures["min_obstacle_distance"] = self.min_distance
            figures["goal_clearance"] = self.goal_clearance
            figures["goal"] = self.lab["des_ee_goal"]
        return figures

    def _push_figures(self) -> dict:
        """Means over the last second of the push: contact force, admittance shift, tool deflection."""
        log = self.log
        if len(log) == 0:
            return {}
        t = log["time"] - self.exercise_start
        start = self.lab["push_time"] + max(self.lab["push_duration"] - 1.0, 0.0)
        end = self.lab["push_time"] + self.lab["push_duration"]
        window = (t >= start) & (t < end)
        figures: dict[str, Any] = {"push_force": self.lab["push_force"]}
        if not np.any(window):
            return figures
        figures["contact_force"] = log["contact_force"][window].mean(axis=0)
        figures["admittance_shift"] = (log["p_reference"][window] - log["p_nominal"][window]).mean(axis=0)
        figures["deflection"] = (log["x_ee"][window] - log["p_nominal"][window]).mean(axis=0)
        after = t >= end + 2.0
        if np.any(after):
            figures["return_error"] = float(np.linalg.norm(log["x_ee"][after][-1] - log["p_nominal"][after][-1]))
        return figures

    def plot_view(self) -> LabAdmittanceController:
        """This controller as the plots see it: the same, with its log thinned to ``PLOT_SAMPLES`` rows."""
        view = copy.copy(self)
        view.log = StridedLog(self.log, math.ceil(len(self.log) / PLOT_SAMPLES))
        return view

    def writeResults(self, summary: dict) -> Path:
        """summary.json, then the plots (PNG), into ``results_dir()``.

        The summary is written first, atomically, so that a failing plot or a
        second Ctrl-C never loses the figures; it is rewritten with the list
        of plots once they exist. The plots draw at most ``PLOT_SAMPLES``
        samples per signal, so that writing takes seconds whatever the run's
        length (Ctrl-C: roslaunch sends SIGTERM 15 s after SIGINT).
        """
        started = wallclock.perf_counter()
        folder = self.results_dir()
        folder.mkdir(parents=True, exist_ok=True)
        summary["plots"] = []
        write_json_atomic(folder / "summary.json", summary)
        try:
            summary["plots"] = [p.name for p in write_plots(self.plot_view(), folder)]
        except (ImportError, ValueError, RuntimeError, KeyError, OSError) as exc:
            self._warn(f"plots not written: {exc}")
        write_json_atomic(folder / "summary.json", summary)
        self._info(f"results written to {folder} in {wallclock.perf_counter() - started:.1f} s")
        return folder


def _vector(values: Any, scale: float = 1.0, digits: int = 1) -> str:
    return "(" + ", ".join(f"{round(scale * float(v), digits) + 0.0:.{digits}f}" for v in values) + ")"


def headline(summary: dict) -> list[str]:
    """The run's headline figures, for the log: pace and ticks, then the exercise's own figures (SI, mm, N)."""
    ex = summary["exercise"]
    rtf = summary.get("real_time_factor")
    pace = f" ({rtf:.2f}x real time)" if rtf else ""
    lines = [f"{ex}: {summary['sim_time']:.2f} s simulated in {summary['wall_time']:.1f} s{pace}, "
             f"{summary['ticks']} ticks, {summary['missed_ticks']} missed"]
    if summary.get("error"):
        return lines + [f"{ex}: stopped: {summary['error']}"]
    if ex in ("1.1", "1.2", "2.5"):
        lines.append(f"{ex}: final joint error {summary['final_joint_error']:.2e} rad")
    if "final_position_error" in summary:
        line = f"{ex}: tool0 {summary['final_position_error'] * 1000:.4f} mm from the reference"
        if "final_orientation_error" in summary:
            line += f", orientation error {summary['final_orientation_error']:.2e} rad"
        lines.append(line)
    if "admittance_shift" in summary:
        lines.append(f"{ex}: over the last second of the push: contact force {_vector(summary['contact_force'])} N, "
                     f"admittance shift {_vector(summary['admittance_shift'], 1000)} mm, "
                     f"deflection {_vector(summary['deflection'], 1000)} mm")
    if "return_error" in summary:
        lines.append(f"{ex}: 2 s after the push the tool is {summary['return_error'] * 1e6:.2f} um from the set-point")
    if ex == "2.5":
        lines.append(f"{ex}: payload estimate {summary['payload_estimate']:.3f} kg (attached {summary['payload_mass']} kg)")
    if ex == PLANNER_EXERCISE:
        lines.append(f"{ex}: tool0 {summary['goal_error'] * 1000:.1f} mm from the goal, never closer than "
                     f"{summary['min_obstacle_distance'] * 1000:.1f} mm to an obstacle")
    return lines


def run_lab(overrides: dict | None = None, transport: str = "in_process", sim_options: dict | None = None) -> dict:
    """Run one exercise in process (no ROS master): validated ``overrides``, the summary returned.

    ``sim_options`` go to the simulator core (e.g. ``{"payload_mass": 1.5}``);
    the world defaults to the exercise's (tavolo_obstacles for exercise 3).
    """
    overrides = dict(overrides or {})
    lab, robot = load_parameters(lambda name: overrides.get(name), set(overrides))
    options = {"world": "tavolo_obstacles" if lab["exercise"] == PLANNER_EXERCISE else "tavolo",
               "q_init": SIMULATOR_START.copy()}
    if lab["payload_mass"] > 0.0:
        options["payload_mass"] = lab["payload_mass"]
    options.update(sim_options or {})
    world = options.pop("world")
    controller = LabAdmittanceController(lab, robot, transport, options)
    controller.startSimulator(world, use_torque_control=robot["control_type"] == "torque")
    controller.loadModelAndPublishers()
    try:
        return controller.run()
    finally:
        controller.deregister_node()


def main() -> int:
    """ROS entry point: parameters from the private namespace, exit code 2 on bad configuration."""
    import rospy

    # The lab's clock is the stamp of each joint state (simulated time): the node does not
    # subscribe /clock (one message less to read on every 1 kHz tick); its log lines and
    # throttles run on the wall clock, as the simulator's do.
    rospy.init_node("L8_admittance", anonymous=False, disable_rostime=True)
    prefix = rospy.get_name() + "/"
    given = {name[len(prefix):] for name in rospy.get_param_names() if name.startswith(prefix)}
    given = {name for name in given if "/" not in name}

    def lookup(name: str) -> Any:
        return rospy.get_param("~" + name) if name in given else None

    try:
        lab, robot = load_parameters(lookup, given)
    except ConfigError as exc:
        rospy.logfatal(f"L8_admittance: refusing to start: {exc}")
        return 2
    controller = LabAdmittanceController(lab, robot, "ros")
    if rospy.get_param("~start_simulator", True):
        world = rospy.get_param("~world", "tavolo_obstacles" if lab["exercise"] == PLANNER_EXERCISE else "tavolo")
        controller.startSimulator(world, use_torque_control=robot["control_type"] == "torque")
    try:
        controller.loadModelAndPublishers()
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
    if rospy.get_param("~end_launch", False):
        from lab_exercises.L8_ros_io import end_launch

        end_launch()
    return 0


if __name__ == "__main__":
    sys.exit(main())
