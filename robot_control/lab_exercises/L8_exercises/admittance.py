"""Exercises 2.3 and 2.4: admittance control of tool0 under a push (fixed posture; a moving posture).

The admittance shifts the tool's set-point by dp with Kx dp + Dx dp_dot =
F (N/m, N s/m, base frame = world axes), and the IK follows p_nominal + dp.
The push (``push_force``, world frame, N) is scheduled in simulated time
once, at the start of the exercise.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lab_exercises.L8_exercises.exercise import Exercise
from lab_exercises.L8_exercises.joint_references import sinusoid

if TYPE_CHECKING:
    from lab_exercises.L8_admittance import LabAdmittanceController
    from lab_exercises.L8_plots import Plot


class AdmittancePush(Exercise):
    """2.3: the nominal set-point is FK(q_0), the postural task q_0."""

    title = "admittance control"

    def __init__(self, controller: LabAdmittanceController) -> None:
        super().__init__(controller)
        self.force_bias = np.zeros(3)
        self.push_applied = False

    def load(self) -> None:
        from base_controllers.components.admittance_controller import AdmittanceControl

        c = self.controller
        if c.params["control_type"] == "torque":
            # filterpy and scipy.stats: about 1 s to import on a warm machine, more on a cold one.
            from base_controllers.components.payload_estimator import estimateContactForce

            self._estimate_contact_force = estimateContactForce
        admittance_conf = {"dt": c.dt, "max_displacement": c.lab["max_displacement"]}
        self.admit = AdmittanceControl(c.ikin, c.lab["Kx"], c.lab["Dx"], admittance_conf)
        self.admit.setPosturalTask(c.q0)

    def prepare(self) -> None:
        c = self.controller
        # The real robot's sensor was zeroed by the driver at start-up (zero_ftsensor); the simulator's is
        # unbiased, its reading after homing is taken as the bias instead.
        in_position = c.params["control_type"] == "position" and not c.real_robot
        self.force_bias = c.measured_force() if in_position else np.zeros(3)
        self.applyForce()

    def applyForce(self) -> None:
        """Push tool0 with ``push_force`` (world, N) from ``push_time`` for ``push_duration`` s (simulated).

        Called once at the start of the exercise: the simulator's service
        schedules the push at that simulated time, so the control loop never
        waits for a service during the exercise.
        """
        c = self.controller
        self.push_applied = True
        force = c.lab["push_force"]
        start = c.exercise_start + c.lab["push_time"]
        ok = c._robot_transport().apply_body_wrench(
            f"{c.robot_name}::tool0", force, np.zeros(3), c.lab["push_duration"], start_time=start
        )
        if ok:
            c.info(f"push of {force.tolist()} N on tool0 at t = {c.lab['push_time']} s for {c.lab['push_duration']} s")
        else:
            c.warn("no simulated push: the simulator refused it (on the real robot: push by hand)")

    # ------------------------------------------------------------------ the loop
    def contactForce(self) -> np.ndarray:
        """The contact force the admittance uses, world frame, N.

        Position mode (real-robot style): the wrist F/T sensor minus its bias
        taken after homing. Torque mode: estimated from the joint torques,
        F = (J^T)^+ (h(q, qd) - tau) (lab 2.5's formula, with C qd when moving),
        tau without the motion torques the controller itself added (``motion_tau``).
        """
        c = self.controller
        if c.params["control_type"] == "position":
            return c.measured_force() - self.force_bias
        return self._estimate_contact_force(c.robot, c.q, c.tau - c.motion_tau, c.ee_frame, qd=c.qd)

    def move_posture(self, t: float) -> None:
        """The nominal set-point and postural task at ``t`` s (2.3: fixed, FK(q_0) and q_0)."""

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.controller
        self.move_posture(t)
        c.contact_force = self.contactForce()
        q, c.p_reference = self.admit.computeAdmittanceReference(c.contact_force, c.p_nominal, c.q_des)
        if c.params["control_type"] == "torque":
            # The force is estimated from the joint torques: a velocity set-point differenced from this
            # reference would enter the PD's kd term and the next estimate (a period-2 chatter).
            return q, np.zeros(len(c.joint_names)), c.g
        return q, c.set_point_velocity(q), c.g

    # ------------------------------------------------------------------ results
    def figures(self) -> dict[str, Any]:
        """Means over the last second of the push: contact force, admittance shift, tool deflection."""
        c = self.controller
        log = c.log
        if len(log) == 0:
            return {}
        t = log["time"] - c.exercise_start
        start = c.lab["push_time"] + max(c.lab["push_duration"] - 1.0, 0.0)
        end = c.lab["push_time"] + c.lab["push_duration"]
        window = (t >= start) & (t < end)
        figures: dict[str, Any] = {"push_force": c.lab["push_force"]}
        if not np.any(window):
            return figures
        figures["contact_force"] = log["contact_force"][window].mean(axis=0)
        figures["admittance_shift"] = (log["p_reference"][window] - log["p_nominal"][window]).mean(axis=0)
        figures["deflection"] = (log["x_ee"][window] - log["p_nominal"][window]).mean(axis=0)
        after = t >= end + 2.0
        if np.any(after):
            figures["return_error"] = float(np.linalg.norm(log["x_ee"][after][-1] - log["p_nominal"][after][-1]))
        return figures

    @classmethod
    def headline(cls, summary: dict) -> list[str]:
        ex = summary["exercise"]
        lines = []
        if "admittance_shift" in summary:
            lines.append(
                f"{ex}: over the last second of the push: contact force {_vector(summary['contact_force'])} N, "
                f"admittance shift {_vector(summary['admittance_shift'], 1000)} mm, "
                f"deflection {_vector(summary['deflection'], 1000)} mm"
            )
        if "return_error" in summary:
            lines.append(
                f"{ex}: 2 s after the push the tool is {summary['return_error'] * 1e6:.2f} um from the set-point"
            )
        return lines

    def plots(self, view: LabAdmittanceController, t: np.ndarray, folder: Path) -> list[Plot]:
        from base_controllers.utils.plot_utils import plotAdmittanceTracking

        log = view.log
        return [
            lambda: plotAdmittanceTracking(
                t,
                log["p_nominal"],
                log["p_reference"],
                log["x_ee"],
                log["contact_force"],
                folder / "admittance_tracking.png",
            )
        ]

    def reference_position(self) -> np.ndarray:
        """The shifted set-point p_nominal + dp, base frame, m."""
        return self.controller.p_reference


class AdmittanceMovingPosture(AdmittancePush):
    """2.4: the postural task follows 1.2's sinusoid, the nominal set-point its forward kinematics."""

    title = "admittance with a moving posture"

    def move_posture(self, t: float) -> None:
        c = self.controller
        q_postural, _ = sinusoid(c.q0, c.lab["amplitude"], c.lab["frequency"], t)
        c.p_nominal, _ = c.fk(q_postural)
        self.admit.setPosturalTask(q_postural)


def _vector(values: Any, scale: float = 1.0, digits: int = 1) -> str:
    return "(" + ", ".join(f"{round(scale * float(v), digits) + 0.0:.{digits}f}" for v in values) + ")"
