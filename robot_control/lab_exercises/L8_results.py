"""The results of a lab 8 run: ``summary.json`` (SI units), the headline log lines and the plots.

Written at the end of every run (duration reached, Ctrl-C, or a transport
error) into ``results_dir`` (default ``results/L8_<exercise>/``): the record
first (summary.json and signals.npz, atomically), the headline figures,
then the plots, then the summary again with the list of plots. The
common figures are computed here; each exercise's own come from its class
(``L8_exercises``).
"""

from __future__ import annotations

import copy
import math
import time as wallclock
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from base_controllers.utils.results import SigtermWatch, Terminated, write_json_atomic, write_signals_atomic
from base_controllers.utils.robot_model import repository_root
from lab_exercises.L8_exercises.registry import exercise_class
from lab_exercises.L8_plots import write_plots

if TYPE_CHECKING:
    from lab_exercises.L8_admittance import LabAdmittanceController

#: Most samples per signal the plots draw. Plotting costs time in proportion to the samples,
#: and after Ctrl-C roslaunch allows 15 s before SIGTERM: a 12-minute run took 15.4 s in full.
#: 20 s at 1 kHz are drawn in full; longer runs every k-th sample.
PLOT_SAMPLES = 20000
#: The logged signals of a run, in its results folder (numpy ``.npz``: one array per signal, ticks along axis 0).
SIGNALS_FILE = "signals.npz"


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


def write_record(lab: LabAdmittanceController, summary: dict) -> Path:
    """The record of the run into ``results_dir``: summary.json and the logged signals (``SIGNALS_FILE``); the folder.

    Both are written atomically, in well under a second, before the plots:
    Ctrl-C followed by roslaunch's SIGTERM, a failing plot or a second
    Ctrl-C never loses them. ``write_plot_files`` adds the plots.
    """
    started = wallclock.perf_counter()
    folder = results_dir(lab)
    summary["plots"] = []
    summary["signals"] = SIGNALS_FILE
    write_json_atomic(folder / "summary.json", summary)
    write_signals_atomic(folder / SIGNALS_FILE, {name: lab.log[name] for name in lab.log.names()})
    lab.info(f"results written to {folder} in {wallclock.perf_counter() - started:.1f} s")
    return folder


def write_plot_files(
    lab: LabAdmittanceController, summary: dict, folder: Path, sigterm: SigtermWatch | None = None
) -> list[str]:
    """The plots (PNG) into ``folder``, then summary.json again, listing them; their names.

    The plots draw at most ``PLOT_SAMPLES`` samples per signal. A SIGTERM
    (roslaunch's, 15 s after Ctrl-C) noted by ``sigterm`` since the record
    was written, or a second Ctrl-C, ends them at once: the plots complete
    by then are kept and listed, the one being drawn leaves no file.
    """
    started = wallclock.perf_counter()
    sigterm = sigterm or SigtermWatch()
    written: list[Path] = []
    try:
        with sigterm.interruptible():
            write_plots(plot_view(lab), folder, written)
    except (Terminated, KeyboardInterrupt) as exc:
        lab.warn(f"plots interrupted ({exc or 'Ctrl-C'}) after {len(written)}: the record is complete")
    except (ImportError, ValueError, RuntimeError, KeyError, OSError) as exc:
        reason = "signal" if sigterm.received else "plots not written"
        lab.warn(f"{reason}: {exc}; {len(written)} plots written, the record is complete")
    summary["plots"] = [p.name for p in written]
    write_json_atomic(folder / "summary.json", summary)
    lab.info(f"{len(written)} plots written in {wallclock.perf_counter() - started:.1f} s")
    return summary["plots"]
