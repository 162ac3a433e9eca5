#!/usr/bin/env python3
"""rostest node: bad lab configuration is refused at start-up, naming the value, and nothing moves.

The suite runs the simulator alone (the arm held at its initial q). This node
starts the lab with bad values, two ways:

* ``roslaunch launch/L8_admittance.launch <name>:=<bad>`` (the lab launch with
  its own simulator): roslaunch exits non-zero with the message, before any
  node starts (no process launched, no parameter of the lab uploaded, the
  running simulator untouched);
* ``rosrun robot_control L8_admittance.py _<name>:=<bad>`` against the running
  simulator, unknown names included: exit code 2 and the message.

Meanwhile no /command reaches the simulator and the measured joint positions
do not change.
"""

from __future__ import annotations

import subprocess
import threading
import time
import unittest

import numpy as np
import rosgraph
import rospy
import rostest
from sensor_msgs.msg import JointState

from base_controllers.utils.robot_model import repository_root

#: Wall time allowed for one refusal, s: "within seconds", generous for a shared machine.
REFUSAL_TIME = 60.0
SIMULATOR = "/ur5/ros_impedance_controller"
#: roslaunch argument -> (value, words the message must contain).
LAUNCH_CASES: dict[str, tuple[str, tuple[str, ...]]] = {
    "exercise": ("4.2", ("'exercise'", "4.2")),
    "Kx": ("-5", ("'Kx'", "-5.0", "positive definite")),
    "Dx": ("nan", ("'Dx'", "not finite")),
    "ee_reference": ("[0.1,0.2]", ("'ee_reference'", "[0.1,0.2]", "3 values")),
    "amplitude": ("abc", ("'amplitude'", "abc")),
    "q_0": ("[0,0,0]", ("'q_0'", "6 values")),
    "homing_velocity": ("-1", ("'homing_velocity'", "-1")),
}
#: rosrun private parameter -> (value, words the message must contain).
ROSRUN_CASES: dict[str, tuple[str, tuple[str, ...]]] = {
    "Kx": ("-5", ("'Kx'", "-5.0", "positive definite")),
    "Kxx": ("600", ("unknown parameter", "Kxx")),
    "exercise": ("4.2", ("'exercise'", "4.2")),
}


class Watch:
    """Counts /command messages; keeps the first and the last measured joint positions."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.commands = 0
        self.first: np.ndarray | None = None
        self.last: np.ndarray | None = None
        rospy.Subscriber("/command", JointState, self._on_command, queue_size=1000)
        rospy.Subscriber("/ur5/joint_states", JointState, self._on_state, queue_size=10)

    def _on_command(self, msg: JointState) -> None:
        with self._lock:
            self.commands += 1

    def _on_state(self, msg: JointState) -> None:
        with self._lock:
            q = np.asarray(msg.position, dtype=float)
            if self.first is None:
                self.first = q
            self.last = q


class BadConfigCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        cls.watch = Watch()
        deadline = time.monotonic() + 60.0
        while cls.watch.first is None and time.monotonic() < deadline:
            time.sleep(0.1)
        cls.master = rosgraph.Master(rospy.get_name())
        cls.simulator_uri = cls.master.lookupNode(SIMULATOR)

    def assert_refused(self, output: str, code: int, words: tuple[str, ...], what: str) -> None:
        self.assertNotEqual(code, 0, f"{what}: exit code 0\n{output[-3000:]}")
        self.assertIn("refusing to start", output, f"{what}: no refusal message\n{output[-3000:]}")
        for word in words:
            self.assertIn(word, output, f"{what}: the message does not name {word!r}\n{output[-3000:]}")

    def assert_nothing_moved(self) -> None:
        time.sleep(0.5)
        watch = self.watch
        self.assertEqual(watch.commands, 0, f"{watch.commands} /command message(s) reached the simulator")
        self.assertIsNotNone(watch.last, "no joint state from the simulator")
        moved = float(np.max(np.abs(watch.last - watch.first)))
        self.assertLess(moved, 1e-3, f"the arm moved by {moved:.4f} rad")
        self.assertEqual(self.master.lookupNode(SIMULATOR), self.simulator_uri, "the simulator was replaced")

    def test_roslaunch_refuses_before_any_node_starts(self) -> None:
        launch_file = str(repository_root() / "launch" / "L8_admittance.launch")
        started = time.monotonic()
        runs = {
            name: subprocess.Popen(
                ["roslaunch", launch_file, f"{name}:={value}"],
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
                start_new_session=True,
            )
            for name, (value, _) in LAUNCH_CASES.items()
        }
        try:
            outputs = {name: run.communicate(timeout=3 * REFUSAL_TIME)[0] for name, run in runs.items()}
        finally:
            for run in runs.values():
                if run.poll() is None:
                    run.kill()
                    run.wait(10.0)
        elapsed = time.monotonic() - started
        for name, (value, words) in LAUNCH_CASES.items():
            output = outputs[name]
            self.assert_refused(output, runs[name].returncode, words, f"roslaunch {name}:={value}")
            self.assertNotIn("process[", output, f"{name}:={value}: roslaunch started a process\n{output[-3000:]}")
        self.assertLess(elapsed, 3 * REFUSAL_TIME, f"{len(runs)} parallel refusals took {elapsed:.1f} s")
        self.assertFalse(
            [p for p in self.master.getParamNames() if p.startswith("/L8_admittance/")],
            "the lab's parameters were uploaded",
        )
        self.assert_nothing_moved()
        rospy.loginfo(f"{len(runs)} launch refusals in {elapsed:.1f} s (in parallel)")

    def test_rosrun_refuses_against_a_running_simulator(self) -> None:
        for name, (value, words) in ROSRUN_CASES.items():
            started = time.monotonic()
            result = subprocess.run(
                ["rosrun", "robot_control", "L8_admittance.py", f"_{name}:={value}"],
                capture_output=True,
                text=True,
                timeout=3 * REFUSAL_TIME,
                check=False,
            )
            elapsed = time.monotonic() - started
            self.assert_refused(result.stdout + result.stderr, result.returncode, words, f"rosrun _{name}:={value}")
            self.assertEqual(result.returncode, 2)
            self.assertLess(elapsed, REFUSAL_TIME, f"_{name}:={value} refused after {elapsed:.1f} s")
            # A private parameter given to rosrun stays on the parameter server: clear it for the next case.
            self.master.deleteParam(f"/L8_admittance/{name}")
            rospy.loginfo(f"rosrun _{name}:={value}: refused in {elapsed:.1f} s")
        self.assert_nothing_moved()


if __name__ == "__main__":
    rospy.init_node("lab_bad_config_checker")
    rostest.rosrun("l8_tests", "lab_bad_config_checker", BadConfigCheck)
