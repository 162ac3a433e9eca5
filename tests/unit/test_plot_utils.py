"""Locosim-style plots: the PNG written, and the data on each axis equal to the arrays given."""

from __future__ import annotations

import numpy as np
import pytest

from base_controllers.utils import plot_utils

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture()
def figures(monkeypatch):
    """The figures the plot functions save, kept open for inspection."""
    kept = []
    save = plot_utils._save

    def keep(fig, path):
        kept.append(fig)
        monkeypatch.setattr(plot_utils.plt, "close", lambda _fig: None)
        return save(fig, path)

    monkeypatch.setattr(plot_utils, "_save", keep)
    yield kept
    for fig in kept:
        fig.clf()


def _png(path) -> None:
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    assert not list(path.parent.glob("*.tmp.png")), "temporary file left behind"


@pytest.mark.parametrize("joints", [1, 6])
def test_plot_joint_draws_each_joint_on_its_axis(tmp_path, figures, joints: int) -> None:
    """One joint too: matplotlib gives one Axes, not an array, for a single subplot."""
    t = np.linspace(0.0, 2.0, 201)
    actual = np.sin(np.outer(t, np.arange(1, joints + 1)))
    desired = actual + 0.01
    names = [f"joint_{i}_joint" for i in range(joints)]
    path = plot_utils.plotJoint("q", t, actual, desired, names, "rad", tmp_path / "q.png")
    _png(path)
    (fig,) = figures
    assert len(fig.axes) == joints
    for i, ax in enumerate(fig.axes):
        desired_line, actual_line = ax.get_lines()
        np.testing.assert_array_equal(desired_line.get_xdata(), t)
        np.testing.assert_array_equal(desired_line.get_ydata(), desired[:, i])
        np.testing.assert_array_equal(actual_line.get_ydata(), actual[:, i])
        assert ax.get_ylabel() == f"joint_{i}\n[rad]"
    assert fig.axes[-1].get_xlabel() == "time [s]"


def test_plot_joint_without_desired_draws_the_actual_only(tmp_path, figures) -> None:
    t = np.arange(10) * 0.1
    plot_utils.plotJoint("tau", t, np.ones((10, 2)), None, ["a", "b"], "N m", tmp_path / "tau.png")
    assert [len(ax.get_lines()) for ax in figures[0].axes] == [1, 1]


def test_plot_endeff_and_admittance_tracking_put_each_axis_in_its_subplot(tmp_path, figures) -> None:
    rng = np.random.default_rng(2)
    t = np.arange(50) * 0.01
    nominal, reference, actual, force = (rng.normal(size=(50, 3)) for _ in range(4))
    _png(plot_utils.plotEndeff("x", t, {"desired": reference, "actual": actual}, "m", tmp_path / "x.png"))
    _png(plot_utils.plotAdmittanceTracking(t, nominal, reference, actual, force, tmp_path / "adm.png"))
    endeff, tracking = figures
    for i in range(3):
        assert [line.get_ydata().tolist() for line in endeff.axes[i].get_lines()] == [
            reference[:, i].tolist(),
            actual[:, i].tolist(),
        ]
        position_ax, force_ax = tracking.axes[2 * i], tracking.axes[2 * i + 1]
        assert [line.get_ydata().tolist() for line in position_ax.get_lines()] == [
            nominal[:, i].tolist(),
            reference[:, i].tolist(),
            actual[:, i].tolist(),
        ]
        np.testing.assert_array_equal(force_ax.get_lines()[0].get_ydata(), force[:, i])


def test_plot_signals_draws_series_and_reference_lines(tmp_path, figures) -> None:
    t = np.linspace(0.0, 1.0, 11)
    _png(plot_utils.plotSignals("m", t, {"estimate": 2.0 * t}, "kg", tmp_path / "m.png", hlines={"true": 1.5}))
    (ax,) = figures[0].axes
    estimate, true = ax.get_lines()
    np.testing.assert_array_equal(estimate.get_ydata(), 2.0 * t)
    assert list(true.get_ydata()) == [1.5, 1.5]
    assert [text.get_text() for text in ax.get_legend().get_texts()] == ["estimate", "true"]
