"""Closed-loop rates of exercise 2.3: over ROS (simulator node + lab node, lockstep) and in process.

``closed_loop_rtf``: simulated seconds per wall second of the lab's loop over
ROS (headless, ``max_rtf:=0``), with its missed ticks; ``ratio`` is its
control ticks per wall second over the bare ping-pong rate
(``transport_bound``'s ping-pong), the bound for any lockstep exchange over
ROS. ``in_process_rtf``: the same exercise through the in-process transport;
its tick time plus the bare round trip is the ceiling of a lockstep tick over
ROS, given in ``closed_loop_rtf``'s note (``ceiling``, ``ceiling_ratio``). Its
``controller_cpu_us`` is the controller's own work per tick (the run's CPU
less the simulator's steps): ``closed_loop_rtf``'s ``lab_cpu_ratio`` is the
lab node's CPU per tick over it. ``closed_loop_plain`` is the closed loop
with the transport's fast path off (``fast_path:=false``), and
``closed_loop_kernel`` the closed loop with the pair's placement left to the
kernel (``cpu:=none``; the default, ``cpu:=auto``, places the simulator and
the lab node on one CPU). Each note says in how many runs the pair was
placed on one CPU (the lab node's log).

Paired repetitions: the host's speed drifts by more than half within a
minute (an in-process tick of 108 us, then 195 us), and a ratio of two
figures taken minutes apart moves with it. Each of ``REPEATS`` repetitions
therefore measures, back to back: the ping-pong, the core step
(``sim_core_rate``'s measurement), one in-process run, and one run of each
closed-loop variant. Every ratio is computed within a repetition (the lab's
CPU over that repetition's controller, the rate over that repetition's
ceiling, the in-process tick over that repetition's step), and a row gives
the median of its repetitions' ratios. ``in_process_rtf`` also gives its
tick over the core step in position mode (``position_ratio``), the mode
exercise 2.3 runs in: its physics, the drives' velocity servo, costs more
than the torque mode's of ``sim_core_rate``.

``lab_cpu_split``: each repetition also runs the default closed loop once
with the lab node under ``lab_cpu_probe.py`` (thread-CPU counters around the
transport's wait for a state and its sending of /command). It splits the lab's
CPU per tick into the transport's part and the controller's own code over ROS,
and compares the latter with the same repetition's in-process controller.
That run's rate is not reported: the counters cost a little. Each repetition
also measures the transport's floor (``socket_floor.py``: the same three
frames a tick between two processes on one CPU, system calls alone, with a
simulator step between a command and its answer; and bare, without it),
which the row gives beside the transport.

The two goals of the lab's CPU, lab CPU <= 2x the in-process controller and
in-process tick <= 3x the core step, pull apart: a faster controller makes
the first ratio larger. ``in_process_rtf`` gives, per repetition, the
smallest tick that keeps the lab's CPU at 2x its controller
(``tick_bound_us``: the tick less the controller's CPU, plus transport /
(2 - the controller's slowdown over ROS)) and that bound over the core step
(``ratio_bound``), with this transport and with one at its floor
(``floor_ratio_bound``).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# A master port and ROS_HOME of its own: the tests' tool.
sys.path.append(str(ROOT / "tests" / "tools"))
import socket_floor  # noqa: E402
from bench_transport import ping_pong, sim_core_row  # noqa: E402
from ros_env import free_port, lab_launch, ros_env  # noqa: E402

PROBE = Path(__file__).resolve().parent / "lab_cpu_probe.py"
DURATION = 10.0
#: Paired repetitions (ping-pong, core step, in-process run, one run of each closed-loop variant).
REPEATS = 5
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


@dataclass
class InProcess:
    """One in-process run: wall and CPU time per tick, the controller's CPU per tick (us), sim s per wall s."""

    tick_us: float
    cpu_us: float
    controller_us: float
    rtf: float

    @classmethod
    def of(cls, summary: dict) -> InProcess:
        ticks = summary["ticks"]
        return cls(
            tick_us=summary["wall_time"] / ticks * 1e6,
            cpu_us=summary["cpu_time"] / ticks * 1e6,
            controller_us=(summary["cpu_time"] - summary["sim_cpu_time"]) / ticks * 1e6,
            rtf=summary["sim_time"] / summary["wall_time"],
        )


@dataclass
class LabSplit:
    """The lab node's CPU per tick over ROS (us), split by ``lab_cpu_probe.py``'s counters.

    ``wait``: waiting for and reading the joint state and the wrench;
    ``send``: sending /command; ``controller``: the rest, the controller's
    own code (and any other thread of the lab node).
    """

    wait: float
    send: float
    controller: float

    @property
    def transport(self) -> float:
        return self.wait + self.send

    @classmethod
    def of(cls, summary: dict, counters: dict) -> LabSplit:
        lab = summary["cpu_time"] / summary["ticks"] * 1e6
        wait = counters["wait_ns"] / counters["wait_calls"] * 1e-3
        send = counters["send_ns"] / counters["send_calls"] * 1e-3
        return cls(wait=wait, send=send, controller=lab - wait - send)


def _split_run(results: Path) -> LabSplit:
    """One default closed-loop run with the lab node under the probe; its split."""
    counters = results / "lab_cpu_split.json"
    summary = _ros_run(results, [f"lab_launch_prefix:={sys.executable} {PROBE} {counters}"])
    if not counters.exists():
        raise RuntimeError(f"the probe wrote no counters ({counters})")
    return LabSplit.of(summary, json.loads(counters.read_text()))


@dataclass
class Repetition:
    """What one paired repetition measured, back to back.

    ``bound``: the ping-pong's round trips/s; ``core_us``: the core step, us
    (``sim_core_rate``'s, torque mode); ``position_core_us``: the core step in
    position mode, exercise 2.3's, us;
    ``in_process``: the in-process run; ``runs``: each closed-loop variant's
    summary (the lab's ``summary.json`` and its placement); ``split``: the
    probe run's split of the lab's CPU; ``floor_us``: the transport's floor
    (``socket_floor.py``, a simulator step between command and answer) and
    ``bare_floor_us`` (without the step), us of CPU per tick.
    """

    bound: float
    core_us: float
    position_core_us: float
    in_process: InProcess
    runs: dict[str, dict]
    split: LabSplit
    floor_us: float
    bare_floor_us: float

    def ceiling(self) -> float:
        """Ticks/s of a lockstep tick that costs one bare round trip plus the in-process tick."""
        return 1.0 / (1.0 / self.bound + self.in_process.tick_us * 1e-6)

    def tick_bound_us(self, transport_us: float) -> float:
        """Smallest in-process tick (us) whose controller keeps the lab's CPU at 2x it, with ``transport_us``.

        Over ROS the lab's CPU per tick is T + s C, with T the transport, C
        the controller's in-process CPU and s its slowdown over ROS (the
        split's controller over C). T + s C <= 2 C needs C >= T / (2 - s);
        the tick is the rest of the in-process tick (the simulator's step)
        plus C. Infinite when s >= 2.
        """
        slowdown = self.split.controller / self.in_process.controller_us
        if slowdown >= 2.0:
            return float("inf")
        rest = self.in_process.tick_us - self.in_process.controller_us
        return rest + transport_us / (2.0 - slowdown)


def measure(variants: dict[str, list[str]], repeats: int = REPEATS) -> list[Repetition]:
    """``repeats`` paired repetitions (see the module's text); ``variants``: row name -> launch arguments."""
    repetitions = []
    with ping_pong() as bound, tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            # In this order, back to back (keyword arguments are evaluated left to right).
            rate = bound()
            core = sim_core_row()
            repetition = Repetition(
                bound=rate,
                core_us=core["ours_us"],
                position_core_us=core["position_us"],
                in_process=InProcess.of(_in_process_run(Path(tmp) / f"in_process{i}")),
                runs={name: _ros_run(Path(tmp) / f"{name}{i}", extra) for name, extra in variants.items()},
                split=_split_run(Path(tmp) / f"split{i}"),
                floor_us=socket_floor.measure(repeats=3, step=True)["floor_us"],
                bare_floor_us=socket_floor.measure(repeats=3, step=False)["floor_us"],
            )
            repetitions.append(repetition)
    return repetitions


def _placement(summaries: list[dict]) -> str:
    """How the runs' pairs were placed (cpu:=auto's log lines)."""
    placed = [summary["placed_cpu"] for summary in summaries if summary["placed_cpu"] is not None]
    if not placed:
        return "the pair where the kernel put it"
    left = sum(summary["left_cpu"] for summary in summaries)
    cpus = ", ".join(str(cpu) for cpu in placed)
    return f"the pair on one CPU in {len(placed)} of {len(summaries)} runs (CPU {cpus}; left to other work: {left})"


def closed_loop_row(name: str, repetitions: list[Repetition], queued: float | None = None) -> dict:
    """The row of one closed-loop variant; its ratios are medians of the repetitions' own (module's text)."""
    runs = [repetition.runs[name] for repetition in repetitions]
    rates = [run["ticks"] / run["wall_time"] for run in runs]
    cpu = [run["cpu_time"] / run["ticks"] * 1e6 for run in runs]
    missed = max(run["missed_ticks"] for run in runs)
    bound = _median([repetition.bound for repetition in repetitions])
    ceiling = _median([repetition.ceiling() for repetition in repetitions])
    controller = _median([repetition.in_process.controller_us for repetition in repetitions])
    tick_us = _median([repetition.in_process.tick_us for repetition in repetitions])
    rate, lab_cpu = _median(rates), _median(cpu)
    row = {
        "name": name,
        "ours": _median([run["sim_time"] / run["wall_time"] for run in runs]),
        "baseline": bound,
        "ratio": _median([r / repetition.bound for r, repetition in zip(rates, repetitions)]),
        "p99_us": None,
        "n": len(runs),
        "rate": rate,
        "missed_ticks": missed,
        "lab_cpu_us": lab_cpu,
        "lab_cpu_ratio": _median([c / repetition.in_process.controller_us for c, repetition in zip(cpu, repetitions)]),
        "ceiling": ceiling,
        "ceiling_ratio": _median([r / repetition.ceiling() for r, repetition in zip(rates, repetitions)]),
    }
    parts = [
        f"{rate:,.0f} ticks/s vs ping-pong {bound:,.0f}/s",
        f"missed ticks {missed}",
        f"lab node CPU {lab_cpu:.0f} us per tick",
        _placement(runs),
    ]
    if queued:
        parts.append(f"{rate / queued:.2f} of rospy's queued ping-pong ({queued:,.0f}/s, transport_bound's run)")
    parts += [
        f"lab CPU / in-process controller tick ({controller:.0f} us CPU): {row['lab_cpu_ratio']:.2f}",
        # A lockstep tick over ROS needs at least one bare round trip plus the work of the tick itself,
        # which the in-process run measures without any transport.
        f"ceiling of a lockstep tick (round trip + in-process tick of {tick_us:.0f} us): {ceiling:,.0f}/s "
        f"({ceiling / bound:.2f} of the ping-pong); closed loop / ceiling {row['ceiling_ratio']:.2f}",
        f"ratios: medians of {len(runs)} paired repetitions",
    ]
    row["note"] = "; ".join(parts)
    return row


def in_process_row(repetitions: list[Repetition]) -> dict:
    """Exercise 2.3 in process; ``ratio`` is its wall tick over the core step of the same repetition (median)."""
    runs = [repetition.in_process for repetition in repetitions]
    tick_us = _median([run.tick_us for run in runs])
    core_us = _median([repetition.core_us for repetition in repetitions])
    position_core_us = _median([repetition.position_core_us for repetition in repetitions])
    position_ratio = _median([r.in_process.tick_us / r.position_core_us for r in repetitions])
    tick_bound = _median([r.tick_bound_us(r.split.transport) for r in repetitions])
    ratio_bound = _median([r.tick_bound_us(r.split.transport) / r.core_us for r in repetitions])
    floor_ratio_bound = _median([r.tick_bound_us(r.floor_us) / r.core_us for r in repetitions])
    return {
        "name": "in_process_rtf",
        "ours": _median([run.rtf for run in runs]),
        "baseline_us": core_us,
        "ratio": _median([repetition.in_process.tick_us / repetition.core_us for repetition in repetitions]),
        "p99_us": None,
        "n": len(runs),
        "tick_us": tick_us,
        "controller_cpu_us": _median([run.controller_us for run in runs]),
        "position_core_us": position_core_us,
        "position_ratio": position_ratio,
        "tick_bound_us": tick_bound,
        "ratio_bound": ratio_bound,
        "floor_ratio_bound": floor_ratio_bound,
        "note": f"exercise 2.3, in-process transport, simulated s per wall s; wall {tick_us:.0f} us and "
        f"CPU {_median([run.cpu_us for run in runs]):.0f} us per tick (controller and simulator), of which the "
        f"controller {_median([run.controller_us for run in runs]):.0f} us; ratio = wall tick / the core step "
        f"measured just before it (sim_core_rate's measurement, {core_us:.1f} us), median of "
        f"{len(runs)} paired repetitions; over the core step in exercise 2.3's position mode "
        f"({position_core_us:.1f} us, the same measurement): {position_ratio:.2f}; the smallest tick that keeps "
        f"the lab's CPU at 2x its controller (the module's text): {tick_bound:.0f} us, {ratio_bound:.2f}x the "
        f"core step with this transport, {floor_ratio_bound:.2f}x with a transport at its floor",
    }


def run(context: dict | None = None) -> list[dict]:
    """The closed-loop variants, the in-process run and the two ratio rows, from paired repetitions."""
    variants = {"closed_loop_rtf": [], "closed_loop_kernel": ["cpu:=none"], "closed_loop_plain": ["fast_path:=false"]}
    repetitions = measure(variants)
    queued = (context or {}).get("transport_bound", {}).get("queued_rate")
    fast, kernel, plain = (closed_loop_row(name, repetitions, queued) for name in variants)
    kernel["note"] = (
        f"placement left to the kernel (cpu:=none): {kernel['rate'] / fast['rate']:.2f}x the ticks/s and "
        f"{kernel['lab_cpu_us'] / fast['lab_cpu_us']:.2f}x the lab CPU of the default (cpu:=auto); " + kernel["note"]
    )
    in_process = in_process_row(repetitions)
    return [fast, kernel, plain, in_process, *ratio_rows(fast, plain, in_process), split_row(repetitions)]


def split_row(repetitions: list[Repetition]) -> dict:
    """The transport's CPU per tick over the controller's own code, both in the lab node over ROS (medians)."""
    splits = [repetition.split for repetition in repetitions]
    wait, send = _median([split.wait for split in splits]), _median([split.send for split in splits])
    transport, controller = _median([split.transport for split in splits]), _median([s.controller for s in splits])
    cold = _median([r.split.controller / r.in_process.controller_us for r in repetitions])
    floor = _median([repetition.floor_us for repetition in repetitions])
    bare = _median([repetition.bare_floor_us for repetition in repetitions])
    floor_ratio = _median([r.split.transport / r.floor_us for r in repetitions])
    return {
        "name": "lab_cpu_split",
        "ours_us": transport,
        "baseline_us": controller,
        "ratio": _median([split.transport / split.controller for split in splits]),
        "p99_us": None,
        "n": len(splits),
        "wait_us": wait,
        "send_us": send,
        "cold_ratio": cold,
        "floor_us": floor,
        "bare_floor_us": bare,
        "floor_ratio": floor_ratio,
        "note": f"the lab node's CPU per tick over ROS (lab_cpu_probe.py's counters, a run of its own per "
        f"repetition): waiting for and reading the state and the wrench {wait:.0f} us, sending /command "
        f"{send:.0f} us, the controller's own code {controller:.0f} us; ratio = transport / controller; the "
        f"controller's code over ROS takes {cold:.2f}x its in-process time (the same repetition's in-process "
        f"run): after each switch from the simulator's process it runs on cold caches; the transport's floor "
        f"(socket_floor.py: its three frames a tick, system calls alone, two processes on one CPU, a simulator "
        f"step between command and answer) {floor:.1f} us ({bare:.1f} us without the step), the transport "
        f"{floor_ratio:.2f}x it; medians of "
        f"{len(splits)} paired repetitions",
    }


def ratio_rows(fast: dict, plain: dict, in_process: dict) -> list[dict]:
    """The closed loop's two ratios as rows of their own: lab CPU over the controller's, rate over the ceiling."""
    controller = in_process["controller_cpu_us"]
    paired = f"medians of {fast['n']} paired repetitions"
    return [
        {
            "name": "lab_cpu_tick",
            "ours_us": fast["lab_cpu_us"],
            "baseline_us": controller,
            "ratio": fast["lab_cpu_ratio"],
            "p99_us": None,
            "n": fast["n"],
            "note": f"the lab node's CPU per tick over ROS (every thread) over the in-process controller's, "
            f"{paired}; fast path off: {plain['lab_cpu_us']:.0f} us ({plain['lab_cpu_ratio']:.2f})",
        },
        {
            "name": "closed_loop_ceiling",
            "ours": fast["rate"],
            "baseline": fast["ceiling"],
            "ratio": fast["ceiling_ratio"],
            "p99_us": None,
            "n": fast["n"],
            "note": f"closed-loop ticks/s over the lockstep ceiling, {paired}, {fast['missed_ticks']} missed ticks; "
            f"fast path off: {plain['rate']:,.0f}/s ({plain['ceiling_ratio']:.2f})",
        },
    ]


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
