"""Run the lab node with thread-CPU counters around its transport's two calls (``make bench``'s ``lab_cpu_split``).

Given as the lab's launch prefix::

    roslaunch launch/L8_admittance.launch exercise:=2.3 \\
        "lab_launch_prefix:=python3 bench/lab_cpu_probe.py split.json"

roslaunch then runs ``python3 bench/lab_cpu_probe.py split.json
.../L8_admittance.py __name:=...``: this script wraps
``RosTransport.wait_for_state`` and ``RosTransport.send_command`` with
``time.thread_time_ns`` counters (the CPU of the calling thread: the control
loop's), runs the lab script in this process as its ``__main__`` (the same
process id, so ``cpu:=auto`` places it as usual), and at exit writes the
counters to ``split.json``::

    {"wait_ns": ..., "wait_calls": ..., "send_ns": ..., "send_calls": ...}

``wait`` is the wait for the next joint state and the reading of it and of
its wrench (the system calls and the switch back from the simulator
included), ``send`` the encoding and writing of /command. The rest of the
lab's CPU per tick (its ``summary.json``) is the controller's own code. The
counters add four clock reads a tick: the split comes from a run of its own,
never from the runs whose rate ``make bench`` reports.
"""

from __future__ import annotations

import atexit
import functools
import json
import runpy
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any


class CallCounters:
    """Thread CPU (ns) and calls of the methods wrapped with :meth:`wrap`, by name."""

    def __init__(self) -> None:
        self.totals: dict[str, list[int]] = {}

    def wrap(self, owner: type, method: str, name: str) -> None:
        """Replace ``owner.method`` by a wrapper counting its thread CPU under ``name``."""
        original: Callable[..., Any] = getattr(owner, method)
        total = self.totals.setdefault(name, [0, 0])

        @functools.wraps(original)
        def counted(*args: Any, **kwargs: Any) -> Any:
            start = time.thread_time_ns()
            try:
                return original(*args, **kwargs)
            finally:
                total[0] += time.thread_time_ns() - start
                total[1] += 1

        setattr(owner, method, counted)

    def as_dict(self) -> dict[str, int]:
        """``{name}_ns`` and ``{name}_calls`` of every counter."""
        result = {}
        for name, (spent, calls) in self.totals.items():
            result[f"{name}_ns"], result[f"{name}_calls"] = spent, calls
        return result

    def write(self, path: Path) -> None:
        path.write_text(json.dumps(self.as_dict()))


def main(argv: list[str]) -> None:
    """``argv``: the output file, then the lab node's command (its script and arguments) as roslaunch gives it."""
    if len(argv) < 2:
        raise SystemExit("usage: lab_cpu_probe.py OUT.json SCRIPT [ARGUMENTS...]")
    out, script = Path(argv[0]), Path(argv[1])
    from base_controllers.transports.ros_transport import RosTransport

    counters = CallCounters()
    counters.wrap(RosTransport, "wait_for_state", "wait")
    counters.wrap(RosTransport, "send_command", "send")
    atexit.register(counters.write, out)
    # As if the script were run itself: its folder first on the path, its own argv.
    sys.path.insert(0, str(script.parent))
    sys.argv = [str(script), *argv[2:]]
    runpy.run_path(str(script), run_name="__main__")


if __name__ == "__main__":
    main(sys.argv[1:])
