"""The plots of a lab 8 run (Locosim's plotJoint / plotEndeff / plotAdmittanceTracking), as PNG files."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from base_controllers.utils.math_tools import rot2eul
from base_controllers.utils.plot_utils import plotAdmittanceTracking, plotEndeff, plotJoint, plotSignals

if TYPE_CHECKING:
    from lab_exercises.L8_admittance import LabAdmittanceController


#: Samples of the orientation plot (its angles are computed after the run, not in the loop).
ORIENTATION_SAMPLES = 2000


def write_plots(lab: LabAdmittanceController, folder: Path, written: list[Path] | None = None) -> list[Path]:
    """Every plot of the run's exercise into ``folder``, one after the other; the files written.

    Each file is appended to ``written`` (when given) as soon as it is
    complete, so that a caller interrupted in the middle (SIGTERM, a second
    Ctrl-C) knows which plots exist.
    """
    files = [] if written is None else written
    log = lab.log
    if len(log) < 2:
        return files
    t = log["time"] - log["time"][0]
    names = lab.joint_names
    stride = max(1, len(t) // ORIENTATION_SAMPLES)
    plots: list[Callable[[], Path]] = [
        lambda: plotJoint("joint positions", t, log["q"], log["q_des"], names, "rad", folder / "joint_position.png"),
        lambda: plotJoint("joint velocities", t, log["qd"], log["qd_des"], names, "rad/s",
                          folder / "joint_velocity.png"),
        lambda: plotJoint("joint torques", t, log["tau"], log["tau_ffwd"], names, "N m", folder / "joint_torque.png"),
        lambda: plotEndeff("end-effector position (base frame)", t,
                           {"desired": log["p_nominal"], "actual": log["x_ee"]}, "m", folder / "ee_position.png"),
        lambda: plotEndeff("end-effector orientation (roll, pitch, yaw)", t[::stride],
                           {"actual": _tool_rpy(lab, log["q"][::stride])}, "rad", folder / "ee_orientation.png",
                           labels=("roll", "pitch", "yaw")),
    ]
    exercise = lab.exercise
    if exercise in ("2.3", "2.4"):
        plots.append(lambda: plotAdmittanceTracking(t, log["p_nominal"], log["p_reference"], log["x_ee"],
                                                    log["contact_force"], folder / "admittance_tracking.png"))
    if exercise == "2.5":
        true_mass = float(lab.sim_options.get("payload_mass", lab.lab["payload_mass"]))
        plots.append(lambda: plotSignals("payload estimate (Kalman filter)", t, {"estimate": log["payload_estimate"]},
                                         "mass [kg]", folder / "payload_estimate.png", {"attached mass": true_mass}))
    if exercise == "3":
        plots.extend(_planner_plots(lab, t, folder))
    for plot in plots:
        files.append(plot())
    return files


def _tool_rpy(lab: LabAdmittanceController, q: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw of tool0 (base frame, rad) for each logged q: computed here, not in the 1 kHz loop."""
    return np.array([rot2eul(lab.fk(qi)[1]) for qi in q])


def _planner_plots(lab: LabAdmittanceController, t: np.ndarray, folder: Path) -> list[Callable[[], Path]]:
    """The plots of exercise 3, each to be drawn when called."""
    from lab_exercises.L8_planner_plots import plot_distances, plot_tool_path

    log = lab.log
    return [
        lambda: plotSignals("distance of tool0 to the goal", t, {"goal error": log["goal_error"]}, "distance [m]",
                            folder / "goal_error.png"),
        lambda: plot_tool_path(lab.world(log["x_ee"]), lab.lab["des_ee_goal"], lab.planner,
                               folder / "tool_path_3d.png"),
        lambda: plot_distances(t, lab, folder / "obstacle_distances.png"),
    ]
