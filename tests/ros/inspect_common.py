"""Shared by the inspect_* rostest nodes: running plot_topics and checking the data it wrote."""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from topic_plot.core import read_csv

FORCE = "/ur5/contact_force/wrench/force"
FORCE_SPEC = f"{FORCE}/x:y:z"
FORCE_COLUMNS = [f"{FORCE}/x", f"{FORCE}/y", f"{FORCE}/z"]
JOINT_COLUMN = "/ur5/joint_states/position[0]"
#: Lab topics a recorded bag must hold (payload estimate: exercise 2.5 only).
LAB_TOPICS = (
    "/command",
    "/ur5/joint_states",
    "/ur5/wrench",
    "/ur5/ee_pose",
    "/ur5/ee_pose_des",
    "/ur5/contact_force",
    "/vis",
)
#: Relative tolerance on the contact force during the push, and the margin around the push edges, s.
FORCE_TOLERANCE = 0.05
EDGE = 0.05
DT = 0.001


def workdir(given: str, name: str) -> Path:
    """A fresh folder for a test's files: under ``given`` when set, else a new temporary one."""
    base = Path(given) if given else Path(tempfile.mkdtemp(prefix="l8_inspect_"))
    folder = base / name
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def plot_topics(*arguments: str, env: dict | None = None, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run ``rosrun robot_control plot_topics ARGUMENTS`` and return its result (output as text)."""
    return subprocess.run(
        ["rosrun", "robot_control", "plot_topics", *arguments],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env or dict(os.environ),
        check=False,
    )


def start_plot_topics(*arguments: str, env: dict | None = None) -> subprocess.Popen:
    """Start plot_topics in the background (stop it with SIGINT, like Ctrl-C)."""
    return subprocess.Popen(
        ["rosrun", "robot_control", "plot_topics", *arguments],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env or dict(os.environ),
    )


def column(header: list[str], data: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Times and values of the rows that hold column ``name``."""
    index = header.index(name)
    rows = data[~np.isnan(data[:, index])]
    return rows[:, 0], rows[:, index]


def check_push_csv(
    test, path: Path, push_force: np.ndarray, push_start: float, push_duration: float, lossless: bool = True
) -> dict:
    """Check a CSV of FORCE_SPEC and JOINT_COLUMN recorded over a push; returns measured figures.

    During the push (edges excluded) the force is push_force within FORCE_TOLERANCE of
    its norm; before it, zero within the same bound; times increase; with ``lossless``,
    the joint states come every DT without a gap.
    """
    header, data = read_csv(path)
    test.assertEqual(header, ["time", *FORCE_COLUMNS, JOINT_COLUMN])
    test.assertTrue(np.all(np.diff(data[:, 0]) >= 0.0), "CSV rows are not in time order")
    t_force = column(header, data, FORCE_COLUMNS[0])[0]
    force = np.column_stack([column(header, data, name)[1] for name in FORCE_COLUMNS])
    t_joint, q0 = column(header, data, JOINT_COLUMN)
    test.assertTrue(np.all(np.diff(t_force) > 0.0), "contact force times do not increase")
    test.assertTrue(np.all(np.diff(t_joint) > 0.0), "joint state times do not increase")
    steps = np.round(np.diff(t_joint) / DT).astype(int)
    if lossless:
        test.assertLessEqual(int(steps.max()), 1, f"joint states missing: a gap of {steps.max()} steps")
    bound = FORCE_TOLERANCE * float(np.linalg.norm(push_force))
    during = (t_force > push_start + EDGE) & (t_force < push_start + push_duration - EDGE)
    before = t_force < push_start - EDGE
    test.assertGreater(int(during.sum()), 10, f"too few force samples during the push ({t_force[[0, -1]]} s)")
    test.assertGreater(int(before.sum()), 10, "too few force samples before the push")
    error_during = float(np.abs(force[during] - push_force).max())
    error_before = float(np.abs(force[before]).max())
    test.assertLess(error_during, bound, f"force during the push off by {error_during:.3f} N (bound {bound:.2f} N)")
    test.assertLess(error_before, bound, f"force before the push: {error_before:.3f} N")
    return {
        "force_samples": int(len(t_force)),
        "joint_samples": int(len(t_joint)),
        "joint_gaps": int(np.sum(steps > 1)),
        "error_during": error_during,
        "mean_during": force[during].mean(axis=0).tolist(),
        "q0_last": float(q0[-1]),
        "t_first": float(data[0, 0]),
        "t_last": float(data[-1, 0]),
    }
