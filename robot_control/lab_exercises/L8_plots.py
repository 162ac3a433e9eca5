"""The plots of a lab 8 run (Locosim's plotJoint / plotEndeff), as PNG files; each exercise adds its own."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from base_controllers.utils.math_tools import rot2eul
from base_controllers.utils.plot_utils import plotEndeff, plotJoint

if TYPE_CHECKING:
    from lab_exercises.L8_admittance import LabAdmittanceController

#: A plot to draw: called, it writes one PNG file and returns its path.
Plot = Callable[[], Path]

#: Samples of the orientation plot (its angles are computed after the run, not in the loop).
ORIENTATION_SAMPLES = 2000


def write_plots(lab: LabAdmittanceController, folder: Path, written: list[Path] | None = None) -> list[Path]:
    """Every plot of the run into ``folder``, one after the other: joints, tool, then the exercise's own.

    Each file is appended to ``written`` (when given) as soon as it is
    complete, so that a caller interrupted in the middle (SIGTERM, a second
    Ctrl-C) knows which plots exist. Returns the files written.
    """
    files = [] if written is None else written
    log = lab.log
    if len(log) < 2:
        return files
    t = log["time"] - log["time"][0]
    names = lab.joint_names
    stride = max(1, len(t) // ORIENTATION_SAMPLES)
    plots: list[Plot] = [
        lambda: plotJoint("joint positions", t, log["q"], log["q_des"], names, "rad", folder / "joint_position.png"),
        lambda: plotJoint(
            "joint velocities", t, log["qd"], log["qd_des"], names, "rad/s", folder / "joint_velocity.png"
        ),
        lambda: plotJoint("joint torques", t, log["tau"], log["tau_ffwd"], names, "N m", folder / "joint_torque.png"),
        lambda: plotEndeff(
            "end-effector position (base frame)",
            t,
            {"desired": log["p_nominal"], "actual": log["x_ee"]},
            "m",
            folder / "ee_position.png",
        ),
        lambda: plotEndeff(
            "end-effector orientation (roll, pitch, yaw)",
            t[::stride],
            {"actual": _tool_rpy(lab, log["q"][::stride])},
            "rad",
            folder / "ee_orientation.png",
            labels=("roll", "pitch", "yaw"),
        ),
    ]
    plots.extend(lab.family.plots(lab, t, folder))
    for plot in plots:
        files.append(plot())
    return files


def _tool_rpy(lab: LabAdmittanceController, q: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw of tool0 (base frame, rad) for each logged q: computed here, not in the 1 kHz loop."""
    return np.array([rot2eul(lab.fk(qi)[1]) for qi in q])
