"""The results of a lab 8 run: ``summary.json`` (SI units), the headline log lines and the plots.

Written at the end of every run (duration reached, Ctrl-C, or a transport
error) into ``results_dir`` (default ``results/L8_<exercise>/``): the summary
first, atomically, then the plots, then the summary again with the list of
plots. The common figures are computed here; each exercise's own come from
its class (``L8_exercises``).
"""

from __future__ import annotations

import copy
import math
import time as wallclock
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from base_controllers.utils.results import write_json_atomic
from base_controllers.utils.robot_model import repository_root
from lab_exercises.L8_exercises.registry import exercise_class
from lab_exercises.L8_plots import write_plots

if TYPE_CHECKING:
    from lab_exercises.L8_admittance import LabAdmittanceController

#: Most samples per signal the plots draw. Plotting costs time in proportion to the samples,
#: and after Ctrl-C roslaunch allows 15 s before SIGTERM: a 12-minute run took 15.4 s in full.
#: 20 s at 1 kHz are drawn in full; longer runs every k-th sample.
PLOT_SAMPLES = 20000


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


def results_dir(lab: LabAdmittanceController) -> Path:
    """The results folder, absolute and normalised (no ``..``)."""
    given = lab.lab["results_dir"]
    if given:
        return Path(given).expanduser().resolve()
    return (repository_root() / "results" / f"L8_{lab.exercise}").resolve()


def run_summary(
    lab: LabAdmittanceController, wall_time: float, error: str | None, cpu_time: float | None = None
) -> dict:
    """Figures of the run, SI units (see README: what summary.json holds).

    ``cpu_time``: CPU seconds of this process over ``wall_time`` (every
    thread: the loop and, over ROS, the subscriber threads; in process
    also the simulator).
    """
    sim_time = max(lab.time - lab.start_time, 0.0)
    data: dict[str, Any] = {
        "exercise": lab.exercise,
        "control_type": lab.params["control_type"],
        "transport": lab.transport_kind,
        "real_robot": lab.real_robot,
        "control_period": lab.dt,
        "sim_time": sim_time,
        "start_time": lab.start_time,
        "exercise_start": lab.exercise_start,
        "wall_time": wall_time,
        "cpu_time": cpu_time,
        "real_time_factor": sim_time / wall_time if wall_time > 0 else None,
        "ticks": lab.ticks,
        "missed_ticks": lab.missed_ticks,
        "ik_success": lab.ik_success,
        "ik_failures": lab.ik_failures,
        "out_of_workspace": lab.out_of_workspace,
        "error": error,
        "final_q": lab.q,
        "final_joint_error": float(np.max(np.abs(lab.q - lab.q_des))),
    }
    data.update(lab.family.figures())
    return data


def headline(summary: dict) -> list[str]:
    """The run's headline figures, for the log: pace and ticks, then the exercise's own figures (SI, mm, N)."""
    ex = summary["exercise"]
    rtf = summary.get("real_time_factor")
    pace = f" ({rtf:.2f}x real time)" if rtf else ""
    lines = [
        f"{ex}: {summary['sim_time']:.2f} s simulated in {summary['wall_time']:.1f} s{pace}, "
        f"{summary['ticks']} ticks, {summary['missed_ticks']} missed"
    ]
    if summary.get("error"):
        return lines + [f"{ex}: stopped: {summary['error']}"]
    return lines + exercise_class(ex).headline(summary)


def plot_view(lab: LabAdmittanceController) -> LabAdmittanceController:
    """The controller as the plots see it: the same, with its log thinned to ``PLOT_SAMPLES`` rows."""
    view = copy.copy(lab)
    # StridedLog reads as a LogBuffer does (rows by name, len); the plots only read.
    view.log = StridedLog(lab.log, math.ceil(len(lab.log) / PLOT_SAMPLES))  # type: ignore[assignment]
    return view


def write_results(lab: LabAdmittanceController, summary: dict) -> Path:
    """summary.json, then the plots (PNG), into ``results_dir``; the folder.

    The summary is written first, atomically, so that a failing plot or a
    second Ctrl-C never loses the figures; it is rewritten with the list
    of plots once they exist. The plots draw at most ``PLOT_SAMPLES``
    samples per signal, so that writing takes seconds whatever the run's
    length (Ctrl-C: roslaunch sends SIGTERM 15 s after SIGINT).
    """
    started = wallclock.perf_counter()
    folder = results_dir(lab)
    folder.mkdir(parents=True, exist_ok=True)
    summary["plots"] = []
    write_json_atomic(folder / "summary.json", summary)
    try:
        summary["plots"] = [p.name for p in write_plots(plot_view(lab), folder)]
    except (ImportError, ValueError, RuntimeError, KeyError, OSError) as exc:
        lab.warn(f"plots not written: {exc}")
    write_json_atomic(folder / "summary.json", summary)
    lab.info(f"results written to {folder} in {wallclock.perf_counter() - started:.1f} s")
    return folder
