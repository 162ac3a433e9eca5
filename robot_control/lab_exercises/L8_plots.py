"""The plots of a lab 8 run (Locosim's plotJoint / plotEndeff), as PNG files; each exercise adds its own."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from base_controllers.utils.math_tools import rot2eul
from base_controllers.utils.plot_utils import plotEndeff, plotJoint

if TYPE_CHECKING:
    from lab_exercises.L8_admittance import LabAdmittanceController


#: Samples of the orientation plot (its angles are computed after the run, not in the loop).
ORIENTATION_SAMPLES = 2000


def write_plots(lab: LabAdmittanceController, folder: Path) -> list[Path]:
    """Every plot of the run into ``folder``: joints, tool, then the exercise's own; the files written."""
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
    files.extend(lab.family.plots(lab, t, folder))
    return files


def _tool_rpy(lab: LabAdmittanceController, q: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw of tool0 (base frame, rad) for each logged q: computed here, not in the 1 kHz loop."""
    return np.array([rot2eul(lab.fk(qi)[1]) for qi in q])
