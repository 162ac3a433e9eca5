"""Exercises 1.3-1.5: Cartesian references of tool0 through the IK (position, pose, polynomial trajectory).

``ee_reference`` is in the base frame (``base_link``), m; ``ee_orient_reference``
is roll-pitch-yaw (``eul2Rot``), rad.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from base_controllers.utils.math_tools import computeOrientationError, eul2Rot, rot2eul
from lab_exercises.L8_exercises.exercise import Exercise

if TYPE_CHECKING:
    from lab_exercises.L8_admittance import LabAdmittanceController


class CartesianPosition(Exercise):
    """1.3: the 3D IK of ``ee_reference`` (postural task towards q_0), solved once, then held."""

    title = "Cartesian position"

    def __init__(self, controller: LabAdmittanceController) -> None:
        super().__init__(controller)
        self.q_target = controller.q0.copy()

    def setup(self) -> None:
        c = self.controller
        self.q_target = c.ik_position(c.lab["ee_reference"], c.q0, c.q0)
        c.p_target = c.lab["ee_reference"].copy()

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.controller
        return self.q_target, np.zeros(len(c.joint_names)), c.g

    def figures(self) -> dict:
        c = self.controller
        x_ee, R_e = c.fk(c.q)
        figures = {"final_position_error": float(np.linalg.norm(x_ee - c.lab["ee_reference"])), "final_position": x_ee}
        if self.has_orientation():
            R_des = eul2Rot(c.lab["ee_orient_reference"])
            figures["final_orientation_error"] = float(np.linalg.norm(computeOrientationError(R_e, R_des)))
        return figures

    def has_orientation(self) -> bool:
        """Whether the run's figures include the orientation error to ``ee_orient_reference``."""
        return False

    @classmethod
    def headline(cls, summary: dict) -> list[str]:
        if "final_position_error" not in summary:
            return []
        line = f"{summary['exercise']}: tool0 {summary['final_position_error'] * 1000:.4f} mm from the reference"
        if "final_orientation_error" in summary:
            line += f", orientation error {summary['final_orientation_error']:.2e} rad"
        return [line]


class CartesianPose(CartesianPosition):
    """1.4: the 6D IK of (``ee_reference``, ``ee_orient_reference``), solved once, then held."""

    title = "Cartesian position and orientation"

    def has_orientation(self) -> bool:
        return True

    def setup(self) -> None:
        c = self.controller
        c.R_target = eul2Rot(c.lab["ee_orient_reference"])
        self.q_target = c.ik_frame(c.lab["ee_reference"], c.R_target, self._position_first())
        c.p_target = c.lab["ee_reference"].copy()

    def _position_first(self) -> np.ndarray:
        """The start for the 6D IK: the 3D solution of 1.3 (position, postural task towards q_0), rad.

        Started from q_0 itself, the 6D IK of the lab's pose ends with the elbow
        flipped (q_2 = -1.18 rad), and the joint motion there takes the tool
        through the table; from the 3D solution it keeps q_0's elbow-up branch.
        """
        c = self.controller
        return c.ik_position(c.lab["ee_reference"], c.q0, c.q0)


class CartesianPolynomial(CartesianPosition):
    """1.5: a cubic or quintic polynomial from FK(q_0) to ``ee_reference`` over ``poly_duration`` s, IK every tick.

    With ``poly_orientation`` the Euler angles are interpolated too, to
    ``ee_orient_reference``, and the 6D IK follows the pose.
    """

    title = "polynomial trajectory"

    def has_orientation(self) -> bool:
        return bool(self.controller.lab["poly_orientation"])

    def setup(self) -> None:
        from base_controllers.components.polynomial_trajectory import EulerOrientationTrajectory, PolynomialTrajectory

        c = self.controller
        lab = c.lab
        c.R_target = eul2Rot(lab["ee_orient_reference"])
        duration, kind = lab["poly_duration"], lab["poly_type"]
        self.position_poly = PolynomialTrajectory(c.p0, lab["ee_reference"], duration, kind)
        self.orientation_poly = EulerOrientationTrajectory(rot2eul(c.R0), lab["ee_orient_reference"], duration, kind)

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.controller
        p, _, _ = self.position_poly.evaluate(t)
        c.p_nominal = p
        if c.lab["poly_orientation"]:
            c.R_target = self.orientation_poly.evaluate(t)[0]
            q = c.ik_frame(p, c.R_target, c.q_des)
        else:
            q = c.ik_position(p, c.q_des, c.q0)
        return q, c.set_point_velocity(q), c.g
