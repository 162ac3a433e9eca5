"""Closed-loop rates of exercise 2.3: over ROS (simulator node + lab node, lockstep) and in process.

``closed_loop_rtf``: simulated seconds per wall second of the lab's loop over
ROS (headless, ``max_rtf:=0``), with its missed ticks; ``ratio`` is its
control ticks per wall second over the bare ping-pong rate measured in the
same run (``transport_bound``), the bound for any lockstep exchange over ROS.
``in_process_rtf``: the same exercise through the in-process transport; its
tick time plus the bare round trip is the ceiling of a lockstep tick over ROS,
given in ``closed_loop_rtf``'s note (``ceiling``, ``ceiling_ratio``). Its
``controller_cpu_us`` is the controller's own work per tick (the run's CPU
less the simulator's steps): ``closed_loop_rtf``'s ``lab_cpu_ratio`` is the
lab node's CPU per tick over it. ``closed_loop_plain`` is the closed loop
with the transport's fast path off (``fast_path:=false``), and
``closed_loop_kernel`` the closed loop with the pair's placement left to the
kernel (``cpu:=none``; the default, ``cpu:=auto``, places the simulator and
the lab node on one CPU), in the same run: the runs of the three alternate,
so that a change of the machine's load falls on all three. Each note says in
how many runs the pair was placed on one CPU (the lab node's log).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# A master port and ROS_HOME of its own: the tests' tool.
sys.path.append(str(ROOT / "tests" / "tools"))
from ros_env import free_port, lab_launch, ros_env  # noqa: E402

DURATION = 10.0
REPEATS = 3
#: In-process runs take about 2 s each: more of them steady the median on a noisy host.
IN_PROCESS_REPEATS = 7
#: The lab node's log lines of cpu:=auto: the pair placed, and the pair leaving its CPU to other work.
_PLACED = re.compile(r"lockstep pair on CPU (\d+)")
_LEFT = "the lockstep pair leaves it"


def _ros_run(results: Path, extra: list[str]) -> dict:
    env = ros_env(free_port(), results / "ros_home")
    command = lab_launch("2.3", results, f"duration:={DURATION}", "max_rtf:=0", *extra)
    # roslaunch starts its own master on the free port and stops it at the end.
    result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300, check=False)
    summary = results / "summary.json"
    if not summary.exists():
        raise RuntimeError(f"the lab wrote no summary (roslaunch exit {result.returncode}):\n{result.stdout[-3000:]}")
    placed = _PLACED.search(result.stdout)
    return {
        **json.loads(summary.read_text()),
        "placed_cpu": int(placed.group(1)) if placed else None,
        "left_cpu": _LEFT in result.stdout,
    }


def _median(values: list[float]) -> float:
    ordered = sorted(values)
    return ordered[len(ordered) // 2]


def closed_loop_rows(context: dict, variants: dict[str, list[str]]) -> list[dict]:
    """Exercise 2.3 over ROS, one row per variant (row name -> launch arguments), median of REPEATS runs.

    The variants' runs alternate (one of each, REPEATS times). ``ratio`` is
    over the lean ping-pong (``transport_bound``); the note also gives the
    ratio over rospy's queued ping-pong and the lab node's CPU per tick (every
    thread of the process: the loop and its subscribers).
    """
    summaries: dict[str, list[dict]] = {name: [] for name in variants}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(REPEATS):
            for name, extra in variants.items():
                summaries[name].append(_ros_run(Path(tmp) / f"{name}{i}", extra))
    return [_closed_loop_row(context, name, runs) for name, runs in summaries.items()]


def _placement(summaries: list[dict]) -> str:
    """How the runs' pairs were placed (cpu:=auto's log lines)."""
    placed = [summary["placed_cpu"] for summary in summaries if summary["placed_cpu"] is not None]
    if not placed:
        return "the pair where the kernel put it"
    left = sum(summary["left_cpu"] for summary in summaries)
    cpus = ", ".join(str(cpu) for cpu in placed)
    return f"the pair on one CPU in {len(placed)} of {len(summaries)} runs (CPU {cpus}; left to other work: {left})"


def _closed_loop_row(context: dict, name: str, summaries: list[dict]) -> dict:
    """The row of one variant from its runs' summaries (see closed_loop_rows)."""
    rtfs = [summary["sim_time"] / summary["wall_time"] for summary in summaries]
    rates = [summary["ticks"] / summary["wall_time"] for summary in summaries]
    missed = [summary["missed_ticks"] for summary in summaries]
    cpu = [summary["cpu_time"] / summary["ticks"] * 1e6 for summary in summaries]
    bound_row = context.get("transport_bound", {})
    bound, queued = bound_row.get("ours"), bound_row.get("queued_rate")
    rate = _median(rates)
    parts = [
        f"{rate:,.0f} ticks/s" + (f" vs ping-pong {bound:,.0f}/s" if bound else ""),
        f"missed ticks {max(missed)}",
        f"lab node CPU {_median(cpu):.0f} us per tick",
        _placement(summaries),
    ]
    if queued:
        parts.append(f"{rate / queued:.2f} of rospy's queued ping-pong ({queued:,.0f}/s)")
    in_process = context.get("in_process_rtf", {})
    tick_us, controller_us = in_process.get("tick_us"), in_process.get("controller_cpu_us")
    lab_cpu = _median(cpu)
    row = {
        "name": name,
        "ours": _median(rtfs),
        "baseline": bound,
        "ratio": rate / bound if bound else None,
        "p99_us": None,
        "n": len(summaries),
        "rate": rate,
        "missed_ticks": max(missed),
        "lab_cpu_us": lab_cpu,
    }
    if controller_us:
        row["lab_cpu_ratio"] = lab_cpu / controller_us
        parts.append(f"lab CPU / in-process controller tick ({controller_us:.0f} us CPU): {row['lab_cpu_ratio']:.2f}")
    if bound and tick_us:
        # A lockstep tick over ROS needs at least one bare round trip plus the work of the tick itself,
        # which the in-process run measures without any transport.
        ceiling = 1.0 / (1.0 / bound + tick_us * 1e-6)
        row["ceiling"], row["ceiling_ratio"] = ceiling, rate / ceiling
        parts.append(
            f"ceiling of a lockstep tick (round trip + in-process tick of {tick_us:.0f} us): "
            f"{ceiling:,.0f}/s ({ceiling / bound:.2f} of the ping-pong); closed loop / ceiling "
            f"{row['ceiling_ratio']:.2f}"
        )
    row["note"] = "; ".join(parts)
    return row


#: One in-process run of exercise 2.3 in a fresh interpreter (as a student starts it): the bench's own
#: heap (cvxpy, earlier rows) would slow the interpreter's garbage collection down.
#: The simulator's steps are timed (thread CPU) to give the controller's share of the tick.
_IN_PROCESS_RUN = (
    "import json, sys, time\n"
    "from ros_impedance_controller.simulator_core import PyBulletSimulator\n"
    "from lab_exercises.L8_admittance import run_lab\n"
    "step, spent = PyBulletSimulator.step, [0.0]\n"
    "def timed_step(self, *args):\n"
    "    start = time.thread_time()\n"
    "    state = step(self, *args)\n"
    "    spent[0] += time.thread_time() - start\n"
    "    return state\n"
    "PyBulletSimulator.step = timed_step\n"
    "summary = run_lab({'exercise': '2.3', 'duration': float(sys.argv[1]), 'results_dir': sys.argv[2]})\n"
    "result = {key: summary[key] for key in ('sim_time', 'wall_time', 'cpu_time', 'ticks')}\n"
    "print(json.dumps({**result, 'sim_cpu_time': spent[0]}))\n"
)


def _in_process_run(results: Path) -> dict:
    command = [sys.executable, "-c", _IN_PROCESS_RUN, str(DURATION), str(results)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    if result.returncode != 0:
        raise RuntimeError(f"the in-process lab failed (exit {result.returncode}):\n{result.stderr[-3000:]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def in_process_rows(context: dict | None = None) -> list[dict]:
    """Exercise 2.3 in process; ``ratio`` is its wall tick over ``sim_core_rate``'s step (same run)."""
    rtfs, cpu, ticks, controller = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(IN_PROCESS_REPEATS):
            summary = _in_process_run(Path(tmp) / f"run{i}")
            rtfs.append(summary["sim_time"] / summary["wall_time"])
            cpu.append(summary["cpu_time"] / summary["ticks"] * 1e6)
            ticks.append(summary["wall_time"] / summary["ticks"] * 1e6)
            controller.append((summary["cpu_time"] - summary["sim_cpu_time"]) / summary["ticks"] * 1e6)
    tick_us = _median(ticks)
    step_us = (context or {}).get("sim_core_rate", {}).get("ours_us")
    note = (
        f"exercise 2.3, in-process transport, simulated s per wall s; wall {tick_us:.0f} us and "
        f"CPU {_median(cpu):.0f} us per tick (controller and simulator), of which the controller "
        f"{_median(controller):.0f} us"
    )
    if step_us:
        note += f"; ratio = wall tick / sim_core_rate's step ({step_us:.1f} us)"
    return [
        {
            "name": "in_process_rtf",
            "ours": _median(rtfs),
            "baseline_us": step_us,
            "ratio": tick_us / step_us if step_us else None,
            "p99_us": None,
            "n": IN_PROCESS_REPEATS,
            "tick_us": tick_us,
            "controller_cpu_us": _median(controller),
            "note": note,
        }
    ]


def run(context: dict | None = None) -> list[dict]:
    """The in-process run first: its tick time bounds the closed loop's (see closed_loop_rows' note)."""
    context = dict(context or {})
    in_process = in_process_rows(context)
    context["in_process_rtf"] = in_process[0]
    fast, kernel, plain = closed_loop_rows(
        context,
        {"closed_loop_rtf": [], "closed_loop_kernel": ["cpu:=none"], "closed_loop_plain": ["fast_path:=false"]},
    )
    kernel["note"] = (
        f"placement left to the kernel (cpu:=none): {kernel['rate'] / fast['rate']:.2f}x the ticks/s and "
        f"{kernel['lab_cpu_us'] / fast['lab_cpu_us']:.2f}x the lab CPU of the default (cpu:=auto); " + kernel["note"]
    )
    return [fast, kernel, plain, *in_process, *ratio_rows(fast, plain, in_process[0])]


def ratio_rows(fast: dict, plain: dict, in_process: dict) -> list[dict]:
    """The closed loop's two ratios as rows of their own: lab CPU over the controller's, rate over the ceiling."""
    controller = in_process["controller_cpu_us"]
    rows = [
        {
            "name": "lab_cpu_tick",
            "ours_us": fast["lab_cpu_us"],
            "baseline_us": controller,
            "ratio": fast["lab_cpu_us"] / controller,
            "p99_us": None,
            "n": fast["n"],
            "note": f"the lab node's CPU per tick over ROS (every thread) over the in-process controller's; "
            f"fast path off: {plain['lab_cpu_us']:.0f} us ({plain['lab_cpu_us'] / controller:.2f})",
        }
    ]
    if "ceiling" in fast:
        rows.append(
            {
                "name": "closed_loop_ceiling",
                "ours": fast["rate"],
                "baseline": fast["ceiling"],
                "ratio": fast["ceiling_ratio"],
                "p99_us": None,
                "n": fast["n"],
                "note": f"closed-loop ticks/s over the lockstep ceiling, {fast['missed_ticks']} missed ticks; "
                f"fast path off: {plain['rate']:,.0f}/s ({plain['ceiling_ratio']:.2f})",
            }
        )
    return rows


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
