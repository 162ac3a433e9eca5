"""The figure of ``plot_topics``: one subplot per command-line argument, one line per field.

Works on any matplotlib Figure: a ``matplotlib.figure.Figure`` (PNG, no
display) or a pyplot figure of an interactive backend (live window, refreshed
by ``update()``). No pyplot import here.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from topic_plot.core import Recording

#: Times above this are wall-clock epochs (no /use_sim_time): the x axis then starts at the first sample, s.
EPOCH_THRESHOLD = 1e6
#: Width of the figure and height of one subplot, inches.
WIDTH, SUBPLOT_HEIGHT = 8.0, 2.4
DPI = 80


class TopicFigure:
    """Lines of a Recording on ``figure``; call ``update()`` to redraw them with the data so far."""

    def __init__(self, recording: Recording, figure: Figure | None = None, title: str = "") -> None:
        rows = len(recording.groups)
        self.recording = recording
        self.figure = figure if figure is not None else Figure()
        if figure is None:
            FigureCanvasAgg(self.figure)
        self.figure.set_size_inches(WIDTH, 1.0 + SUBPLOT_HEIGHT * rows)
        self.axes = self.figure.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
        self.lines = []
        for ax, group in zip(self.axes, recording.groups):
            for target in group:
                (line,) = ax.plot([], [], lw=1.1, label=target.spec)
                self.lines.append((ax, target.spec, line))
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper right", fontsize=7)
        self.axes[-1].set_xlabel(self._time_label(None))
        if title:
            self.figure.suptitle(title, fontsize=10)

    def _time_label(self, origin: float | None) -> str:
        stamped = {series.stamped for series in self.recording.series.values()}
        source = {frozenset({True}): "header.stamp", frozenset({False}): "receive time"}.get(
            frozenset(stamped), "header.stamp or receive time"
        )
        if origin:
            return f"time since the first sample [s] ({source})"
        return f"ROS time [s] ({source})"

    def update(self) -> None:
        """Set every line to the data recorded so far and rescale the axes."""
        span = self.recording.time_range()
        origin = span[0] if span is not None and span[0] > EPOCH_THRESHOLD else 0.0
        for _ax, spec, line in self.lines:
            t, v = self.recording.data(spec)
            line.set_data(t - origin, v)
        for ax in self.axes:
            ax.relim()
            ax.autoscale_view()
        self.axes[-1].set_xlabel(self._time_label(origin))

    def save(self, path: Path) -> Path:
        """Draw the data recorded so far and write the figure (PNG by the suffix), atomically."""
        self.update()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.figure.tight_layout()
        tmp = path.with_name(f".{path.stem}.tmp{path.suffix or '.png'}")
        self.figure.savefig(tmp, dpi=DPI, format=(path.suffix[1:] or "png"))
        tmp.replace(path)
        return path
