"""Ctrl-C on the lab: the results of the run are written, complete, whatever the moment.

``roslaunch launch/L8_admittance.launch exercise:=2.3 record:=true`` (no
duration: until Ctrl-C) gets SIGINT during homing and during the exercise, at
moments defined in simulated time. Then: summary.json is valid JSON with the
run's figures, the logged signals are complete, every plot the summary lists
is a complete PNG, the bag is closed (rosbag opens it, it holds
/ur5/joint_states), no temporary file is left. roslaunch sends SIGTERM 15 s
after SIGINT (SIGKILL 2 s later): the record is written first, and a SIGTERM
during the plots (sent here on purpose during the exercise run, and on a
busy machine by roslaunch) ends them with the plots complete so far listed.
Nothing here depends on how fast the machine is.

The first test stops the ROS loop in the middle of a tick, deterministically:
rospy runs its shutdown hooks inside the SIGINT handler, wherever the loop
is, and the next command must then be dropped, not raise.
"""

from __future__ import annotations

import os
import re
import signal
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
    node_pid,
    read_summary,
    ros_env,
    roslaunch,
    wait_for,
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
    result = subprocess.run(
        [sys.executable, "-c", MID_TICK_SHUTDOWN], env=env, capture_output=True, text=True, timeout=WAIT, check=False
    )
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

    def names(self) -> list[str]:
        return self._log.names()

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
    controller.writePlots(summary, controller.writeResults(summary))
    elapsed = time.monotonic() - started
    assert drawn and max(drawn) <= PLOT_SAMPLES, f"a plot drew {max(drawn)} samples"
    saved = read_summary(tmp_path)
    assert len(saved["plots"]) >= 6
    for name in saved["plots"]:
        assert_png(tmp_path / name)
    assert not leftovers(tmp_path), leftovers(tmp_path)
    print(f"results of a {10 * PLOT_SAMPLES}-tick run written in {elapsed:.1f} s")


def _short_run(tmp_path: Path):
    """A 0.3 s run of 2.3 in process, its results written without the plots: (controller, summary, folder)."""
    from lab_exercises.L8_admittance import LabAdmittanceController, load_parameters

    values = {"exercise": "2.3", "duration": 0.3, "results_dir": str(tmp_path)}
    lab, robot = load_parameters(values.get, set(values))
    controller = LabAdmittanceController(lab, robot, "in_process", {"q_init": Q0.copy()})
    controller.startSimulator("tavolo", use_torque_control=False)
    controller.loadModelAndPublishers()
    controller.writePlots = lambda summary, folder, sigterm: []  # run() writes the record only
    summary = controller.run()
    controller.deregister_node()
    del controller.writePlots
    return controller, summary, tmp_path


def _swallowing_sigint(signum: int, frame) -> None:
    """As rospy's SIGINT handler in a node: its shutdown, then Python's handler with the KeyboardInterrupt swallowed."""
    try:
        signal.default_int_handler(signum, frame)
    except KeyboardInterrupt:
        pass


@pytest.mark.parametrize(
    ("signum", "sigint_handler"),
    [
        (signal.SIGTERM, signal.default_int_handler),
        (signal.SIGINT, signal.default_int_handler),
        (signal.SIGINT, _swallowing_sigint),
    ],
    ids=["SIGTERM", "second Ctrl-C", "second Ctrl-C under rospy's handler"],
)
def test_a_signal_during_the_plots_keeps_the_record_and_the_plots_done(
    tmp_path: Path, monkeypatch, signum, sigint_handler
) -> None:
    """The signal arrives while the second plot is drawn (sent by the plot itself: the same moment every time).

    The record written before the plots is complete, the first plot is
    listed and whole, the second left no file, the others were not started.
    The SIGINT handler in force is set by the test (a worker's may be any
    earlier test's): Python's own, or one that swallows KeyboardInterrupt as
    rospy's does in the lab node.
    """
    import lab_exercises.L8_plots as plots

    previous = signal.signal(signal.SIGINT, sigint_handler)
    try:
        _signal_during_the_plots(tmp_path, monkeypatch, signum, plots)
        assert signal.getsignal(signal.SIGINT) is sigint_handler, "the SIGINT handler of the plots stays in force"
    finally:
        signal.signal(signal.SIGINT, previous)


def _signal_during_the_plots(tmp_path: Path, monkeypatch, signum: int, plots) -> None:
    controller, summary, folder = _short_run(tmp_path)
    ticks = len(controller.log)
    draw = plots.plotJoint
    calls: list[str] = []

    def signalled_plot(*args, **kwargs):
        calls.append(args[0])
        if len(calls) == 2:
            os.kill(os.getpid(), signum)
        return draw(*args, **kwargs)

    monkeypatch.setattr(plots, "plotJoint", signalled_plot)
    from base_controllers.utils.results import SigtermWatch

    with SigtermWatch() as sigterm:
        listed = controller.writePlots(summary, folder, sigterm)
    assert listed == ["joint_position.png"], listed
    assert read_summary(folder)["plots"] == listed
    assert_png(folder / "joint_position.png")
    assert not (folder / "joint_velocity.png").exists()
    assert len(calls) == 2, f"plots went on after the signal: {calls}"
    assert not leftovers(folder), leftovers(folder)
    saved = read_summary(folder)
    assert saved["ticks"] == summary["ticks"] and saved["error"] is None
    with np.load(folder / saved["signals"]) as signals:
        assert signals["q"].shape == (ticks, 6) and np.array_equal(signals["q"], controller.log["q"])
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL, "the SIGTERM handler of the plots stays in force"


def _interrupted_run(
    tmp_path: Path, sim_time: float, arguments: dict[str, str], terminate_plots: bool
) -> tuple[Path, dict, str, float]:
    """Run the lab (2.3, record) until /clock reaches ``sim_time``, Ctrl-C it; results, summary, output, stop time.

    ``terminate_plots``: SIGTERM to the lab node once it reported its record (during its plots, unless
    they are already done), as roslaunch does when the plots outlast its 15 s.
    """
    port = free_port()
    env = ros_env(port, tmp_path / "ros_home")
    results = tmp_path / "results"
    launch = roslaunch(
        LAB_LAUNCH,
        {"exercise": "2.3", "record": "true", "results_dir": str(results), **arguments},
        env,
        tmp_path / "roslaunch.log",
        port=port,
    )
    try:
        wait_sim_time(env, sim_time)
        lab = node_pid(env, "/L8_admittance")
        interrupted = time.monotonic()
        launch.interrupt()
        if terminate_plots:
            wait_for(
                lambda: "results written to" in launch.output() or launch.popen.poll() is not None,
                WAIT,
                "the lab's record after Ctrl-C",
                period=0.02,
            )
            try:
                os.kill(lab, signal.SIGTERM)
            except ProcessLookupError:
                pass  # the plots were done already
        launch.wait(WAIT)
        stop_time = time.monotonic() - interrupted
    finally:
        launch.stop()
    output = launch.output()
    written = re.search(r"results written to \S+ in ([0-9.]+) s", output)
    assert written, f"the lab did not report its results:\n{output[-5000:]}"
    print(f"record written in {written.group(1)} s; roslaunch ended {stop_time:.1f} s after SIGINT")
    return results, read_summary(results), output, stop_time


def _check_complete(results: Path, summary: dict, sim_time: float, all_plots: bool) -> None:
    """summary.json, the signals, the plots listed and the bag are complete; nothing half-written is left.

    ``all_plots``: every plot of 2.3 must be there (no SIGTERM came).
    """
    import rosbag

    for key in ("exercise", "sim_time", "ticks", "missed_ticks"):
        assert key in summary, f"summary.json lacks {key}"
    assert summary["exercise"] == "2.3"
    assert summary["sim_time"] >= sim_time - 0.01, summary["sim_time"]
    assert summary["ticks"] > 0 and summary["missed_ticks"] >= 0
    assert summary["error"] is None, summary["error"]
    if all_plots:
        assert len(summary["plots"]) >= 6, summary["plots"]
    for name in summary["plots"]:
        assert_png(results / name)
    with np.load(results / summary["signals"]) as signals:
        assert signals["time"].shape[0] >= summary["ticks"], (signals["time"].shape, summary["ticks"])
        assert signals["time"][-1] - summary["start_time"] >= sim_time - 0.01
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
    """SIGINT at 1 s of a slow homing (0.02 rad/s), or at 4 s during the push of 2.3 and SIGTERM at the plots.

    The results are complete: the record always, the plots listed always,
    all the plots unless a SIGTERM came (sent here, or roslaunch's).
    """
    if moment == "homing":
        sim_time, arguments = 1.0, {"homing_velocity": "0.02"}
    else:
        sim_time, arguments = 4.0, {"push_time": "1.0"}
    terminate = moment == "exercise"
    results, summary, output, _stop_time = _interrupted_run(tmp_path, sim_time, arguments, terminate)
    _check_complete(results, summary, sim_time, all_plots=not terminate and "escalating to SIGTERM" not in output)
    home_error = float(np.max(np.abs(np.array(summary["final_q"]) - Q0)))
    if moment == "homing":
        # 0.5 rad of shoulder pan at 0.02 rad/s: 25 s of homing, stopped at about 1 s (a few s later when the
        # loop runs at a few times real time: the SIGINT takes a moment of wall time to come).
        assert home_error > 0.2, f"the arm was already home ({home_error:.3f} rad): not interrupted while homing"
    else:
        assert home_error < 0.1, f"{home_error:.3f} rad from q_0: not interrupted during the exercise"
        assert summary["exercise_start"] > 0.5
        assert len(summary["admittance_shift"]) == 3 and summary["contact_force"][2] > 25.0, summary
    print(f"Ctrl-C during {moment}: sim_time {summary['sim_time']:.3f} s, {summary['ticks']} ticks")


def test_a_sigterm_before_the_plots_skips_them(tmp_path: Path) -> None:
    """SIGTERM noted while the record was written (roslaunch's, on a busy machine): no plot is started."""
    from base_controllers.utils.results import SigtermWatch

    controller, summary, folder = _short_run(tmp_path)
    with SigtermWatch() as sigterm:
        os.kill(os.getpid(), signal.SIGTERM)
        listed = controller.writePlots(summary, folder, sigterm)
    assert sigterm.received and listed == [] and read_summary(folder)["plots"] == []
    assert not list(folder.glob("*.png")) and not leftovers(folder)
