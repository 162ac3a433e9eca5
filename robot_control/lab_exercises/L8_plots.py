"""The plots of a lab 8 run (Locosim's plotJoint / plotEndeff / plotAdmittanceTracking), as PNG files."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from base_controllers.utils.math_tools import rot2eul
from base_controllers.utils.plot_utils import plotAdmittanceTracking, plotEndeff, plotJoint, plotSignals

if TYPE_CHECKING:
    from lab_exercises.L8_admittance import LabAdmittanceController


#: Samples of the orientation plot (its angles are computed after the run, not in the loop).
ORIENTATION_SAMPLES = 2000


def write_plots(lab: LabAdmittanceController, folder: Path) -> list[Path]:
    """Every plot of the run's exercise into ``folder``; the files written."""
    log = lab.log
    if len(log) < 2:
        return []
    t = log["time"] - log["time"][0]
    names = lab.joint_names
    stride = max(1, len(t) // ORIENTATION_SAMPLES)
    files = [
        plotJoint("joint positions", t, log["q"], log["q_des"], names, "rad", folder / "joint_position.png"),
        plotJoint("joint velocities", t, log["qd"], log["qd_des"], names, "rad/s", folder / "joint_velocity.png"),
        plotJoint("joint torques", t, log["tau"], log["tau_ffwd"], names, "N m", folder / "joint_torque.png"),
        plotEndeff("end-effector position (base frame)", t,
                   {"desired": log["p_nominal"], "actual": log["x_ee"]}, "m", folder / "ee_position.png"),
        plotEndeff("end-effector orientation (roll, pitch, yaw)", t[::stride], {"actual": _tool_rpy(lab, log["q"][::stride])},
                   "rad", folder / "ee_orientation.png", labels=("roll", "pitch", "yaw")),
    ]
    exercise = lab.exercise
    if exercise in ("2.3", "2.4"):
        files.append(plotAdmittanceTracking(t, log["p_nominal"], log["p_reference"], log["x_ee"],
                                            log["contact_force"], folder / "admittance_tracking.png"))
    if exercise == "2.5":
        true_mass = float(lab.sim_options.get("payload_mass", lab.lab["payload_mass"]))
        files.append(plotSignals("payload estimate (Kalman filter)", t, {"estimate": log["payload_estimate"]},
                                 "mass [kg]", folder / "payload_estimate.png", {"attached mass": true_mass}))
    if exercise == "3":
        files.extend(_planner_plots(lab, t, folder))
    return files


def _tool_rpy(lab: LabAdmittanceController, q: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw of tool0 (base frame, rad) for each logged q: computed here, not in the 1 kHz loop."""
    return np.array([rot2eul(lab.fk(qi)[1]) for qi in q])


def _planner_plots(lab: LabAdmittanceController, t: np.ndarray, folder: Path) -> list[Path]:
    from lab_exercises.L8_planner_plots import plot_distances, plot_tool_path

    log = lab.log
    files = [plotSignals("distance of tool0 to the goal", t, {"goal error": log["goal_error"]}, "distance [m]",
                         folder / "goal_error.png")]
    files.append(plot_tool_path(lab.world(log["x_ee"]), lab.lab["des_ee_goal"], lab.planner, folder / "tool_path_3d.png"))
    files.append(plot_distances(t, lab, folder / "obstacle_distances.png"))
    return files
