"""Closed-loop rates of exercise 2.3: over ROS (simulator node + lab node, lockstep) and in process.

``closed_loop_rtf``: simulated seconds per wall second of the lab's loop over
ROS (headless, ``max_rtf:=0``), with its missed ticks; ``ratio`` is its
control ticks per wall second over the bare ping-pong rate measured in the
same run (``transport_bound``), the bound for any lockstep exchange over ROS.
``in_process_rtf``: the same exercise through the in-process transport; its
tick time plus the bare round trip is the ceiling of a lockstep tick over ROS,
given in ``closed_loop_rtf``'s note.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DURATION = 10.0
REPEATS = 3
#: In-process runs take about 2 s each: more of them steady the median on a noisy host.
IN_PROCESS_REPEATS = 7


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ros_run(results: Path, extra: list[str]) -> dict:
    env = dict(os.environ)
    env["ROS_MASTER_URI"] = f"http://127.0.0.1:{_free_port()}"
    env["ROS_HOME"] = str(results / "ros_home")
    command = [
        "roslaunch",
        "--screen",
        str(ROOT / "launch" / "L8_admittance.launch"),
        "exercise:=2.3",
        f"duration:={DURATION}",
        "max_rtf:=0",
        f"results_dir:={results}",
        *extra,
    ]
    # roslaunch starts its own master on the free port and stops it at the end.
    result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300, check=False)
    summary = results / "summary.json"
    if not summary.exists():
        raise RuntimeError(f"the lab wrote no summary (roslaunch exit {result.returncode}):\n{result.stdout[-3000:]}")
    return json.loads(summary.read_text())


def _median(values: list[float]) -> float:
    ordered = sorted(values)
    return ordered[len(ordered) // 2]


def closed_loop_rows(context: dict, extra: list[str] | None = None, name: str = "closed_loop_rtf") -> list[dict]:
    """Exercise 2.3 over ROS, median of REPEATS runs.

    ``ratio`` is over the lean ping-pong (``transport_bound``); the note also
    gives the ratio over rospy's queued ping-pong and the lab node's CPU per
    tick (every thread of the process: the loop and its subscribers).
    """
    rtfs, rates, missed, cpu = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(REPEATS):
            summary = _ros_run(Path(tmp) / f"run{i}", extra or [])
            rtfs.append(summary["sim_time"] / summary["wall_time"])
            rates.append(summary["ticks"] / summary["wall_time"])
            missed.append(summary["missed_ticks"])
            cpu.append(summary["cpu_time"] / summary["ticks"] * 1e6)
    bound_row = context.get("transport_bound", {})
    bound, queued = bound_row.get("ours"), bound_row.get("queued_rate")
    rate = _median(rates)
    parts = [
        f"{rate:,.0f} ticks/s" + (f" vs ping-pong {bound:,.0f}/s" if bound else ""),
        f"missed ticks {max(missed)}",
        f"lab node CPU {_median(cpu):.0f} us per tick",
    ]
    if queued:
        parts.append(f"{rate / queued:.2f} of rospy's queued ping-pong ({queued:,.0f}/s)")
    tick_us = context.get("in_process_rtf", {}).get("tick_us")
    if bound and tick_us:
        # A lockstep tick over ROS needs at least one bare round trip plus the work of the tick itself,
        # which the in-process run measures without any transport.
        ceiling = 1.0 / (1.0 / bound + tick_us * 1e-6)
        parts.append(
            f"ceiling of a lockstep tick (round trip + in-process tick of {tick_us:.0f} us): "
            f"{ceiling:,.0f}/s, ratio {ceiling / bound:.2f}"
        )
    note = "; ".join(parts)
    return [
        {
            "name": name,
            "ours": _median(rtfs),
            "baseline": bound,
            "ratio": rate / bound if bound else None,
            "p99_us": None,
            "n": REPEATS,
            "note": note,
        }
    ]


#: One in-process run of exercise 2.3 in a fresh interpreter (as a student starts it): the bench's own
#: heap (cvxpy, earlier rows) would slow the interpreter's garbage collection down.
_IN_PROCESS_RUN = (
    "import json, sys\n"
    "from lab_exercises.L8_admittance import run_lab\n"
    "summary = run_lab({'exercise': '2.3', 'duration': float(sys.argv[1]), 'results_dir': sys.argv[2]})\n"
    "print(json.dumps({key: summary[key] for key in ('sim_time', 'wall_time', 'cpu_time', 'ticks')}))\n"
)


def _in_process_run(results: Path) -> dict:
    command = [sys.executable, "-c", _IN_PROCESS_RUN, str(DURATION), str(results)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    if result.returncode != 0:
        raise RuntimeError(f"the in-process lab failed (exit {result.returncode}):\n{result.stderr[-3000:]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def in_process_rows() -> list[dict]:
    rtfs, cpu, ticks = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(IN_PROCESS_REPEATS):
            summary = _in_process_run(Path(tmp) / f"run{i}")
            rtfs.append(summary["sim_time"] / summary["wall_time"])
            cpu.append(summary["cpu_time"] / summary["ticks"] * 1e6)
            ticks.append(summary["wall_time"] / summary["ticks"] * 1e6)
    return [
        {
            "name": "in_process_rtf",
            "ours": _median(rtfs),
            "baseline_us": None,
            "ratio": None,
            "p99_us": None,
            "n": IN_PROCESS_REPEATS,
            "tick_us": _median(ticks),
            "note": f"exercise 2.3, in-process transport, simulated s per wall s; wall {_median(ticks):.0f} us and "
            f"CPU {_median(cpu):.0f} us per tick (controller and simulator)",
        }
    ]


def run(context: dict | None = None) -> list[dict]:
    """The in-process run first: its tick time bounds the closed loop's (see closed_loop_rows' note)."""
    context = dict(context or {})
    in_process = in_process_rows()
    context["in_process_rtf"] = in_process[0]
    return closed_loop_rows(context) + in_process


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
