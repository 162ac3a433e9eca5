#!/usr/bin/env python3
"""rostest node: a controller SIGKILLed mid-motion leaves the arm held; a new one starts from the measured state.

The controller (``sim_moving_controller.py``) runs as a process of its own,
started and killed here. Private parameters: ``~amplitude`` (rad) and
``~frequency`` (Hz) of its swing of the shoulder joints; it is killed near
its peak speed. Checks, with Pinocchio's forward kinematics of tool0 on the
measured joint positions:

- the simulator keeps publishing after the kill (lockstep: one step per
  lockstep timeout; free-run: every step) and warns that it holds the arm;
- the tool stays within 1 cm of where it was in the state that the killed
  controller's last command answers (the arm when that controller last
  acted): over the 3 s of wall time after the kill in lockstep, over 3 s of
  simulated time in free-run (and the arm is at rest by then), however long
  this node takes to receive them;
- a controller started again takes the measured state as its start (a
  command of its initial hold asks for exactly the position of a state
  published after its start, within 0.01 rad of the held one) and the arm
  then follows its swing again (within a quarter of the amplitude of the
  commanded position).
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import rospy
import rostest
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import JointState
from sim_client import NAMES, SimulatorTestCase, TopicRecorder, q_of

CONTROLLER = Path(__file__).resolve().with_name("sim_moving_controller.py")
#: Wall time watched after the kill, s.
WATCH = 3.0
#: Largest tool drift allowed over WATCH, m.
DRIFT = 0.01
#: Wall time allowed for a controller to come up and move the arm, s.
STARTUP = 60.0


COMMANDS = "/command"


def _with_caller(message: JointState) -> tuple[str, JointState]:
    """(name of the node that sent ``message``, ``message``)."""
    return message._connection_header["callerid"], message


def _from(recorder: TopicRecorder, node: str) -> list[JointState]:
    """The /command messages ``node`` sent so far, in order."""
    return [m for caller, m in recorder.snapshot(COMMANDS) if caller == node]


class TestControllerKilled(SimulatorTestCase):
    NODE = "sim_controller_killed_checker"
    WITH_ROSOUT = True

    @classmethod
    def setUpClass(cls) -> None:
        super().setUpClass()
        cls.amplitude = float(rospy.get_param("~amplitude"))
        cls.frequency = float(rospy.get_param("~frequency"))
        cls.commands = TopicRecorder({COMMANDS: _with_caller}, queue_size=10000)
        cls.processes: list[subprocess.Popen] = []

    @classmethod
    def tearDownClass(cls) -> None:
        for process in cls.processes:
            if process.poll() is None:
                process.kill()
            process.wait(timeout=10)

    def start_controller(self, name: str) -> subprocess.Popen:
        process = subprocess.Popen(
            [sys.executable, str(CONTROLLER), name, str(self.amplitude), str(self.frequency)],
            env=dict(os.environ),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        self.processes.append(process)
        return process

    def wait_for_speed(self, process: subprocess.Popen, speed: float) -> int:
        """Index of the first state after which the shoulder pan moves at ``speed`` rad/s or faster."""
        deadline = time.monotonic() + STARTUP
        seen = self.client.count()
        while time.monotonic() < deadline:
            if process.poll() is not None:
                raise AssertionError(f"the controller exited early: {process.stderr.read().decode()[-2000:]}")
            states = self.client.states_since(seen)
            for offset, state in enumerate(states):
                if abs(state.velocity[NAMES.index("shoulder_pan_joint")]) >= speed:
                    return seen + offset
            seen += len(states)
            time.sleep(0.002)
        raise AssertionError(f"the arm never reached {speed} rad/s")

    def state_stamped(self, command: JointState) -> JointState:
        """The joint state a command answers (it carries that state's stamp), once this node has received it."""
        self.client.wait_stamp(command.header.stamp.to_sec(), STARTUP)
        state = next((s for s in self.client.states_since(0) if s.header.stamp == command.header.stamp), None)
        self.assertIsNotNone(state, f"no joint state stamped {command.header.stamp.to_sec()} s")
        return state

    def test_killed_controller_leaves_the_arm_held_and_a_new_one_takes_over(self) -> None:
        peak = self.amplitude * 2.0 * math.pi * self.frequency
        first = self.start_controller("sim_moving_controller_first")
        self.wait_for_speed(first, 0.9 * peak)
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=10)
        received_at_kill = self.client.count()
        time.sleep(WATCH)
        lockstep = rospy.get_param("/ur5/ros_impedance_controller/lockstep")
        # The arm when the controller last acted: the state its last command answers. (The last state this
        # node had received at the kill is older by however far it lags behind, more on a busy machine.)
        last = _from(self.commands, "/sim_moving_controller_first")[-1]
        reference = self.state_stamped(last)
        t_ref = reference.header.stamp.to_sec()
        if lockstep:  # one step per lockstep timeout of wall time
            timeout = rospy.get_param("/ur5/ros_impedance_controller/lockstep_timeout")
            after = self.client.states_since(received_at_kill)
            self.assertGreater(len(after), WATCH / timeout - 2, "the simulator must keep stepping and publishing")
        else:  # free-running: WATCH s of simulated time, as many wall seconds as this node needs to get them
            self.client.wait_stamp(t_ref + WATCH, STARTUP)
        states = self.client.states_since(0)
        end = math.inf if lockstep else t_ref + WATCH
        after = [s for s in states if t_ref < s.header.stamp.to_sec() <= end]
        tool_ref = self.model.tool_position(q_of(reference))
        drift = max(np.linalg.norm(self.model.tool_position(q_of(s)) - tool_ref) for s in after)
        rospy.loginfo(
            f"after the controller's last command (t = {t_ref:.3f} s): {len(after)} states, tool drift "
            f"{drift * 100:.3f} cm; this node had the state of t = "
            f"{states[received_at_kill - 1].header.stamp.to_sec():.3f} s at the kill"
        )
        self.assertLess(drift, DRIFT, f"the tool drifted {drift * 100:.2f} cm after the controller's last command")
        self.rosout.wait_for(Log.WARN, "no valid /command", "holding q")
        if not lockstep:
            self.assertLess(np.abs(after[-1].velocity).max(), 1e-3, "the arm must come to rest")

        held = q_of(after[-1])
        restarted_at = self.client.count()
        second = self.start_controller("sim_moving_controller_second")
        name = "/sim_moving_controller_second"
        self.commands.wait(
            lambda r: any(caller == name for caller, _ in r[COMMANDS]), f"no /command from {name}", STARTUP
        )
        first_command = _from(self.commands, name)[0]
        # The controller holds its start for HOLD s before it swings: a command seen in that
        # time (this node may connect to the controller late) asks for its start exactly,
        # and that start must be a measured state, published after the restart.
        start = np.asarray(first_command.position)
        self.client.wait_stamp(first_command.header.stamp.to_sec(), STARTUP)  # the states up to it are in
        measured = [s for s in self.client.states_since(restarted_at) if np.array_equal(q_of(s), start)]
        self.assertTrue(measured, f"a new controller must start from a measured state, it asks for {start.tolist()}")
        np.testing.assert_allclose(start, held, atol=0.01, err_msg="the arm stays where it was held")
        deadline = time.monotonic() + STARTUP
        while True:
            latest = _from(self.commands, name)[-1]
            if abs(latest.position[0] - first_command.position[0]) >= self.amplitude:
                break
            if time.monotonic() > deadline:
                self.fail(f"the new controller did not swing the arm by {self.amplitude} rad")
            time.sleep(0.01)
        if rospy.get_param("/ur5/ros_impedance_controller/lockstep"):
            # Each command drives the step after the state it answers: the lag is one step, whatever the load.
            tracking = np.abs(q_of(self.state_stamped(latest)) - np.asarray(latest.position)).max()
            self.assertLess(
                tracking, 0.25 * self.amplitude, f"the arm must follow the commands again ({tracking} rad off)"
            )
        else:
            # Free-running, the arm lags the commands by however late they come (more on a busy machine):
            # it must swing as they ask, to 3/4 of the amplitude, within the wait.
            self._wait_for_swing(restarted_at, start, 0.75 * self.amplitude)
        second.send_signal(signal.SIGINT)
        second.wait(timeout=20)

    def _wait_for_swing(self, since: int, start: np.ndarray, reach: float) -> None:
        """Until a state after the ``since``-th shows joint 0 ``reach`` rad or more away from ``start``."""
        deadline = time.monotonic() + STARTUP
        while not any(abs(q_of(s)[0] - start[0]) >= reach for s in self.client.states_since(since)):
            if time.monotonic() > deadline:
                self.fail(f"the arm did not follow the new controller's swing to {reach} rad")
            time.sleep(0.01)


if __name__ == "__main__":
    rostest.rosrun("l8_tests", "sim_controller_killed", TestControllerKilled)
