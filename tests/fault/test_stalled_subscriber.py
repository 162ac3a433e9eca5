"""A subscriber that stops reading costs the lockstep loop nothing: it loses messages, the run goes on.

Exercise 2.3 over ROS (``roslaunch launch/L8_admittance.launch``, lockstep,
``max_rtf:=0``) with one more node subscribed to ``/ur5/joint_states`` (the
simulator writes it) and ``/command`` (the lab writes it), as a
``rostopic echo`` in a terminal would be. That node is stopped (SIGSTOP)
once it receives both, as a paused terminal stops an echo, and continued
(SIGCONT) once both writers have said it is not reading.

Before the writers stopped waiting for such a subscriber, rospy's
``sendall`` blocked the simulator once about 4 MB of joint states had piled
up (about 14 s of simulated time), and the lab ended with "no joint state
for 5 s". Now the run ends normally, 0 missed ticks, every tick of the
exercise, and the stopped node, continued, gets the later messages whole:
its newest joint state is the run's last, no stamp goes backwards.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

from lab_tools import HERE, LAB_LAUNCH, WAIT, Process, free_port, read_summary, ros_env, roslaunch, wait_for

#: Bytes of one /command frame (no joint names) and commands per simulated s.
COMMAND_FRAME = 180
COMMAND_RATE = 1000.0


def _send_buffer_max() -> int:
    """The most a TCP socket's send buffer grows to here (``net.ipv4.tcp_wmem``'s third value), bytes."""
    try:
        return int(Path("/proc/sys/net/ipv4/tcp_wmem").read_text().split()[2])
    except (OSError, IndexError, ValueError):
        return 4 * 1024 * 1024


#: Simulated s of exercise: two and a half times what fills the stopped node's send buffer with commands (the
#: smallest frames), 23 s with Linux's default 4 MB.
DURATION = max(60.0, 2.5 * _send_buffer_max() / COMMAND_FRAME / COMMAND_RATE)
#: Wall time allowed for the launch, s (generous: shared, loaded machine).
RUN_TIMEOUT = 600.0
TOPICS = ("/ur5/joint_states", "/command")


def _not_reading(output: str, topic: str) -> bool:
    return f"{topic}: /stalled_subscriber" in output and "is not reading" in output


def test_a_subscriber_that_stops_reading_does_not_stop_the_loop(tmp_path: Path) -> None:
    port = free_port()
    env = ros_env(port, tmp_path / "ros_home")
    results = tmp_path / "results"
    arguments = {"exercise": "2.3", "duration": DURATION, "max_rtf": 0, "results_dir": results}
    # Started first (rospy waits for the master): it connects as the topics appear, however slow the machine,
    # and is stopped with the whole run ahead.
    subscriber = Process([sys.executable, str(HERE / "stalled_subscriber.py"), *TOPICS], env, tmp_path / "sub.log")
    launch = roslaunch(LAB_LAUNCH, arguments, env, tmp_path / "roslaunch.log", port=port)
    try:
        wait_for(lambda: "receiving" in subscriber.output(), WAIT, "the subscriber received both topics")
        os.kill(subscriber.pid, signal.SIGSTOP)
        try:
            wait_for(
                lambda: (
                    launch.popen.poll() is not None or all(_not_reading(launch.output(), topic) for topic in TOPICS)
                ),
                RUN_TIMEOUT,
                "both writers saying the stopped subscriber is not reading (or the launch ending)",
                period=0.5,
            )
        finally:
            os.kill(subscriber.pid, signal.SIGCONT)
        code = launch.wait(RUN_TIMEOUT)
    finally:
        launch.stop()
        subscriber.stop()
    output = launch.output()
    assert code == 0, output[-5000:]
    summary = read_summary(results)
    assert summary["error"] is None and summary["missed_ticks"] == 0, output[-5000:]
    assert summary["sim_time"] >= DURATION
    assert "REQUIRED process" not in output
    assert all(_not_reading(output, topic) for topic in TOPICS), output[-5000:]
    report = json.loads(subscriber.output().strip().splitlines()[-1])
    for topic in TOPICS:
        assert report[topic]["backwards"] == 0, report
        # The last joint state of the run is stamped at the end of the simulated time, and the last command answers it.
        assert report[topic]["newest"] >= summary["sim_time"] - 0.01, (topic, report, summary["sim_time"])
