#!/usr/bin/env python3
"""rostest node: records /ur5/joint_states while a lab exercise runs, then checks the motion with the model.

Every figure is computed here from the measured joint states and Pinocchio's
forward kinematics, independently of what the lab node reports; the lab's
``summary.json`` is read only for the time the exercise started (after homing)
and to check that the run completed.

Private parameters: ``exercise``, ``results_dir``, ``timeout`` (wall s), and the
exercise's references (``ee_reference``, ``ee_orient_reference``,
``poly_type``, ``poly_duration``, ``amplitude``, ``frequency``).
"""
from __future__ import annotations

import json
import threading
import time
import unittest
from pathlib import Path

import numpy as np
import pinocchio as pin
import rospy
import rostest
import yaml
from sensor_msgs.msg import JointState

from base_controllers.utils.math_tools import computeOrientationError, eul2Rot
from base_controllers.utils.robot_model import getRobotModel

Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
SPEED_LIMIT = 3.15


def _param(name: str, default=None):
    value = rospy.get_param("~" + name, default)
    return yaml.safe_load(value) if isinstance(value, str) and value.startswith("[") else value


class Recorder:
    """Joint states as arrays: time (s), q (rad), qd (rad/s)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.t: list[float] = []
        self.q: list[list[float]] = []
        self.qd: list[list[float]] = []
        rospy.Subscriber("/ur5/joint_states", JointState, self._on_state, queue_size=1000)

    def _on_state(self, msg: JointState) -> None:
        with self._lock:
            self.t.append(msg.header.stamp.to_sec())
            self.q.append(list(msg.position))
            self.qd.append(list(msg.velocity))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        with self._lock:
            return np.array(self.t), np.array(self.q), np.array(self.qd)


def fit_sinusoid(t: np.ndarray, y: np.ndarray, frequencies: np.ndarray) -> tuple[float, float]:
    """Least-squares fit of y = a sin(2 pi f t) + b cos(2 pi f t) + c over a frequency grid: (f, amplitude)."""
    best = (np.inf, 0.0, 0.0)
    for f in frequencies:
        basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)])
        coef, residual, *_ = np.linalg.lstsq(basis, y, rcond=None)
        err = float(np.sum((basis @ coef - y) ** 2))
        if err < best[0]:
            best = (err, float(f), float(np.hypot(coef[0], coef[1])))
    return best[1], best[2]


class ExerciseCheck(unittest.TestCase):
    def test_exercise(self) -> None:
        exercise = str(rospy.get_param("~exercise"))
        results = Path(rospy.get_param("~results_dir"))
        timeout = float(rospy.get_param("~timeout", 120.0))
        recorder = Recorder()
        summary_file = results / "summary.json"
        deadline = time.monotonic() + timeout
        while not summary_file.exists() and time.monotonic() < deadline and not rospy.is_shutdown():
            time.sleep(0.2)
        self.assertTrue(summary_file.exists(), f"the lab did not write {summary_file} in {timeout} s")
        time.sleep(0.3)
        summary = json.loads(summary_file.read_text())
        t, q, qd = recorder.arrays()
        self.assertGreater(len(t), 100, "too few joint states recorded")
        self.assertTrue(np.all(np.isfinite(q)) and np.all(np.isfinite(qd)), "non-finite joint state")
        self.assertEqual(summary["missed_ticks"], 0, "the lab missed control ticks in lockstep")
        self.assertIsNone(summary.get("error"), summary.get("error"))
        start = float(summary["exercise_start"])
        getattr(self, "check_" + exercise.replace(".", "_"))(t, q, qd, start)

    # ------------------------------------------------------------------ model
    def setUp(self) -> None:
        self.robot = getRobotModel("ur5")
        self.fid = self.robot.model.getFrameId("tool0")

    def tool(self, q: np.ndarray) -> pin.SE3:
        pin.framesForwardKinematics(self.robot.model, self.robot.data, q)
        return self.robot.data.oMf[self.fid].copy()

    def tool_speed(self, q: np.ndarray, qd: np.ndarray) -> float:
        model, data = self.robot.model, self.robot.data
        J = pin.computeFrameJacobian(model, data, q, self.fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return float(np.linalg.norm(J[:3] @ qd))

    # ------------------------------------------------------------------ checks
    def check_1_1(self, t, q, qd, start) -> None:
        final_error = np.max(np.abs(q[-1] - Q0))
        self.assertLess(final_error, 0.01, f"final joint error {final_error:.4f} rad")
        peak = np.max(np.abs(qd))
        self.assertLess(peak, SPEED_LIMIT, f"a joint moved at {peak:.2f} rad/s")
        rospy.loginfo(f"1.1: final joint error {final_error:.2e} rad, peak joint speed {peak:.3f} rad/s")

    def check_1_2(self, t, q, qd, start) -> None:
        amplitude = float(_param("amplitude", 0.15))
        frequency = float(_param("frequency", 0.25))
        window = t >= start + 0.5
        grid = np.linspace(0.5 * frequency, 1.5 * frequency, 201)
        for j in range(q.shape[1]):
            f, a = fit_sinusoid(t[window], q[window, j], grid)
            self.assertAlmostEqual(f, frequency, delta=0.1 * frequency, msg=f"joint {j}: frequency {f:.3f} Hz")
            self.assertAlmostEqual(a, amplitude, delta=0.1 * amplitude, msg=f"joint {j}: amplitude {a:.3f} rad")
            rospy.loginfo(f"1.2: joint {j}: {a:.4f} rad at {f:.4f} Hz")

    def _position_error(self, q_final: np.ndarray) -> float:
        target = np.array(_param("ee_reference"), dtype=float)
        return float(np.linalg.norm(self.tool(q_final).translation - target))

    def check_1_3(self, t, q, qd, start) -> None:
        error = self._position_error(q[-1])
        self.assertLess(error, 0.002, f"tool0 {error * 1000:.2f} mm from the reference")
        rospy.loginfo(f"1.3: tool0 {error * 1000:.3f} mm from the reference")

    def check_1_4(self, t, q, qd, start) -> None:
        self.check_1_3(t, q, qd, start)
        R_des = eul2Rot(np.array(_param("ee_orient_reference"), dtype=float))
        orientation = float(np.linalg.norm(computeOrientationError(self.tool(q[-1]).rotation, R_des)))
        self.assertLess(orientation, 0.01, f"orientation error {orientation:.4f} rad")
        rospy.loginfo(f"1.4: orientation error {orientation:.2e} rad")

    def check_1_5(self, t, q, qd, start) -> None:
        self.check_1_4(t, q, qd, start)
        duration = float(_param("poly_duration", 3.0))
        kind = str(_param("poly_type", "quintic"))
        k0 = int(np.searchsorted(t, start))
        length = float(np.linalg.norm(self.tool(q[k0]).translation - np.array(_param("ee_reference"), dtype=float)))
        moving = (t >= start) & (t <= start + duration + 0.5)
        peak = max(self.tool_speed(qi, qdi) for qi, qdi in zip(q[moving], qd[moving]))
        expected = (1.5 if kind == "cubic" else 1.875) * length / duration
        self.assertAlmostEqual(peak, expected, delta=0.1 * expected,
                               msg=f"peak tool speed {peak:.4f} m/s, {kind} polynomial gives {expected:.4f}")
        rospy.loginfo(f"1.5 ({kind}): peak tool speed {peak:.4f} m/s vs {expected:.4f} m/s (L = {length:.3f} m)")


if __name__ == "__main__":
    rospy.init_node("lab_exercise_checker")
    rostest.rosrun("l8_tests", "lab_exercise_checker", ExerciseCheck)
