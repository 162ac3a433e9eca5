"""Geometry of the web view, free of ROS and of meshcat: camera, marker shapes, tool trail.

Frames: every position here is in the world frame (m) unless stated. meshcat
draws in a z-up world too, but its camera lives in a y-up frame
(``/Cameras/default/rotated``) and always looks at the origin of the
meshcat scene; the viewer therefore shifts the whole scene by ``-target``
(``CameraView.target`` lands on the meshcat origin) and places the camera
at ``offset`` from it.

Markers follow visualization_msgs/Marker (duck-typed: ``ns``, ``id``,
``type``, ``action``, ``pose``, ``scale``, ``color``, ``points``), as rviz
reads them: SPHERE / CUBE scale = full sizes, CYLINDER scale = (dx, dy,
height) along the marker's z, ARROW from ``points[0]`` to ``points[1]``
(scale.x shaft diameter, scale.y head diameter, scale.z head length),
LINE_LIST / LINE_STRIP points.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import WebViewerError

# visualization_msgs/Marker type and action codes (the message is not imported: no ROS here).
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST = 0, 1, 2, 3, 4, 5
ADD, DELETE, DELETEALL = 0, 2, 3
#: Smallest drawn length, m (a zero-length arrow would give a singular transform).
_MIN_LENGTH = 1e-6
#: Head length over shaft length when an arrow's scale.z is 0 (rviz's default), and its cap.
_HEAD_FRACTION = 0.23


class MarkerError(WebViewerError, ValueError):
    """A marker the viewer cannot draw."""


@dataclass(frozen=True)
class CameraView:
    """The default camera: looks at ``target`` from ``target + offset`` (world, m); ``fov`` vertical, degrees."""

    target: tuple[float, float, float] = (0.6, 0.55, 1.25)
    offset: tuple[float, float, float] = (0.35, -1.75, 0.6)
    fov: float = 50.0

    def meshcat_position(self) -> list[float]:
        """``offset`` in the camera's y-up frame (rotated by +90 deg about x): (x, z, -y)."""
        x, y, z = self.offset
        return [float(x), float(z), float(-y)]


def translation(position: Any) -> np.ndarray:
    """4x4 homogeneous translation by ``position`` (m)."""
    matrix = np.eye(4)
    matrix[:3, 3] = np.asarray(position, dtype=float)[:3]
    return matrix


def quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """3x3 rotation of a unit quaternion (x, y, z, w); identity for a zero quaternion (rviz's tolerance)."""
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm < 1e-12:
        return np.eye(3)
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def pose_matrix(pose: Any) -> np.ndarray:
    """4x4 transform of a geometry_msgs/Pose-like object (world frame)."""
    o, p = pose.orientation, pose.position
    matrix = np.eye(4)
    matrix[:3, :3] = quaternion_matrix(o.x, o.y, o.z, o.w)
    matrix[:3, 3] = (p.x, p.y, p.z)
    return matrix


def rotation_y_to(direction: np.ndarray) -> np.ndarray:
    """3x3 rotation taking the y axis (meshcat's cylinder axis) onto the unit vector ``direction``."""
    y = np.array([0.0, 1.0, 0.0])
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    axis = np.cross(y, d)
    s, c = np.linalg.norm(axis), float(np.dot(y, d))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]]) / s
    angle = math.atan2(s, c)
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


#: The z axis of a marker onto meshcat's cylinder axis y: rotation by +90 deg about x (y -> z).
_Z_FROM_Y = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


@dataclass
class Shape:
    """One drawable piece of a marker.

    ``kind``: "sphere", "box", "cylinder", "cone" (unit size: diameter / sides
    / height 1, meshcat's cylinder and cone along y) placed by ``transform``
    (world, scale included), or "lines" (``points`` (n, 3) world, pairs of
    segment ends). ``rgba`` in [0, 1].
    """

    kind: str
    rgba: tuple[float, float, float, float]
    transform: np.ndarray = field(default_factory=lambda: np.eye(4))
    points: np.ndarray | None = None


def _rgba(marker: Any) -> tuple[float, float, float, float]:
    c = marker.color
    return (float(c.r), float(c.g), float(c.b), float(c.a))


def _scaled(base: np.ndarray, sx: float, sy: float, sz: float) -> np.ndarray:
    return base @ np.diag([max(sx, _MIN_LENGTH), max(sy, _MIN_LENGTH), max(sz, _MIN_LENGTH), 1.0])


def _arrow_shapes(marker: Any, rgba: tuple[float, float, float, float], pose: np.ndarray) -> list[Shape]:
    """Shaft (cylinder) and head (cone) of an ARROW marker."""
    scale = marker.scale
    if len(marker.points) >= 2:
        start = pose[:3, :3] @ np.array([marker.points[0].x, marker.points[0].y, marker.points[0].z]) + pose[:3, 3]
        end = pose[:3, :3] @ np.array([marker.points[1].x, marker.points[1].y, marker.points[1].z]) + pose[:3, 3]
        shaft_d, head_d, head_l = float(scale.x), float(scale.y), float(scale.z)
    else:
        start = pose[:3, 3]
        end = start + pose[:3, :3] @ np.array([float(scale.x), 0.0, 0.0])
        shaft_d = head_d = float(scale.y)
        head_l = 0.0
    vector = end - start
    length = float(np.linalg.norm(vector))
    direction = vector / length if length > _MIN_LENGTH else np.array([0.0, 0.0, 1.0])
    if head_l <= 0.0:
        head_l = _HEAD_FRACTION * length
    head_l = min(head_l, length)
    head_d = head_d if head_d > 0.0 else 2.0 * shaft_d
    shaft_l = max(length - head_l, _MIN_LENGTH)
    frame = np.eye(4)
    frame[:3, :3] = rotation_y_to(direction)
    shaft = translation(start + direction * shaft_l / 2.0) @ frame
    head = translation(start + direction * (shaft_l + head_l / 2.0)) @ frame
    return [
        Shape("cylinder", rgba, _scaled(shaft, shaft_d, shaft_l, shaft_d)),
        Shape("cone", rgba, _scaled(head, head_d, head_l, head_d)),
    ]


def _points(marker: Any, pose: np.ndarray) -> np.ndarray:
    local = np.array([[p.x, p.y, p.z] for p in marker.points], dtype=float).reshape(-1, 3)
    return local @ pose[:3, :3].T + pose[:3, 3]


def marker_shapes(marker: Any) -> list[Shape]:
    """The shapes that draw one ADD marker (world frame); MarkerError for a type the viewer does not draw."""
    rgba = _rgba(marker)
    pose = pose_matrix(marker.pose)
    s = marker.scale
    if marker.type == SPHERE:
        return [Shape("sphere", rgba, _scaled(pose, s.x, s.y, s.z))]
    if marker.type == CUBE:
        return [Shape("box", rgba, _scaled(pose, s.x, s.y, s.z))]
    if marker.type == CYLINDER:
        return [Shape("cylinder", rgba, _scaled(pose @ _Z_FROM_Y, s.x, s.z, s.y))]
    if marker.type == ARROW:
        return _arrow_shapes(marker, rgba, pose)
    if marker.type == LINE_LIST:
        points = _points(marker, pose)
        return [Shape("lines", rgba, points=points[: len(points) // 2 * 2])]
    if marker.type == LINE_STRIP:
        points = _points(marker, pose)
        segments = np.repeat(points, 2, axis=0)[1:-1] if len(points) >= 2 else np.zeros((0, 3))
        return [Shape("lines", rgba, points=segments)]
    raise MarkerError(f"marker {marker.ns}/{marker.id}: type {marker.type} is not drawn by the web viewer")


class Trail:
    """The last ``max_points`` tool positions (world, m), a new one only after moving ``min_step`` m."""

    def __init__(self, max_points: int = 2000, min_step: float = 0.002) -> None:
        if max_points < 2:
            raise ValueError(f"a trail needs at least 2 points, got max_points={max_points}")
        if min_step < 0.0:
            raise ValueError(f"min_step must be >= 0 m, got {min_step}")
        self._points: deque[np.ndarray] = deque(maxlen=max_points)
        self._min_step = min_step

    def add(self, position: np.ndarray) -> bool:
        """Append ``position`` if far enough from the last one; True when the trail changed."""
        p = np.asarray(position, dtype=float).reshape(3)
        if self._points and np.linalg.norm(p - self._points[-1]) < self._min_step:
            return False
        self._points.append(p.copy())
        return True

    def __len__(self) -> int:
        return len(self._points)

    def points(self) -> np.ndarray:
        """(n, 3) positions, oldest first."""
        return np.array(self._points).reshape(-1, 3)
