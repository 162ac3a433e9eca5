"""Exercises 1.1 and 1.2: joint-space references (homing to q_0 and holding it; a sinusoid about q_0)."""

from __future__ import annotations

import math

import numpy as np

from lab_exercises.L8_exercises.exercise import Exercise


def sinusoid(q0: np.ndarray, amplitude: float, frequency: float, t: float) -> tuple[np.ndarray, np.ndarray]:
    """q_0 + A sin(2 pi f t) on every joint (rad) and its derivative (rad/s), at ``t`` s."""
    omega = 2.0 * math.pi * frequency
    q = q0 + amplitude * math.sin(omega * t)
    qd = np.full(len(q0), amplitude * omega * math.cos(omega * t))
    return q, qd


class JointHoming(Exercise):
    """1.1: after homing to q_0 (every exercise starts so), hold q_0 with gravity compensation."""

    title = "homing in joint space"

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.controller
        return c.q0, np.zeros(len(c.joint_names)), c.g

    def figures(self) -> dict:
        c = self.controller
        return {"final_joint_error": float(np.max(np.abs(c.q - c.q0)))}

    @classmethod
    def headline(cls, summary: dict) -> list[str]:
        return [f"{summary['exercise']}: final joint error {summary['final_joint_error']:.2e} rad"]


class JointSinusoid(JointHoming):
    """1.2: q_0 + ``amplitude`` sin(2 pi ``frequency`` t) on every joint, with its velocity as set-point."""

    title = "sinusoidal joint reference"

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.controller
        q, qd = sinusoid(c.q0, c.lab["amplitude"], c.lab["frequency"], t)
        return q, qd, c.g

    def figures(self) -> dict:
        """The run's ``final_joint_error`` stays the tracking error |q - q_des| (q_0 is not the target)."""
        return {}
