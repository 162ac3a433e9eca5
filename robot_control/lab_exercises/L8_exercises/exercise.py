"""What every exercise of lab 8 provides to the lab node (``LabAdmittanceController``).

The lab node runs one loop for every exercise (homing to q_0, then one
reference per tick); an :class:`Exercise` subclass says what is particular to
its exercise, at each stage of a run (one file per family of exercises, e.g.
``admittance.py`` for 2.3 and 2.4, the second a subclass of the first):

1. ``check_config`` (class method, at start-up, before any node moves):
   refuse values the exercise cannot run with (``ConfigError``);
2. ``load`` (``loadModelAndPublishers``): build the components it needs
   (imported here, never in the 1 kHz loop);
3. ``setup`` (``setupExercise``, before homing): targets, IK, polynomials;
4. ``prepare`` (``prepareExercise``, after homing): sensor bias, push, gains;
5. ``reference(t)`` (``computeReference``, every tick): ``(q_des, qd_des, tau_ffwd)``;
6. ``figures`` / ``headline`` / ``plots``: its own figures of ``summary.json``,
   log lines and PNG files (the common ones are written for every exercise);
7. ``reference_position`` / ``markers``: what the ROS topics show.

The controller's state (``q``, ``x_ee``, ``p_nominal``, ...) keeps Locosim's
names and frames: Cartesian positions of sections 1-2 in the base frame
(``base_link``), the goal and obstacles of section 3 in the world frame.
The registry (``L8_exercises/registry.py``) maps each exercise id to its class.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from base_controllers.utils.parameters import ConfigError

if TYPE_CHECKING:
    from lab_exercises.L8_admittance import LabAdmittanceController
    from lab_exercises.L8_plots import Plot


class Exercise:
    """One exercise; ``controller.exercise`` is the id being run (e.g. ``"1.3"``).

    Class attributes:
        title: what the exercise does, for messages.
        default_world: the simulator's world for these exercises unless the ``world`` parameter says otherwise.
        control_types: the control types the exercise can run with.
        real_robot_refusal: why the exercise cannot run with ``real_robot`` true ('' = it can).
    """

    title: str = ""
    default_world: str = "tavolo"
    control_types: tuple[str, ...] = ("position", "torque")
    real_robot_refusal: str = ""

    def __init__(self, controller: LabAdmittanceController) -> None:
        self.controller = controller

    # ------------------------------------------------------------------ start-up
    @classmethod
    def check_config(cls, exercise: str, lab: dict, robot: dict) -> None:
        """Refuse values this exercise cannot run with. Raises ConfigError naming the parameter."""
        if robot["real_robot"] and cls.real_robot_refusal:
            raise ConfigError(
                f"parameter 'exercise': exercise {exercise} ({cls.title}) is refused with real_robot "
                f"true: {cls.real_robot_refusal}"
            )
        if robot["control_type"] not in cls.control_types:
            raise ConfigError(
                f"parameter 'control_type': exercise {exercise} ({cls.title}) needs control_type "
                f"{' or '.join(cls.control_types)}"
            )

    def load(self) -> None:
        """Build the components the exercise needs (``loadModelAndPublishers``, after the robot model)."""

    def setup(self) -> None:
        """Compute once what the references need (after ``controller.p0, R0 = FK(q_0)``), before homing."""

    def prepare(self) -> None:
        """The start of the exercise, after homing (the exercise's clock is ``controller.exercise_start``)."""

    # ------------------------------------------------------------------ the loop
    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_des rad, qd_des rad/s, tau_ffwd N m)`` at ``t`` s after the exercise's start."""
        raise NotImplementedError

    # ------------------------------------------------------------------ results
    def figures(self) -> dict[str, Any]:
        """The exercise's own figures of ``summary.json`` (SI units), after the run."""
        return {}

    @classmethod
    def headline(cls, summary: dict) -> list[str]:
        """The exercise's own log lines of a finished run, from its summary alone (mm, N, kg)."""
        return []

    def plots(self, view: LabAdmittanceController, t: np.ndarray, folder: Path) -> list[Plot]:
        """The exercise's own plots of ``view.log`` (thinned) against ``t`` (s) into ``folder``.

        Each is drawn when called (``L8_plots.write_plots`` draws them one
        after the other, so that an interrupted run knows which exist).
        """
        return []

    # ------------------------------------------------------------------ ROS topics
    def reference_position(self) -> np.ndarray:
        """The tool reference ``/ur5/ee_pose_des`` shows, base frame, m."""
        return self.controller.p_nominal

    def markers(self) -> list:
        """The exercise's own rviz markers (visualization_msgs), world frame, published at 10 Hz."""
        return []
