"""Writing a run's results: ``summary.json`` (SI units) and the logged signals next to the plots, atomically.

After Ctrl-C roslaunch sends SIGTERM to a node still running 15 s later, and
SIGKILL 2 s after that. The record of a run (summary, signals) is written
first, in well under a second; the plots, which take seconds (more on a busy
machine), after it, under a ``SigtermWatch`` so that a SIGTERM ends them at
once and cleanly instead of a SIGKILL in the middle of a file.
"""

from __future__ import annotations

import json
import math
import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        number = float(value)
        return number if math.isfinite(number) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def write_json_atomic(path: Path, data: dict[str, Any]) -> Path:
    """Write ``data`` as JSON: a temporary file renamed into place, so a reader never sees half a file.

    NaN and inf become ``null`` (JSON has no such numbers).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(_jsonable(data), indent=2, sort_keys=True) + "\n")
    tmp.replace(path)
    return path


def write_signals_atomic(path: Path, signals: dict[str, np.ndarray]) -> Path:
    """Write ``signals`` (name -> array, ticks along axis 0) as an uncompressed ``.npz``, renamed into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with tmp.open("wb") as file:
            np.savez(file, **signals)  # type: ignore[arg-type]  # numpy's stub types **kwds as its own allow_pickle
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


class Terminated(BaseException):
    """A SIGTERM or SIGINT during ``SigtermWatch.interruptible`` (a BaseException, as KeyboardInterrupt: nothing swallows it)."""


#: The signals that end the plots: roslaunch's SIGTERM (15 s after Ctrl-C) and a second Ctrl-C.
WATCHED_SIGNALS = (signal.SIGTERM, signal.SIGINT)


class SigtermWatch:
    """Notes a SIGTERM or SIGINT (after the handler in force, e.g. rospy's, ran) and turns it into ``Terminated`` where asked.

    The watch is on once the run is over, while its results are written: a
    SIGINT then is a second Ctrl-C (rospy's own handler swallows the
    KeyboardInterrupt of every SIGINT, so without the watch it would not stop
    the plots). Python's default SIGINT handler is not chained: it would raise
    KeyboardInterrupt in the middle of the record. ``received`` tells whether
    a signal came while the watch was on; inside ``interruptible()`` one
    raises ``Terminated`` at once, and entering it after one came raises it
    too. Only the main thread gets signals: in another thread the watch does
    nothing.
    """

    def __init__(self) -> None:
        self.received = False
        self._raise = False
        self._previous: dict[int, Any] = {}

    def _on_signal(self, signum: int, frame: Any) -> None:
        previous = self._previous.get(signum)
        if callable(previous) and previous is not signal.default_int_handler:
            previous(signum, frame)
        self.received = True
        if self._raise:
            raise Terminated(f"signal {signum}")

    def __enter__(self) -> SigtermWatch:
        if threading.current_thread() is threading.main_thread():
            for signum in WATCHED_SIGNALS:
                self._previous[signum] = signal.signal(signum, self._on_signal)
        return self

    def __exit__(self, *exc_info: object) -> None:
        for signum, previous in self._previous.items():
            signal.signal(signum, previous if previous is not None else signal.SIG_DFL)
        self._previous = {}

    @contextmanager
    def interruptible(self) -> Iterator[None]:
        """A block that a watched signal ends at once (``Terminated``); one that came before ends it before it starts."""
        if self.received:
            raise Terminated("a signal before")
        self._raise = True
        try:
            yield
        finally:
            self._raise = False
