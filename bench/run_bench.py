#!/usr/bin/env python3
"""`make bench`: every performance figure of the project, measured side by side in one run.

Runs the benchmark modules of this folder (each has ``run() -> list[dict]``),
then the closed-loop rates (exercise 2.3 over ROS and in process), prints a
markdown table and writes ``bench/results.json``: a list of rows
``{"name", "ours_us" | "ours", "baseline_us", "ratio", "p99_us", "n", "note"}``.
Nothing here fails on a time: the goals are printed next to the figures.
"""

from __future__ import annotations

import importlib
import json
import logging
import os
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

MODULES = ("bench_components", "bench_planner", "bench_transport", "bench_closed_loop", "bench_viewer")

GOALS = {
    "planner_tick": "<= 100 us, ratio >= 500",
    "ik_tick": "<= 100 us",
    "admittance_tick": "<= 150 us",
    "transport_bound": "(the bound)",
    "sim_lockstep_rate": ">= 0.8 of transport_bound",
    "sim_core_rate": ">= 20,000 steps/s",
    "closed_loop_rtf": "0 missed, >= 1.0 real time",
    "in_process_rtf": ">= 10, tick <= 3x sim_core_rate",
    "lab_cpu_tick": "ratio <= 2",
    "closed_loop_ceiling": "ratio >= 0.8, 0 missed",
    "lab_cpu_split": "ratio <= 1 (rospy's part at most the controller's own code)",
    "viewer_overhead": "within 10 %",
    "console_overhead": "within 10 %",
}


def _fmt(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:,.3g}" if abs(value) < 100 else f"{value:,.0f}"
    return str(value)


def table(rows: list[dict]) -> str:
    """The rows as a markdown table."""
    lines = ["| name | ours | baseline | ratio | p99 | n | goal | note |", "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        ours = f"{_fmt(row['ours_us'])} us" if row.get("ours_us") is not None else _fmt(row.get("ours"))
        baseline = f"{_fmt(row['baseline_us'])} us" if row.get("baseline_us") is not None else _fmt(row.get("baseline"))
        p99 = f"{_fmt(row['p99_us'])} us" if row.get("p99_us") is not None else ""
        lines.append(
            f"| {row['name']} | {ours} | {baseline} | {_fmt(row.get('ratio'))} | {p99} | {_fmt(row.get('n'))} "
            f"| {GOALS.get(row['name'], '')} | {row.get('note', '')} |"
        )
    return "\n".join(lines)


def main() -> int:
    logging.basicConfig(level=logging.WARNING)
    started = time.perf_counter()
    rows: list[dict] = []
    context: dict = {}
    for name in MODULES:
        module = importlib.import_module(name)
        produced = module.run(context) if "context" in module.run.__code__.co_varnames else module.run()
        for row in produced:
            context[row["name"]] = row
        rows.extend(produced)
    machine = (
        f"{os.cpu_count()} cores {platform.machine()}, Python {platform.python_version()}, "
        f"load average {os.getloadavg()[0]:.1f} at the end"
    )
    (HERE / "results.json").write_text(json.dumps(rows, indent=2) + "\n")
    sys.stdout.write(table(rows) + "\n\n")
    sys.stdout.write(
        f"{len(rows)} rows in {time.perf_counter() - started:.0f} s on {machine}; written to bench/results.json\n"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
