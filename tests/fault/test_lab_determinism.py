"""Lockstep runs are deterministic whatever the load, and a normal end is quiet.

Exercise 2.3 over ROS (``roslaunch launch/L8_admittance.launch``, as a
student runs it, plus a node recording every ``/ur5/joint_states``), in
position and in torque mode, twice each:

- undisturbed;
- disturbed: two CPU-bound processes run beside the launch (on a 2-core
  machine), and the lab node is stopped (SIGSTOP) for 3 s of wall time
  during the push, then continued (SIGCONT): the simulator waits for its
  command (it says so in its log) instead of stepping on.

Each run: 0 missed ticks, one joint state every 1 ms of simulated time, and
the disturbed run's measured joint positions identical, bit for bit and
stamp for stamp, to the undisturbed run's. In position mode once more with
``fast_path:=false`` (both nodes on genpy's messages and rospy's threads):
the same joint states as the undisturbed run (the default fast path), bit
for bit. Each launch ends by itself with exit status 0, prints
the normalised results folder and the headline figures, and shows neither
roslaunch's "REQUIRED process has died" banner nor any warning.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import xmlrpc.client
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import rosgraph
from lab_tools import (
    LAB_LAUNCH,
    Process,
    free_port,
    read_summary,
    ros_env,
    roslaunch,
    sim_time_reached,
    wait_for,
    watch_sim_time,
)

#: The run: short, the push early (the exercise starts after about 0.9 s of homing).
EXERCISE = {"exercise": "2.3", "duration": 2.5, "push_time": 0.5, "push_duration": 1.0}
#: Simulated time at which the lab is stopped: inside the push, s.
STOP_AT = 1.6
#: Wall time the lab stays stopped, s.
STOP_FOR = 3.0
#: Wall time allowed for one launch, s (generous: shared, loaded machine).
RUN_TIMEOUT = 480.0
DT_NS = 1_000_000

WRAPPER = """<launch>
  <arg name="control_type"/>
  <arg name="results_dir"/>
  <arg name="fast_path" default="true"/>
  <include file="{lab_launch}">
    <arg name="control_type" value="$(arg control_type)"/>
    <arg name="results_dir" value="$(arg results_dir)"/>
    <arg name="fast_path" value="$(arg fast_path)"/>
{exercise_args}
  </include>
  <node name="joint_state_recorder" pkg="l8_tests" type="joint_state_recorder.py" args="{output}"/>
</launch>
"""


class Run:
    """One launch: its output, summary and recorded joint states (stamps in ns, positions in rad)."""

    def __init__(self, output: str, summary: dict, stamps: np.ndarray, positions: np.ndarray) -> None:
        self.output = output
        self.summary = summary
        self.stamps = stamps
        self.positions = positions


def lab_pid(env: dict[str, str]) -> int:
    """Process id of the lab node, from its own XML-RPC server."""
    master = rosgraph.Master("/determinism_test", master_uri=env["ROS_MASTER_URI"])
    uri: list[str] = []

    def registered() -> bool:
        try:
            uri.append(master.lookupNode("/L8_admittance"))
        except (rosgraph.MasterError, OSError):
            return False
        return True

    wait_for(registered, RUN_TIMEOUT, "the lab node registered")
    _code, _message, pid = xmlrpc.client.ServerProxy(uri[-1]).getPid("/determinism_test")
    return int(pid)


def stop_the_lab_during_the_push(env: dict[str, str], _launch: Process) -> None:
    # Watching /clock from the start: a fast lab reaches STOP_AT soon after it registers.
    watch = watch_sim_time(env, STOP_AT)
    pid = lab_pid(env)
    sim_time_reached(watch, STOP_AT)
    os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(STOP_FOR)
    finally:
        os.kill(pid, signal.SIGCONT)


def run_lab(
    folder: Path,
    control_type: str,
    disturb: Callable[[dict[str, str], Process], None] | None = None,
    fast_path: bool = True,
) -> Run:
    """Launch the exercise with the recorder, disturb it, wait for its end; the run."""
    folder.mkdir(parents=True)
    recording = folder / "joint_states.npz"
    exercise_args = "\n".join(f'    <arg name="{k}" value="{v}"/>' for k, v in EXERCISE.items())
    launch = folder / "determinism.launch"
    launch.write_text(WRAPPER.format(lab_launch=LAB_LAUNCH, exercise_args=exercise_args, output=recording))
    port = free_port()
    env = ros_env(port, folder / "ros_home")
    results = folder / "results" / ".." / "results"
    process = roslaunch(
        launch,
        {"control_type": control_type, "results_dir": results, "fast_path": str(fast_path).lower()},
        env,
        folder / "roslaunch.log",
        port=port,
    )
    try:
        if disturb is not None:
            disturb(env, process)
        code = process.wait(RUN_TIMEOUT)
    finally:
        process.stop()
    output = process.output()
    assert code == 0, f"roslaunch exited {code}:\n{output[-5000:]}"
    data = np.load(recording)
    return Run(output, read_summary(folder / "results"), data["stamp_ns"], data["position"])


def busy_processes(count: int = 2) -> list[subprocess.Popen]:
    """``count`` CPU-bound processes (a Python busy loop each), in their own sessions."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True) for _ in range(count)]


def check_run(run: Run, folder: Path) -> None:
    """0 missed ticks, a state every 1 ms, a quiet normal end with the headline figures."""
    assert run.summary["missed_ticks"] == 0
    assert run.summary["error"] is None
    stamps = np.unique(run.stamps)
    assert set(np.diff(stamps).tolist()) == {DT_NS}, "one joint state per 1 ms step, none skipped"
    assert "REQUIRED process" not in run.output, run.output[-5000:]
    assert "[WARN]" not in run.output and "[ERROR]" not in run.output, run.output[-5000:]
    assert f"results: {(folder / 'results').resolve()}\n" in run.output, run.output[-3000:]
    assert f"results written to {(folder / 'results').resolve()} in" in run.output, run.output[-3000:]
    assert "2.3: over the last second of the push: contact force" in run.output
    assert "0 missed" in run.output


def positions_by_stamp(run: Run) -> dict[int, np.ndarray]:
    return {int(stamp): row for stamp, row in zip(run.stamps, run.positions)}


def assert_identical(reference: Run, other: Run, label: str) -> int:
    """The same joint positions, bit for bit, at every stamp both recorders saw; the number of states compared."""
    ours, theirs = positions_by_stamp(reference), positions_by_stamp(other)
    common = sorted(set(ours) & set(theirs))
    assert common and max(ours) == max(theirs), f"{label}: the runs end at {max(ours)} and {max(theirs)} ns"
    assert len(common) >= 0.9 * len(ours), f"{label}: only {len(common)} of {len(ours)} states in common"
    differ = [stamp for stamp in common if not np.array_equal(ours[stamp], theirs[stamp])]
    assert not differ, (
        f"{label}: {len(differ)} of {len(common)} states differ, first at {differ[0] / 1e9} s: "
        f"{ours[differ[0]].tolist()} vs {theirs[differ[0]].tolist()}"
    )
    return len(common)


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Run]:
    """The undisturbed run of a control type (fast path), made once for the module's tests."""
    runs: dict[str, Run] = {}

    def run(control_type: str) -> Run:
        if control_type not in runs:
            folder = tmp_path_factory.mktemp(f"undisturbed_{control_type}")
            runs[control_type] = run_lab(folder / "run", control_type)
            check_run(runs[control_type], folder / "run")
        return runs[control_type]

    return run


@pytest.mark.parametrize("control_type", ["position", "torque"])
def test_the_lab_stopped_among_busy_processes_gives_the_undisturbed_run_bit_for_bit(
    control_type: str, tmp_path: Path, undisturbed: Callable[[str], Run]
) -> None:
    reference = undisturbed(control_type)
    busy = busy_processes()
    try:
        disturbed = run_lab(tmp_path / "disturbed", control_type, stop_the_lab_during_the_push)
    finally:
        for process in busy:
            process.kill()
            process.wait(10)
    check_run(disturbed, tmp_path / "disturbed")
    assert "lockstep: waiting for the controller's command of step" in disturbed.output, disturbed.output[-5000:]
    compared = assert_identical(reference, disturbed, "disturbed")
    print(
        f"{control_type}: {compared} joint states identical bit for bit; ticks {reference.summary['ticks']}, "
        f"wall time undisturbed {reference.summary['wall_time']:.1f} s, disturbed {disturbed.summary['wall_time']:.1f} s"
    )


def test_the_simulator_steps_the_same_on_its_plain_path_bit_for_bit(
    tmp_path: Path, undisturbed: Callable[[str], Run]
) -> None:
    """The simulator node's fast path (wire format, /command read off its socket) against genpy and rospy's threads.

    The lab and the simulator both on ``fast_path:=false``: the same joint
    states as the default run, bit for bit and stamp for stamp.
    """
    fast = undisturbed("position")
    plain = run_lab(tmp_path / "plain", "position", fast_path=False)
    check_run(plain, tmp_path / "plain")
    direct = "/command: read off its socket by its receiving thread (fast path)"
    assert direct in fast.output and direct not in plain.output, plain.output[-5000:]
    compared = assert_identical(fast, plain, "plain path")
    assert compared == len(positions_by_stamp(fast)) == len(positions_by_stamp(plain))
    print(f"plain path: {compared} joint states identical bit for bit")
