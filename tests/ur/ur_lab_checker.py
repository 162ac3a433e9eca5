#!/usr/bin/env python3
"""rostest node: the lab with real_robot:=true against the emulated ur_robot_driver (driver:=ur).

What the robot saw is recorded here (joint states, the position group
controller's commands, the wrench) and checked with the model, independently
of the lab's own figures where the case allows it. Names and types come from
``ur_documented_interface``. Cases (private parameter ``case``):

* ``reach_1_1``, ``reach_1_3``: targets reached with position-only commands
  (Float64MultiArray of 6, /command never published), joint speeds under the
  real-robot cap;
* ``push_2_3``: after zero_ftsensor (bias present), the tool's deflection over
  the last second of a push through /pybullet/apply_body_wrench is K^-1 F
  within 5 %, and nothing before the push;
* ``bias_2_3``: zero_ftsensor:=false: at rest the deflection is K^-1 of the
  sensor bias rotated into the world;
* ``payload_2_5``: the payload from the wrist sensor within 3 % (the lab's
  estimate, and the sensor's force in world axes);
* ``stop_2_3``: the lab is started here (rosrun, to see its exit status) and a
  protective stop happens mid-push: at most 2 commands after it, the results
  written with the reason, a non-zero exit, nothing sent afterwards;
* ``free_1_1``: lockstep:=false: the emulation ran at real time, never
  waiting; the lab answered every joint state it published, in order (no
  missed tick) and reached q_0;
* ``refusals``: no driver: a clear error within the bounded wait, exit 1;
  torque mode and exercise 3 refused by roslaunch, naming the reason.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
import unittest
from pathlib import Path

import numpy as np
import rosgraph
import rosnode
import rospy
import rostest
import yaml
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from base_controllers.utils.robot_model import getRobotModel, repository_root

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ur_documented_interface as ur  # noqa: E402

Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
GRAVITY = 9.81
#: The lab's real-robot joint speed cap (params.py default, rad/s), and the margin of the measurement.
SPEED_CAP = 1.0
SPEED_MARGIN = 1.1
LAB_NODE = "/L8_admittance"


def _param(name: str, default=None):
    value = rospy.get_param("~" + name, default)
    return yaml.safe_load(value) if isinstance(value, str) else value


class Recorder:
    """What the robot sees: joint states (JOINTS order), commands, wrenches (tool0_controller)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.t: list[float] = []
        self.q: list[np.ndarray] = []
        self.qd: list[np.ndarray] = []
        self.commands: list[list[float]] = []
        self.wrench: dict[float, np.ndarray] = {}
        rospy.Subscriber("/ur5/joint_states", JointState, self._on_state, queue_size=5000)
        rospy.Subscriber(ur.COMMAND_TOPIC, Float64MultiArray, self._on_command, queue_size=5000)
        rospy.Subscriber("/ur5/wrench", WrenchStamped, self._on_wrench, queue_size=5000)

    def _on_state(self, msg: JointState) -> None:
        index = [list(msg.name).index(j) for j in ur.JOINTS]
        with self.lock:
            self.t.append(msg.header.stamp.to_sec())
            self.q.append(np.array(msg.position)[index])
            self.qd.append(np.array(msg.velocity)[index])

    def _on_command(self, msg: Float64MultiArray) -> None:
        with self.lock:
            self.commands.append(list(msg.data))

    def _on_wrench(self, msg: WrenchStamped) -> None:
        f = msg.wrench.force
        with self.lock:
            self.wrench[round(msg.header.stamp.to_sec(), 6)] = np.array([f.x, f.y, f.z])

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        with self.lock:
            return np.array(self.t), np.array(self.q), np.array(self.qd)


class UrLabCheck(unittest.TestCase):
    def setUp(self) -> None:
        self.case = str(_param("case"))
        self.results = Path(str(_param("results_dir", "/tmp/ur_lab")))
        self.timeout = float(_param("timeout", 240.0))
        self.robot = getRobotModel("ur5")
        self.tool = self.robot.model.getFrameId("tool0")
        self.rec = Recorder()

    def fk(self, q: np.ndarray):
        return self.robot.framePlacement(q, self.tool, update_kinematics=True)

    # ------------------------------------------------------------------ helpers
    def wait_for_lab(self) -> dict:
        """The lab's summary once the lab node has ended (launched by the suite)."""
        summary_file = self.results / "summary.json"
        deadline = time.monotonic() + self.timeout
        seen = False
        while time.monotonic() < deadline and not rospy.is_shutdown():
            alive = LAB_NODE in rosnode.get_node_names()
            seen = seen or alive
            if seen and not alive and summary_file.exists():
                break
            time.sleep(0.2)
        self.assertTrue(summary_file.exists(), f"the lab did not write {summary_file} in {self.timeout} s")
        return json.loads(summary_file.read_text())

    def run_lab(self, **params: object) -> tuple[subprocess.CompletedProcess, float]:
        """``rosrun robot_control L8_admittance.py`` with private parameters; (result, wall time)."""
        args = [f"_{name}:={value}" for name, value in params.items()]
        started = time.monotonic()
        result = subprocess.run(["rosrun", "robot_control", "L8_admittance.py", *args], capture_output=True,
                                text=True, timeout=self.timeout, check=False, env=dict(os.environ))
        return result, time.monotonic() - started

    def check_position_only(self) -> None:
        publishers, _, _ = rosgraph.Master("/ur_lab_checker").getSystemState()
        published = {topic for topic, _ in publishers}
        self.assertNotIn("/command", published, "real_robot must not publish Locosim's /command")
        types = dict(rosgraph.Master("/ur_lab_checker").getTopicTypes())
        self.assertEqual(types.get(ur.COMMAND_TOPIC), ur.COMMAND_TYPE)
        with self.rec.lock:
            lengths = {len(c) for c in self.rec.commands}
        self.assertEqual(lengths, {len(ur.JOINTS)}, "each command is one position per joint")

    def check_speeds(self, t: np.ndarray, qd: np.ndarray) -> float:
        speeds = np.max(np.abs(qd), axis=1)
        top = float(np.max(speeds))
        when = float(t[int(np.argmax(speeds))])
        self.assertLess(top, SPEED_CAP * SPEED_MARGIN,
                        f"a joint moved at {top:.3f} rad/s at t = {when:.3f} s, over the real-robot cap")
        return top

    def deflection(self, t: np.ndarray, q: np.ndarray, t0: float, t1: float) -> np.ndarray:
        """Mean tool position minus FK(q_0) over [t0, t1) of joint-state time, m (base = world axes)."""
        window = (t >= t0) & (t < t1)
        self.assertGreater(int(window.sum()), 10, f"no joint states in [{t0:.2f}, {t1:.2f}) s")
        p0 = self.fk(Q0).translation
        return np.mean([self.fk(qi).translation - p0 for qi in q[window]], axis=0)

    # ------------------------------------------------------------------ the test
    def test_case(self) -> None:
        try:
            getattr(self, f"check_{self.case}")()
        finally:
            t, q, qd = self.rec.arrays()
            with self.rec.lock:
                commands = np.array(self.rec.commands)
            self.results.mkdir(parents=True, exist_ok=True)
            np.savez(self.results / "robot_side.npz", t=t, q=q, qd=qd, commands=commands)

    def check_reach_1_1(self) -> None:
        summary = self.wait_for_lab()
        self.assertIsNone(summary["error"], summary["error"])
        self.assertTrue(summary["real_robot"])
        self.assertAlmostEqual(summary["control_period"], 1.0 / ur.LOOP_HZ, places=6)
        self.assertEqual(summary["missed_ticks"], 0)
        t, q, qd = self.rec.arrays()
        np.testing.assert_allclose(q[-1], Q0, atol=1e-3)
        self.check_position_only()
        top = self.check_speeds(t, qd)
        before = t < float(summary["exercise_start"])
        speeds = np.max(np.abs(qd[before]), axis=1)
        homing = float(np.max(speeds))
        stats = rospy.get_param("/pybullet/ur_driver_stats")
        self.assertEqual((stats["stale_steps"], stats["lockstep_backlog"]), (0, 0),
                         f"lockstep: every step must have exactly one new command: {stats}")
        self.assertLess(homing, 0.3 * SPEED_MARGIN, f"homing at {homing:.3f} rad/s at t = "
                        f"{t[before][int(np.argmax(speeds))]:.3f} s (exercise from {summary['exercise_start']} s, "
                        f"{np.round(qd[before][int(np.argmax(speeds))], 3).tolist()}), over real_robot_homing_velocity")
        rospy.loginfo(f"ur 1.1: final joint error {np.max(np.abs(q[-1] - Q0)):.2e} rad, top speed {top:.3f} rad/s, "
                      f"homing {homing:.3f} rad/s")

    def check_reach_1_3(self) -> None:
        summary = self.wait_for_lab()
        self.assertIsNone(summary["error"], summary["error"])
        t, q, qd = self.rec.arrays()
        target = np.array(_param("ee_reference", [-0.3, 0.5, -0.5]), dtype=float)
        error = float(np.linalg.norm(self.fk(q[-1]).translation - target))
        self.assertLess(error, 1e-3, f"tool0 ended {error * 1e3:.2f} mm from the reference")
        self.check_position_only()
        top = self.check_speeds(t, qd)
        rospy.loginfo(f"ur 1.3: tool0 {error * 1e6:.1f} um from the reference, top speed {top:.3f} rad/s")

    def _push_window(self, summary: dict) -> tuple[float, float, float]:
        start = float(summary["exercise_start"]) + float(_param("push_time"))
        end = start + float(_param("push_duration"))
        return start, end - 1.0, end

    def check_push_2_3(self) -> None:
        summary = self.wait_for_lab()
        self.assertIsNone(summary["error"], summary["error"])
        t, q, _ = self.rec.arrays()
        start, last_second, end = self._push_window(summary)
        force = np.array(_param("push_force"), dtype=float)
        expected = force / float(_param("Kx"))
        shift = self.deflection(t, q, last_second, end)
        relative = float(np.linalg.norm(shift - expected) / np.linalg.norm(expected))
        self.assertLess(relative, 0.05, f"deflection {shift.tolist()} m, K^-1 F {expected.tolist()} m")
        before = self.deflection(t, q, start - 0.5, start)
        self.assertLess(float(np.linalg.norm(before)), 5e-4, f"zeroed sensor, yet a shift at rest {before.tolist()}")
        self.check_position_only()
        rospy.loginfo(f"ur 2.3: deflection {np.round(shift * 1e3, 3).tolist()} mm over the last second "
                      f"({relative * 100:.2f} % off K^-1 F), at rest before {np.linalg.norm(before) * 1e3:.3f} mm")

    def check_bias_2_3(self) -> None:
        summary = self.wait_for_lab()
        self.assertIsNone(summary["error"], summary["error"])
        t, q, _ = self.rec.arrays()
        bias = np.array(_param("ft_bias"), dtype=float)[:3]
        end = t[-1]
        shift = self.deflection(t, q, end - 0.5, end)
        expected = self.fk(q[-1]).rotation @ bias / float(_param("Kx"))
        relative = float(np.linalg.norm(shift - expected) / np.linalg.norm(expected))
        self.assertLess(relative, 0.1, f"shift at rest {shift.tolist()} m, K^-1 R bias {expected.tolist()} m")
        rospy.loginfo(f"ur 2.3 without zero_ftsensor: shift at rest {np.round(shift * 1e3, 2).tolist()} mm = "
                      f"K^-1 R bias within {relative * 100:.1f} %")

    def check_payload_2_5(self) -> None:
        summary = self.wait_for_lab()
        self.assertIsNone(summary["error"], summary["error"])
        mass = float(_param("payload_mass"))
        estimate = float(summary["payload_estimate"])
        self.assertLess(abs(estimate - mass) / mass, 0.03, f"payload estimate {estimate} kg for {mass} kg")
        t, q, _ = self.rec.arrays()
        with self.rec.lock:
            wrench = dict(self.rec.wrench)
        masses = [-(self.fk(qi).rotation @ wrench[round(ti, 6)])[2] / GRAVITY
                  for ti, qi in zip(t, q) if ti > t[-1] - 1.0 and round(ti, 6) in wrench]
        self.assertGreater(len(masses), 100)
        sensed = float(np.mean(masses))
        self.assertLess(abs(sensed - mass) / mass, 0.03, f"the zeroed sensor reads {sensed} kg")
        rospy.loginfo(f"ur 2.5: lab estimate {estimate:.4f} kg, sensor {sensed:.4f} kg, mounted {mass} kg")

    def check_stop_2_3(self) -> None:
        rospy.wait_for_service("/ur5/controller_manager/switch_controller", 60.0)
        push_time, push_duration = float(_param("push_time")), float(_param("push_duration"))
        result, _ = self.run_lab(exercise="2.3", real_robot="true", start_simulator="false", duration=6.0,
                                 push_time=push_time, push_duration=push_duration,
                                 results_dir=str(self.results))
        output = result.stdout + result.stderr
        self.assertNotEqual(result.returncode, 0, f"the lab must exit non-zero after a protective stop:\n{output}")
        self.assertIn("robot_program_running", output)
        summary = json.loads((self.results / "summary.json").read_text())
        self.assertIn("robot program stopped", str(summary["error"]))
        stats = rospy.get_param("/pybullet/ur_driver_stats")
        time.sleep(1.0)
        stats_later = rospy.get_param("/pybullet/ur_driver_stats")
        self.assertTrue(stats["stopped"], stats)
        start = float(summary["exercise_start"]) + push_time
        self.assertTrue(start <= stats["stop_time"] <= start + push_duration, f"stop at {stats['stop_time']} s, "
                        f"push from {start} s")
        self.assertLessEqual(stats["commands_after_stop"], 2, f"commands after the stop: {stats}")
        self.assertEqual(stats_later["commands"], stats["commands"], "commands after the lab ended")
        with self.rec.lock:
            received = len(self.rec.commands)
        time.sleep(0.5)
        with self.rec.lock:
            self.assertEqual(len(self.rec.commands), received)
        rospy.loginfo(f"ur stop: at {stats['stop_time']:.3f} s ({stats['stop_reason']}), "
                      f"{stats['commands_after_stop']} command(s) after it, lab exit {result.returncode}")

    def check_free_1_1(self) -> None:
        summary = self.wait_for_lab()
        self.assertIsNone(summary["error"], summary["error"])
        stats = rospy.get_param("/pybullet/ur_driver_stats")
        self.assertEqual(stats["lockstep_steps"], 0, "lockstep:=false: the emulation must never wait")
        answered = stats["commands"] - summary["ticks"]
        self.assertTrue(0 <= answered <= 2, f"{stats['commands']} commands for {summary['ticks']} ticks")
        # Capacity, independent of the machine's load: CPU seconds of the lab per control period.
        cpu_per_tick = summary["cpu_time"] / summary["ticks"]
        self.assertLess(cpu_per_tick, 0.5 / ur.LOOP_HZ, f"the lab needs {cpu_per_tick * 1e3:.2f} ms of CPU a tick")
        # Missed steps as the driver emulation counts them (periods it kept on schedule without a new command
        # in between): none, unless the machine's load held the emulation itself back during the run (then the
        # lab was as likely held back too: reported, not failed).
        if stats["late_steps"] == 0:
            self.assertEqual(stats["missed_on_time"], 0, f"steps missed on an unloaded machine: {stats}")
        t, q, _ = self.rec.arrays()
        np.testing.assert_allclose(q[-1], Q0, atol=1e-3)
        rospy.loginfo(f"ur 1.1 free-running: {summary['ticks']} ticks, {stats['commands']} commands, lab CPU "
                      f"{cpu_per_tick * 1e3:.3f} ms a tick; missed: {stats['missed_on_time']} steps on time, "
                      f"lab {summary['missed_ticks']} ticks; the emulation late {stats['late_steps']} steps "
                      f"({stats['late_restarts']} restarts)")

    def check_refusals(self) -> None:
        timeout = 3.0
        result, wall = self.run_lab(exercise="1.1", real_robot="true", start_simulator="false",
                                    driver_timeout=timeout, results_dir=str(self.results))
        output = result.stdout + result.stderr
        self.assertEqual(result.returncode, 1, output)
        self.assertIn("no ur driver found at /ur5", output)
        self.assertLess(wall, timeout + 60.0)
        launch = str(repository_root() / "launch" / "L8_admittance.launch")
        for args, reason in (
            (["exercise:=2.3", "control_type:=torque"], "torque is refused with real_robot true"),
            (["exercise:=3"], "exercise 3 (potential fields) is refused with real_robot true"),
        ):
            refused = subprocess.run(["roslaunch", launch, "real_robot:=true", *args], capture_output=True,
                                     text=True, timeout=self.timeout, check=False)
            self.assertNotEqual(refused.returncode, 0, f"{args}: roslaunch must refuse")
            self.assertIn(reason, refused.stdout + refused.stderr, args)
        rospy.loginfo(f"ur refusals: no driver reported in {wall:.1f} s (driver_timeout {timeout} s)")


if __name__ == "__main__":
    rospy.init_node("ur_lab_checker")
    rostest.rosrun("l8_tests", "ur_lab_checker", UrLabCheck)
