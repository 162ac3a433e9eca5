#!/usr/bin/env python3
"""Per-tick cost of the IK and of the admittance controller, against a plain lab-L1 implementation.

Rows (``run() -> list[dict]``, printed as JSON by ``__main__``):

- ``ik_tick``: one warm-started ``endeffectorInverseKinematicsLineSearch`` per
  1 ms tick (postural task toward q0) while the target follows exercise 2.4's
  reference, FK(q0 + 0.15 sin(2 pi 0.25 t)). Baseline: the lab's L1 method
  written straightforwardly here (Locosim's weighted least squares
  ``|e|^2 + w^2 |q0 - q|^2``, Newton step with ``inv(J^T J + w^2 I)``, halving
  line search, stop when the gradient norm < 1e-6), warm-started the same way.
- ``admittance_tick``: ``AdmittanceControl.computeAdmittanceReference`` per
  tick (admittance model + warm IK) on the same reference with a 30 N push
  along z from 1 s on. Baseline: the lab's formula with ``np.linalg.inv`` each
  tick followed by the baseline IK.

Wall-time median and p99 over the ticks, both variants interleaved tick by
tick; ``ratio`` = baseline / ours (speed-up). The note adds the CPU-time
medians (less sensitive to other processes on a shared machine) and the
largest position error of each variant (ours solves the
position task to 1e-7 m; the weighted baseline stops O(w^2) short of it).
Nothing here fails on a time.
"""

from __future__ import annotations

import gc
import json
import math
import os
import sys
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from base_controllers.components.admittance_controller import AdmittanceControl
from base_controllers.components.inverse_kinematics.inv_kinematics_pinocchio import robotKinematics
from base_controllers.utils.robot_model import getRobotModel

Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
DT = 1e-3
TICKS = 4000
WARMUP = 200
AMPLITUDE, FREQUENCY = 0.15, 0.25
KX, DX = 1000.0, 300.0
PUSH = np.array([0.0, 0.0, 30.0])
PUSH_TIME = 1.0


class PlainLineSearchIK:
    """The lab's L1 IK as a student writes it: weighted least squares with a postural term, line search."""

    def __init__(
        self,
        robot: pin.RobotWrapper,
        frame: str,
        w_postural: float = 1e-3,
        tol: float = 1e-7,
        grad_tol: float = 1e-9,
        max_iter: int = 200,
    ) -> None:
        self.model = robot.model
        self.data = self.model.createData()
        self.fid = self.model.getFrameId(frame)
        self.w = w_postural
        self.tol = tol
        self.grad_tol = grad_tol
        self.max_iter = max_iter
        self.iterations = 0

    def _position(self, q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.fid].translation.copy()

    def solve(self, p_des: np.ndarray, q0: np.ndarray, q_postural: np.ndarray) -> np.ndarray:
        q = q0.copy()
        w = self.w
        for self.iterations in range(self.max_iter):  # noqa: B020  (the count is kept on self)
            e_p = p_des - self._position(q)
            J = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[
                :3, :
            ]
            e_bar = np.hstack((e_p, w * (q_postural - q)))
            J_bar = np.vstack((J, w * np.identity(6)))
            grad = J_bar.T.dot(e_bar)
            if np.linalg.norm(e_p) < self.tol or np.linalg.norm(grad) < self.grad_tol:
                break
            dq = np.linalg.inv(J.T.dot(J) + w * w * np.identity(6)).dot(grad)
            alpha = 1.0
            while alpha > 1e-10:
                q_new = q + alpha * dq
                e_new = np.hstack((p_des - self._position(q_new), w * (q_postural - q_new)))
                if np.linalg.norm(e_new) < np.linalg.norm(e_bar):
                    q = q_new
                    break
                alpha *= 0.5
            else:
                break
        return q


def _reference(robot: pin.RobotWrapper) -> list[np.ndarray]:
    """Exercise 2.4's Cartesian reference at 1 kHz, base frame (m)."""
    fid = robot.model.getFrameId("tool0")
    targets = []
    for k in range(WARMUP + TICKS):
        q = Q0 + AMPLITUDE * math.sin(2.0 * math.pi * FREQUENCY * k * DT)
        pin.framesForwardKinematics(robot.model, robot.data, q)
        targets.append(robot.data.oMf[fid].translation.copy())
    return targets


def _timed(ours: Callable[[int], np.ndarray], baseline: Callable[[int], np.ndarray]) -> dict:
    """Per-tick wall and CPU durations (us) of ``ours(k)`` and ``baseline(k)``, interleaved tick by tick so
    that both see the same machine load, after a warm-up, garbage collector paused; and their outputs."""
    outputs: tuple[list[np.ndarray], list[np.ndarray]] = ([], [])
    wall = np.empty((2, TICKS))
    cpu = np.empty((2, TICKS))
    wall_clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
    gc.collect()
    gc.disable()
    try:
        for k in range(WARMUP + TICKS):
            for index, step in enumerate((ours, baseline)):
                start_cpu = cpu_clock()
                start = wall_clock()
                out = step(k)
                stop = wall_clock()
                stop_cpu = cpu_clock()
                if k >= WARMUP:
                    wall[index, k - WARMUP] = (stop - start) * 1e-3
                    cpu[index, k - WARMUP] = (stop_cpu - start_cpu) * 1e-3
                    outputs[index].append(out)
    finally:
        gc.enable()
    return {
        "ours": wall[0],
        "baseline": wall[1],
        "ours_cpu": cpu[0],
        "baseline_cpu": cpu[1],
        "ours_out": outputs[0],
        "baseline_out": outputs[1],
    }


def _max_error(robot: pin.RobotWrapper, qs: list[np.ndarray], targets: list[np.ndarray]) -> float:
    fid = robot.model.getFrameId("tool0")
    worst = 0.0
    for q, p in zip(qs, targets):
        pin.framesForwardKinematics(robot.model, robot.data, q)
        worst = max(worst, float(np.linalg.norm(robot.data.oMf[fid].translation - p)))
    return worst


def _row(name: str, timing: dict, note: str) -> dict:
    ours, baseline = timing["ours"], timing["baseline"]
    ours_median = float(np.median(ours))
    baseline_median = float(np.median(baseline))
    note += (
        f"; CPU-time medians ours {np.median(timing['ours_cpu']):.1f} us, baseline "
        f"{np.median(timing['baseline_cpu']):.1f} us; load average {os.getloadavg()[0]:.2f} on "
        f"{os.cpu_count()} cores"
    )
    return {
        "name": name,
        "ours_us": round(ours_median, 1),
        "baseline_us": round(baseline_median, 1),
        "ratio": round(baseline_median / ours_median, 2),
        "p99_us": round(float(np.percentile(ours, 99)), 1),
        "n": int(ours.size),
        "note": note,
    }


def bench_ik(robot: pin.RobotWrapper, targets: list[np.ndarray]) -> dict:
    ik = robotKinematics(robot, "tool0")
    plain = PlainLineSearchIK(robot, "tool0")
    state = {"q": ik.endeffectorInverseKinematicsLineSearch(targets[0], "tool0", Q0, q_postural=Q0)[0]}
    iterations = []

    def ours(k: int) -> np.ndarray:
        state["q"] = ik.endeffectorInverseKinematicsLineSearch(targets[k], "tool0", state["q"], q_postural=Q0)[0]
        iterations.append(ik.iterations)
        return state["q"]

    base_state = {"q": plain.solve(targets[0], Q0, Q0)}

    def baseline(k: int) -> np.ndarray:
        base_state["q"] = plain.solve(targets[k], base_state["q"], Q0)
        return base_state["q"]

    timing = _timed(ours, baseline)
    measured = targets[WARMUP:]
    note = (
        f"wall-time medians, ratio = baseline/ours; 2.4 reference through FK, warm start, posture q0; "
        f"{np.mean(iterations[WARMUP:]):.2f} Newton iterations/tick; max position error ours "
        f"{_max_error(robot, timing['ours_out'], measured):.1e} m, baseline "
        f"{_max_error(robot, timing['baseline_out'], measured):.1e} m"
    )
    return _row("ik_tick", timing, note)


def bench_admittance(robot: pin.RobotWrapper, targets: list[np.ndarray]) -> dict:
    conf = {"dt": DT, "q_0": Q0, "ee_frame": "tool0"}
    admittance = AdmittanceControl(robotKinematics(robot, "tool0"), KX, DX, conf)
    plain = PlainLineSearchIK(robot, "tool0")
    K, D = KX * np.eye(3), DX * np.eye(3)

    def force(k: int) -> np.ndarray:
        return PUSH if (k - WARMUP) * DT >= PUSH_TIME else np.zeros(3)

    state = {"q": Q0.copy()}
    shifted: list[np.ndarray] = []

    def ours(k: int) -> np.ndarray:
        state["q"], target = admittance.computeAdmittanceReference(force(k), targets[k], state["q"])
        if k >= WARMUP:
            shifted.append(target)
        return state["q"]

    base_state = {"q": Q0.copy(), "dp": np.zeros(3)}

    def baseline(k: int) -> np.ndarray:
        dp = np.linalg.inv(K + D / DT).dot(force(k) + D.dot(base_state["dp"]) / DT)
        base_state["dp"] = dp
        base_state["q"] = plain.solve(targets[k] + dp, base_state["q"], Q0)
        return base_state["q"]

    timing = _timed(ours, baseline)
    note = (
        f"wall-time medians, ratio = baseline/ours; admittance model + warm IK, Kx {KX:g}, Dx {DX:g}, "
        f"{PUSH[2]:g} N push after {PUSH_TIME:g} s; max |FK(q_des) - (p_des + dp)| "
        f"{_max_error(robot, timing['ours_out'], shifted):.1e} m"
    )
    return _row("admittance_tick", timing, note)


def run() -> list[dict]:
    """The ``ik_tick`` and ``admittance_tick`` rows."""
    robot = getRobotModel("ur5")
    targets = _reference(robot)
    return [bench_ik(robot, targets), bench_admittance(robot, targets)]


if __name__ == "__main__":
    json.dump(run(), sys.stdout, indent=2)
    sys.stdout.write("\n")
