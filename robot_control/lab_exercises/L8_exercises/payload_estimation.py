"""Exercise 2.5: payload estimation at q_0 (the contact force from the joint torques, a Kalman filter of the mass)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lab_exercises.L8_exercises.joint_references import JointHoming

if TYPE_CHECKING:
    from lab_exercises.L8_admittance import LabAdmittanceController
    from lab_exercises.L8_plots import Plot


class PayloadEstimation(JointHoming):
    """2.5: hold q_0 (as 1.1) and estimate the mass the simulator attached at the tool (``payload_mass``, kg)."""

    title = "payload estimation"

    def load(self) -> None:
        # filterpy and scipy.stats: about 1 s to import on a warm machine, more on a cold one.
        from base_controllers.components.payload_estimator import PayloadEstimator, estimateContactForce

        c = self.controller
        self._estimate_contact_force = estimateContactForce
        self.payload_filter = PayloadEstimator(
            dt=c.dt,
            process_noise=c.lab["payload_process_noise"],
            measurement_noise=c.lab["payload_measurement_noise"],
        )

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        self._update_payload(t)
        return super().reference(t)

    def _update_payload(self, t: float) -> None:
        """The contact force from the joint torques, or on the real robot (efforts are motor currents,
        not torques) the zeroed wrist sensor's force in world axes; then the filtered payload mass."""
        c = self.controller
        if c.real_robot:
            c.contact_force = c.measured_force()
        else:
            c.contact_force = self._estimate_contact_force(c.robot, c.q, c.tau - c.motion_tau, c.ee_frame, qd=c.qd)
        if t >= c.lab["payload_settle_time"]:
            c.payload_estimate = float(self.payload_filter.update(c.contact_force))

    def attached_mass(self) -> float:
        """The mass the simulator attached at the tool, kg (the truth the estimate is compared with)."""
        c = self.controller
        return float(c.sim_options.get("payload_mass", c.lab["payload_mass"]))

    def figures(self) -> dict:
        figures = super().figures()
        figures["payload_estimate"] = self.controller.payload_estimate
        figures["payload_mass"] = self.attached_mass()
        return figures

    @classmethod
    def headline(cls, summary: dict) -> list[str]:
        ex = summary["exercise"]
        return [
            *super().headline(summary),
            f"{ex}: payload estimate {summary['payload_estimate']:.3f} kg (attached {summary['payload_mass']} kg)",
        ]

    def plots(self, view: LabAdmittanceController, t: np.ndarray, folder: Path) -> list[Plot]:
        from base_controllers.utils.plot_utils import plotSignals

        return [
            lambda: plotSignals(
                "payload estimate (Kalman filter)",
                t,
                {"estimate": view.log["payload_estimate"]},
                "mass [kg]",
                folder / "payload_estimate.png",
                {"attached mass": self.attached_mass()},
            )
        ]
