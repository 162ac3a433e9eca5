"""External wrenches on robot links over an interval of simulated time (no rospy).

Gazebo's ``apply_body_wrench`` semantics: a force applied at a point and a
pure torque, held from ``start_time`` for ``duration`` seconds of simulated
time (a negative duration holds it until cleared).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Times closer than this are the same instant, s: step times are sums of floats
#: (k dt), and a push from t0 for d must cover d / dt steps whatever t0's rounding.
TIME_TOLERANCE = 1e-9


@dataclass(frozen=True)
class BodyWrench:
    """A wrench on link ``link_index`` of the robot, expressed in a reference frame.

    ``force`` (N) and ``torque`` (N m, a pure couple) are in the axes of the
    reference frame: the world when ``frame_link`` is None, else the URDF
    frame of robot link ``frame_link``, which the wrench then follows as the
    link moves. The force acts at ``point`` (m): with the world frame, an
    offset from the origin of link ``link_index`` in world axes; with a link
    frame, a point in that frame. With ``point`` zero both match Gazebo's
    apply_body_wrench. The wrench acts on every physics step whose start
    time ``t`` satisfies ``start_time <= t < start_time + duration`` (s).
    """

    body_name: str
    link_index: int
    force: np.ndarray
    torque: np.ndarray
    point: np.ndarray
    frame_link: int | None
    start_time: float
    duration: float

    @property
    def end_time(self) -> float:
        """Simulated time (s) at which the wrench stops; ``inf`` when held until cleared."""
        return math.inf if self.duration < 0.0 else self.start_time + self.duration

    def active_at(self, t: float) -> bool:
        """Whether the wrench acts on a physics step that starts at ``t`` s (to ``TIME_TOLERANCE``)."""
        return self.start_time - TIME_TOLERANCE <= t < self.end_time - TIME_TOLERANCE


class WrenchSchedule:
    """The wrenches requested so far; expired ones are dropped."""

    def __init__(self) -> None:
        self._wrenches: list[BodyWrench] = []

    def add(self, wrench: BodyWrench) -> None:
        """Schedule ``wrench`` (after the ones already scheduled)."""
        self._wrenches.append(wrench)

    def clear(self, body_name: str | None = None) -> int:
        """Remove the wrenches on ``body_name`` (every wrench when None); return how many."""
        before = len(self._wrenches)
        self._wrenches = [w for w in self._wrenches if body_name is not None and w.body_name != body_name]
        return before - len(self._wrenches)

    def active(self, t: float) -> list[BodyWrench]:
        """Wrenches acting on a step that starts at ``t`` s; forgets those ended by ``t``."""
        self._wrenches = [w for w in self._wrenches if w.end_time - TIME_TOLERANCE > t]
        return [w for w in self._wrenches if w.active_at(t)]

    def __len__(self) -> int:
        return len(self._wrenches)
