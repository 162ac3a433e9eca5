"""Locosim-style plots of a run, written as PNG files (matplotlib, Agg backend: no display needed).

Every function takes arrays with time along axis 0 and returns the figure
file it wrote. Units are SI and written on the axes.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

AXES = ("x", "y", "z")


def _save(fig: plt.Figure, path: Path) -> Path:
    """``fig`` into ``path``: a temporary file renamed into place, removed if anything (a signal) interrupts."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    try:
        fig.tight_layout()
        fig.savefig(tmp, dpi=90)
        tmp.replace(path)
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)
    return path


def plotJoint(
    name: str,
    time: np.ndarray,
    actual: np.ndarray,
    desired: np.ndarray | None,
    joint_names: list[str],
    unit: str,
    path: Path,
) -> Path:
    """One subplot per joint: actual (and desired) ``name`` vs time."""
    n = actual.shape[1]
    fig, grid = plt.subplots(n, 1, figsize=(8, 1.6 * n), sharex=True, squeeze=False)
    axes = grid[:, 0]
    for i, ax in enumerate(axes):
        if desired is not None:
            ax.plot(time, desired[:, i], "r--", lw=1.2, label="desired")
        ax.plot(time, actual[:, i], "b", lw=1.0, label="actual")
        ax.set_ylabel(f"{joint_names[i].replace('_joint', '')}\n[{unit}]", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(name)
    return _save(fig, path)


def plotEndeff(
    title: str, time: np.ndarray, series: dict[str, np.ndarray], unit: str, path: Path, labels: tuple[str, ...] = AXES
) -> Path:
    """One subplot per Cartesian coordinate; ``series`` maps a legend label to an (N, 3) array."""
    styles = ("r--", "b", "g-.", "m:", "k")
    fig, axes = plt.subplots(len(labels), 1, figsize=(8, 2.0 * len(labels)), sharex=True)
    for i, ax in enumerate(axes):
        for (label, values), style in zip(series.items(), styles):
            ax.plot(time, values[:, i], style, lw=1.1, label=label)
        ax.set_ylabel(f"{labels[i]} [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    return _save(fig, path)


def plotAdmittanceTracking(
    time: np.ndarray,
    p_nominal: np.ndarray,
    p_reference: np.ndarray,
    p_actual: np.ndarray,
    force: np.ndarray,
    path: Path,
) -> Path:
    """Per axis: nominal set-point, admittance reference, actual tool position, and the contact force."""
    fig, axes = plt.subplots(3, 2, figsize=(11, 6.5), sharex=True)
    for i, axis in enumerate(AXES):
        ax = axes[i, 0]
        ax.plot(time, p_nominal[:, i], "k--", lw=1.0, label="nominal p_des")
        ax.plot(time, p_reference[:, i], "r", lw=1.2, label="admittance p_des + dp")
        ax.plot(time, p_actual[:, i], "b", lw=1.0, label="actual")
        ax.set_ylabel(f"{axis} [m]")
        ax.grid(True, alpha=0.3)
        fx = axes[i, 1]
        fx.plot(time, force[:, i], "g", lw=1.0)
        fx.set_ylabel(f"F{axis} [N]")
        fx.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=7)
    axes[0, 0].set_title("tool position (base frame)")
    axes[0, 1].set_title("contact force (world frame)")
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    return _save(fig, path)


def plotSignals(
    title: str,
    time: np.ndarray,
    series: dict[str, np.ndarray],
    ylabel: str,
    path: Path,
    hlines: dict[str, float] | None = None,
) -> Path:
    """Scalar signals vs time on one axis (payload estimate, goal error, distances)."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for label, values in series.items():
        ax.plot(time, values, lw=1.0, label=label)
    for label, value in (hlines or {}).items():
        ax.axhline(value, color="k", ls="--", lw=1.0, label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.ticklabel_format(axis="y", useOffset=False)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)
    return _save(fig, path)
