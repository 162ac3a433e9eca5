"""Ctrl-C on the lab: the results of the run are written, complete, whatever the moment.

``roslaunch launch/L8_admittance.launch exercise:=2.3 record:=true`` (no
duration: until Ctrl-C) gets SIGINT during homing and during the exercise, at
moments defined in simulated time. Then: summary.json is valid JSON with the
run's figures, every plot it lists is a complete PNG, the bag is closed
(rosbag opens it, it holds /ur5/joint_states), no temporary file is left, and
the lab finished before roslaunch escalates to SIGTERM (15 s after SIGINT).

The first test stops the ROS loop in the middle of a tick, deterministically:
rospy runs its shutdown hooks inside the SIGINT handler, wherever the loop
is, and the next command must then be dropped, not raise.
"""
from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lab_tools import (
    LAB_LAUNCH,
    Q0,
    WAIT,
    assert_png,
    free_port,
    leftovers,
    read_summary,
    ros_env,
    roslaunch,
    wait_sim_time,
)

MID_TICK_SHUTDOWN = """
import time
import numpy as np
import rospy.core
from base_controllers.base_controller_fixed import BaseControllerFixed
from base_controllers.transports.robot_transport import TransportError

controller = BaseControllerFixed("ur5", transport="ros")
controller.loadModelAndPublishers()
rospy.core.signal_shutdown("SIGINT between two statements of a tick")
assert controller.is_shutdown(), "not shut down"
controller.send_des_jstate(controller.q_des, np.zeros(6), np.zeros(6))
start = time.monotonic()
try:
    controller.transport.wait_for_state(30.0)
except TransportError:
    pass
print(f"woke after {time.monotonic() - start:.3f} s")
controller.deregister_node()
"""


def test_shutdown_in_the_middle_of_a_tick_drops_the_command(tmp_path: Path) -> None:
    """The shutdown hook leaves the /command publisher usable: the tick's command is dropped, nothing raises."""
    env = ros_env(free_port(), tmp_path)
    result = subprocess.run([sys.executable, "-c", MID_TICK_SHUTDOWN], env=env, capture_output=True, text=True,
                            timeout=WAIT, check=False)
    assert result.returncode == 0, result.stderr[-3000:]
    woke = float(result.stdout.split()[-2])
    assert woke < 20.0, f"wait_for_state woke {woke} s after the shutdown"


class LongLog:
    """A log of ``rows`` ticks made from a short run's log repeated (``time`` kept increasing)."""

    def __init__(self, log, rows: int, dt: float) -> None:
        self._log, self._rows, self._dt = log, rows, dt

    def __len__(self) -> int:
        return self._rows

    def __contains__(self, name: str) -> bool:
        return name in self._log

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return np.arange(self._rows) * self._dt
        values = self._log[name]
        return np.resize(values, (self._rows, *values.shape[1:]))


def test_plots_of_a_long_run_draw_a_bounded_number_of_samples(tmp_path: Path, monkeypatch) -> None:
    """Writing the results of a long run costs what a 20 s run costs: at most PLOT_SAMPLES points per line.

    Plotting time grows with the samples drawn: in full, a 12-minute run took
    15.4 s to write, past roslaunch's SIGINT-to-SIGTERM delay.
    """
    import matplotlib.axes

    from lab_exercises.L8_admittance import PLOT_SAMPLES, LabAdmittanceController, load_parameters

    values = {"exercise": "2.3", "duration": 0.3, "results_dir": str(tmp_path)}
    lab, robot = load_parameters(values.get, set(values))
    controller = LabAdmittanceController(lab, robot, "in_process", {"q_init": Q0.copy()})
    controller.startSimulator("tavolo", use_torque_control=False)
    controller.loadModelAndPublishers()
    summary = controller.run()
    controller.deregister_node()
    controller.log = LongLog(controller.log, 10 * PLOT_SAMPLES, controller.dt)
    drawn: list[int] = []
    plot = matplotlib.axes.Axes.plot

    def counting_plot(self, *args, **kwargs):
        drawn.append(len(np.atleast_1d(args[0])))
        return plot(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "plot", counting_plot)
    started = time.monotonic()
    controller.writeResults(summary)
    elapsed = time.monotonic() - started
    assert drawn and max(drawn) <= PLOT_SAMPLES, f"a plot drew {max(drawn)} samples"
    saved = read_summary(tmp_path)
    assert len(saved["plots"]) >= 6
    for name in saved["plots"]:
        assert_png(tmp_path / name)
    assert not leftovers(tmp_path), leftovers(tmp_path)
    print(f"results of a {10 * PLOT_SAMPLES}-tick run written in {elapsed:.1f} s")


def _interrupted_run(tmp_path: Path, sim_time: float, arguments: dict[str, str]) -> tuple[Path, dict, str, float]:
    """Run the lab (2.3, record) until /clock reaches ``sim_time``, Ctrl-C it; results, summary, output, stop time."""
    port = free_port()
    env = ros_env(port, tmp_path / "ros_home")
    results = tmp_path / "results"
    launch = roslaunch(LAB_LAUNCH, {"exercise": "2.3", "record": "true", "results_dir": str(results), **arguments},
                       env, tmp_path / "roslaunch.log", port=port)
    try:
        wait_sim_time(env, sim_time)
        interrupted = time.monotonic()
        launch.interrupt()
        launch.wait(WAIT)
        stop_time = time.monotonic() - interrupted
    finally:
        launch.stop()
    output = launch.output()
    assert "escalating to SIGTERM" not in output and "required SIGKILL" not in output, output[-5000:]
    written = re.search(r"results written to \S+ in ([0-9.]+) s", output)
    assert written, f"the lab did not report its results:\n{output[-5000:]}"
    print(f"results written in {written.group(1)} s; roslaunch ended {stop_time:.1f} s after SIGINT")
    return results, read_summary(results), output, stop_time


def _check_complete(results: Path, summary: dict, sim_time: float) -> None:
    """summary.json, its plots and the bag are complete; nothing half-written is left."""
    import rosbag

    for key in ("exercise", "sim_time", "ticks", "missed_ticks"):
        assert key in summary, f"summary.json lacks {key}"
    assert summary["exercise"] == "2.3"
    assert summary["sim_time"] >= sim_time - 0.01, summary["sim_time"]
    assert summary["ticks"] > 0 and summary["missed_ticks"] >= 0
    assert summary["error"] is None, summary["error"]
    assert len(summary["plots"]) >= 6, summary["plots"]
    for name in summary["plots"]:
        assert_png(results / name)
    assert not leftovers(results), f"left behind: {leftovers(results)}"
    bag_file = results / "L8.bag"
    assert bag_file.exists(), sorted(p.name for p in results.iterdir())
    with rosbag.Bag(str(bag_file)) as bag:
        states = bag.get_message_count(topic_filters=["/ur5/joint_states"])
        commands = bag.get_message_count(topic_filters=["/command"])
        last = None
        for _, msg, _ in bag.read_messages(topics=["/ur5/joint_states"]):
            last = msg
    assert states > 100 and commands > 100, f"bag: {states} joint states, {commands} commands"
    assert last is not None and last.header.stamp.to_sec() >= sim_time - 0.01


@pytest.mark.parametrize("moment", ["homing", "exercise"])
def test_ctrl_c_writes_complete_results(tmp_path: Path, moment: str) -> None:
    """SIGINT at 1 s of a slow homing (0.1 rad/s), or at 4 s during the push of 2.3: results complete."""
    if moment == "homing":
        sim_time, arguments = 1.0, {"homing_velocity": "0.1"}
    else:
        sim_time, arguments = 4.0, {"push_time": "1.0"}
    results, summary, _output, _stop_time = _interrupted_run(tmp_path, sim_time, arguments)
    _check_complete(results, summary, sim_time)
    home_error = float(np.max(np.abs(np.array(summary["final_q"]) - Q0)))
    if moment == "homing":
        # 0.5 rad of shoulder pan at 0.1 rad/s: 5 s of homing, stopped at about 1 s.
        assert home_error > 0.2, f"the arm was already home ({home_error:.3f} rad): not interrupted while homing"
    else:
        assert home_error < 0.1, f"{home_error:.3f} rad from q_0: not interrupted during the exercise"
        assert summary["exercise_start"] > 0.5
        assert len(summary["admittance_shift"]) == 3 and summary["contact_force"][2] > 25.0, summary
    print(f"Ctrl-C during {moment}: sim_time {summary['sim_time']:.3f} s, {summary['ticks']} ticks")
