#!/usr/bin/env python3
"""rostest node: the lab restarted against a running simulator starts from the measured state.

The suite runs the simulator alone. This node launches the lab with
``sim:=false`` (exercise 1.5), SIGKILLs the lab node mid-motion (no Ctrl-C,
no clean-up: a crash), then launches it again with ``sim:=false``. From
/command and /ur5/joint_states it checks that the second run's first command
is the measured position of the joint state it answers (same stamp), that
its commands never step faster than the joint speed limit, and that no joint
ever moves faster than 3.15 rad/s (measured) across the kill and the restart.

Private parameters: ``results_dir`` (two runs below it), ``exercise``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
import unittest
import xmlrpc.client
from pathlib import Path

import numpy as np
import rosgraph
import rospy
import rostest
from sensor_msgs.msg import JointState
from sim_client import TopicRecorder

from base_controllers.utils.robot_model import repository_root

NAMES = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
SPEED_LIMIT = 3.15
DT = 0.001
#: Wall time allowed for a launch to start, a run to end, s (generous: shared machine).
WAIT = 240.0
#: Kill the first run this long (sim s) after its first command: homing (~0.9 s) done, 1.5 under way.
KILL_AFTER = 3.5


STATES = "/ur5/joint_states"
COMMANDS = "/command"


def _sample(msg: JointState) -> tuple[float, np.ndarray, np.ndarray]:
    """(stamp s, positions rad, velocities rad/s) in NAMES order."""

    def ordered(values) -> np.ndarray:
        if not msg.name:
            return np.asarray(values, dtype=float)
        return np.array([values[list(msg.name).index(n)] for n in NAMES], dtype=float)

    return msg.header.stamp.to_sec(), ordered(msg.position), ordered(msg.velocity)


def _launch(results: Path, exercise: str, extra: dict[str, str], log: Path) -> subprocess.Popen:
    launch_file = repository_root() / "launch" / "L8_admittance.launch"
    args = {"sim": "false", "exercise": exercise, "results_dir": str(results), **extra}
    command = ["roslaunch", str(launch_file), *[f"{k}:={v}" for k, v in args.items()]]
    return subprocess.Popen(command, stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)


def _lab_pid() -> int:
    """Process id of the running /L8_admittance node (asked through its XML-RPC API)."""
    uri = rosgraph.Master(rospy.get_name()).lookupNode("/L8_admittance")
    code, message, pid = xmlrpc.client.ServerProxy(uri).getPid(rospy.get_name())
    if code != 1:
        raise AssertionError(f"getPid of /L8_admittance failed: {message}")
    return int(pid)


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(20.0)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(10.0)


class RestartCheck(unittest.TestCase):
    def test_restart_after_sigkill_starts_from_the_measured_state(self) -> None:
        results = Path(rospy.get_param("~results_dir"))
        exercise = str(rospy.get_param("~exercise", "1.5"))
        results.mkdir(parents=True, exist_ok=True)
        streams = TopicRecorder({STATES: _sample, COMMANDS: _sample})
        streams.wait(lambda r: len(r[STATES]) > 0, "no joint state from the simulator", WAIT)

        first = _launch(results / "run1", exercise, {}, results / "run1.log")
        try:
            streams.wait(lambda r: len(r[COMMANDS]) > 0, "the first run sent no /command", WAIT)
            t_first = streams.snapshot(COMMANDS)[0][0]
            streams.wait(
                lambda r: r[STATES][-1][0] >= t_first + KILL_AFTER, "the first run did not get to mid-motion", WAIT
            )
            os.kill(_lab_pid(), signal.SIGKILL)
            last = streams.snapshot(STATES)[-1]
            killed_at = last[0]
            moving = float(np.max(np.abs(last[2])))
            first.wait(WAIT)  # the lab node is required: its death ends the first launch
        finally:
            _stop(first)
        self.assertGreater(moving, 0.05, f"the arm was not moving when the lab was killed ({moving:.3f} rad/s)")
        n_commands_1 = len(streams.snapshot(COMMANDS))

        second = _launch(results / "run2", exercise, {"duration": "1.0"}, results / "run2.log")
        try:
            summary_file = results / "run2" / "summary.json"
            deadline = time.monotonic() + WAIT
            while second.poll() is None and time.monotonic() < deadline:
                time.sleep(0.2)
            self.assertIsNotNone(second.poll(), "the second run did not end")
        finally:
            _stop(second)
        summary = json.loads(summary_file.read_text())
        self.assertIsNone(summary["error"], summary["error"])
        time.sleep(0.5)
        states, commands = streams.snapshot(STATES), streams.snapshot(COMMANDS)
        self.check(states, commands[n_commands_1:], killed_at)

    def check(self, states: list, commands: list, killed_at: float) -> None:
        self.assertGreater(len(commands), 500, "the second run sent too few commands")
        by_stamp = {round(t, 6): q for t, q, _ in states}
        t0, q_cmd0, _ = commands[0]
        self.assertGreater(t0, killed_at, "the second run's first command answers a state of the first run")
        self.assertIn(round(t0, 6), by_stamp, f"no joint state stamped {t0} for the first command")
        jump = float(np.max(np.abs(q_cmd0 - by_stamp[round(t0, 6)])))
        self.assertLess(jump, 1e-3, f"the first command is {jump:.4f} rad away from the measured q")
        q_cmd = np.array([q for _, q, _ in commands])
        qd_cmd = np.array([qd for _, _, qd in commands])
        step_speed = float(np.max(np.abs(np.diff(q_cmd, axis=0)))) / DT
        self.assertLessEqual(step_speed, SPEED_LIMIT, f"a command stepped at {step_speed:.2f} rad/s")
        self.assertLessEqual(float(np.max(np.abs(qd_cmd))), SPEED_LIMIT)
        qd = np.array([v for _, _, v in states])
        self.assertTrue(np.all(np.isfinite(qd)))
        peak = float(np.max(np.abs(qd)))
        self.assertLessEqual(peak, SPEED_LIMIT, f"a joint moved at {peak:.2f} rad/s")
        rospy.loginfo(
            f"restart: first command {jump:.2e} rad from the measured q, command steps <= "
            f"{step_speed:.3f} rad/s, measured joint speeds <= {peak:.3f} rad/s"
        )


if __name__ == "__main__":
    rospy.init_node("lab_restart_checker")
    rostest.rosrun("l8_tests", "lab_restart_checker", RestartCheck)
