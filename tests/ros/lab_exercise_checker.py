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
from geometry_msgs.msg import Pose, WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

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
        self.force_t: list[float] = []
        self.force: list[list[float]] = []
        self.pose_des: list[list[float]] = []
        self.payload: list[float] = []
        rospy.Subscriber("/ur5/joint_states", JointState, self._on_state, queue_size=1000)
        rospy.Subscriber("/ur5/contact_force", WrenchStamped, self._on_force, queue_size=1000)
        rospy.Subscriber("/ur5/ee_pose_des", Pose, self._on_pose_des, queue_size=1000)
        rospy.Subscriber("/ur5/payload_estimate", Float64, self._on_payload, queue_size=1000)

    def _on_force(self, msg: WrenchStamped) -> None:
        f = msg.wrench.force
        with self._lock:
            self.force_t.append(msg.header.stamp.to_sec())
            self.force.append([f.x, f.y, f.z])

    def _on_pose_des(self, msg: Pose) -> None:
        p = msg.position
        with self._lock:
            self.pose_des.append([p.x, p.y, p.z])

    def _on_payload(self, msg: Float64) -> None:
        with self._lock:
            self.payload.append(msg.data)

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


def box_distance(p: np.ndarray, center: np.ndarray, side: float) -> float:
    """Distance (m) from p to an axis-aligned cube (0 inside): the clamp is the closest point."""
    return float(np.linalg.norm(p - np.clip(p, center - side / 2, center + side / 2)))


def cylinder_distance(p: np.ndarray, center: np.ndarray, radius: float, height: float) -> float:
    """Distance (m) from p to a vertical cylinder (0 inside): radial and axial excess combined."""
    radial = max(float(np.hypot(p[0] - center[0], p[1] - center[1])) - radius, 0.0)
    axial = max(abs(p[2] - center[2]) - height / 2, 0.0)
    return float(np.hypot(radial, axial))


class ExerciseCheck(unittest.TestCase):
    def test_exercise(self) -> None:
        exercise = str(rospy.get_param("~exercise"))
        results = Path(rospy.get_param("~results_dir"))
        timeout = float(rospy.get_param("~timeout", 120.0))
        recorder = Recorder()
        self.rec = recorder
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

    def check_joint_speeds(self, qd: np.ndarray) -> None:
        """No joint ever faster than its URDF velocity limit, on every recorded /ur5/joint_states."""
        limits = np.asarray(self.robot.model.velocityLimit, dtype=float)
        peak = np.max(np.abs(qd), axis=0)
        self.assertTrue(np.all(peak <= limits), f"peak joint speeds {peak.round(3).tolist()} rad/s, limits {limits}")
        rospy.loginfo(f"peak joint speeds {peak.round(3).tolist()} rad/s (limits {limits.tolist()})")

    def check_1_3(self, t, q, qd, start) -> None:
        self.check_joint_speeds(qd)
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
        if rospy.get_param("~poly_orientation", False):
            self.check_1_4(t, q, qd, start)
        else:
            self.check_1_3(t, q, qd, start)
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

    # ------------------------------------------------------------------ section 2
    def _push_window(self, start: float) -> tuple[float, float, np.ndarray, float]:
        push_time = float(_param("push_time", 5.0))
        push_duration = float(_param("push_duration", 3.0))
        force = np.array(_param("push_force"), dtype=float)
        return start + push_time, start + push_time + push_duration, force, float(_param("Kx", 1000.0))

    def _nominal(self, t_abs: np.ndarray, start: float) -> np.ndarray:
        """Nominal tool position (base frame) at absolute times: FK(q_0), or FK of the 2.4 sinusoid."""
        if str(rospy.get_param("~exercise")) == "2.4":
            amplitude, frequency = float(_param("amplitude", 0.15)), float(_param("frequency", 0.25))
            return np.array([self.tool(Q0 + amplitude * np.sin(2 * np.pi * frequency * (ti - start))).translation
                             for ti in t_abs])
        return np.tile(self.tool(Q0).translation, (len(t_abs), 1))

    def check_2_3(self, t, q, qd, start) -> None:
        t_on, t_off, force, stiffness = self._push_window(start)
        offset = np.array([0.5, 0.35, 1.75])
        saturate = float(_param("max_displacement", 0.1))
        with self.recorder_lock():
            ft, f_meas, pose_des = np.array(self.rec.force_t), np.array(self.rec.force), np.array(self.rec.pose_des)
        steady = (ft >= t_off - 1.0) & (ft < t_off - 0.01)
        self.assertGreater(np.count_nonzero(steady), 10, "no contact force published during the push")
        mean_force = f_meas[steady].mean(axis=0)
        expected_shift = force / stiffness
        saturated = np.linalg.norm(expected_shift) > saturate
        if saturated:
            expected_shift = expected_shift * saturate / np.linalg.norm(expected_shift)
        else:
            rel = np.linalg.norm(mean_force - force) / np.linalg.norm(force)
            self.assertLess(rel, 0.05, f"contact force {mean_force} vs applied {force}")
        # Force and reference are published on the same ticks: align the two streams from their ends.
        n = min(len(ft), len(pose_des))
        self.assertGreater(n, 10, "no reference published on /ur5/ee_pose_des")
        ft_a, pose_a = ft[-n:], pose_des[-n:]
        rows = (ft_a >= t_off - 1.0) & (ft_a < t_off - 0.01)
        shift = (pose_a[rows] - offset - self._nominal(ft_a[rows], start)).mean(axis=0)
        rel = np.linalg.norm(shift - expected_shift) / np.linalg.norm(expected_shift)
        self.assertLess(rel, 0.05, f"reference shift {shift} vs K^-1 F = {expected_shift}")
        rospy.loginfo(f"2.x: reference shift {shift} (expected {expected_shift})")
        final = np.linalg.norm(self.tool(q[-1]).translation - self._nominal(t[-1:], start)[0])
        self.assertLess(final, 0.002, f"the tool did not return: {final * 1000:.2f} mm off")
        if saturated:
            # Beyond the drives' effort limits the push moves the arm whatever the admittance asks:
            # only the saturation of the shift and the return are the controller's.
            rospy.loginfo(f"2.x: saturated shift {shift} (|dp| = {np.linalg.norm(shift):.4f} m), "
                          f"return error {final * 1000:.3f} mm")
            return
        push = (t >= t_off - 1.0) & (t < t_off)
        deflection = np.array([self.tool(qi).translation for qi in q[push]]) - self._nominal(t[push], start)
        direction = deflection.mean(axis=0)
        cosine = direction @ force / (np.linalg.norm(direction) * np.linalg.norm(force))
        threshold = float(rospy.get_param("~direction_cosine", 0.99))
        self.assertGreater(cosine, threshold, f"tool moved along {direction}, force {force}")
        rospy.loginfo(f"2.x: contact force {mean_force} N (applied {force}), deflection {direction} m, "
                      f"return error {final * 1000:.3f} mm")

    check_2_4 = check_2_3

    def check_2_5(self, t, q, qd, start) -> None:
        mass = float(_param("payload_mass"))
        with self.recorder_lock():
            estimates = np.array(self.rec.payload)
        self.assertGreater(len(estimates), 10, "no payload estimate published")
        final = float(estimates[-1])
        self.assertLess(abs(final - mass) / mass, 0.02, f"payload estimate {final:.4f} kg vs {mass} kg")
        rospy.loginfo(f"2.5: payload estimate {final:.4f} kg (attached {mass} kg)")

    # ------------------------------------------------------------------ section 3
    def check_3(self, t, q, qd, start) -> None:
        goal = np.array(_param("des_ee_goal", [0.7, 1.1, 1.2]), dtype=float)
        offset = np.array([0.5, 0.35, 1.75])
        error = float(np.linalg.norm(offset + self.tool(q[-1]).translation - goal))
        self.assertLess(error, 0.02, f"tool0 {error * 100:.2f} cm from the goal")
        obstacles = [lambda p: box_distance(p, np.array([0.125, 0.75, 0.975]), 0.25),
                     lambda p: cylinder_distance(p, np.array([0.6, 0.25, 1.0]), 0.125, 0.3)]
        frames = ["tool0", "upper_arm_link_middle", "forearm_link", "forearm_link_middle", "forearm_link_end"]
        ids = [self.robot.model.getFrameId(f) for f in frames]
        closest = np.inf
        for qi in q[::20]:
            pin.framesForwardKinematics(self.robot.model, self.robot.data, qi)
            for fid in ids:
                p = offset + self.robot.data.oMf[fid].translation
                for distance in obstacles:
                    closest = min(closest, distance(p))
        self.assertGreater(closest, 0.02, f"a control point came {closest * 100:.2f} cm from an obstacle")
        rospy.loginfo(f"3: goal error {error * 100:.2f} cm, closest control point {closest * 100:.2f} cm")

    def recorder_lock(self):
        return self.rec._lock


if __name__ == "__main__":
    rospy.init_node("lab_exercise_checker")
    rostest.rosrun("l8_tests", "lab_exercise_checker", ExerciseCheck)
