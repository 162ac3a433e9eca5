"""visualization_msgs markers of the lab (targets, goal, obstacles, forces, closest points), world frame.

Message construction only: the caller publishes the ``MarkerArray`` (topic ``/vis``).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from geometry_msgs.msg import Point, Quaternion, Vector3
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

FRAME = "world"


def _marker(kind: int, ns: str, index: int, color: tuple[float, float, float, float]) -> Marker:
    marker = Marker()
    marker.header.frame_id = FRAME
    marker.ns = ns
    marker.id = index
    marker.type = kind
    marker.action = Marker.ADD
    marker.pose.orientation = Quaternion(0.0, 0.0, 0.0, 1.0)
    marker.color = ColorRGBA(*color)
    return marker


def sphere(
    ns: str, index: int, center: np.ndarray, diameter: float, color: tuple[float, float, float, float]
) -> Marker:
    """A sphere at ``center`` (world, m)."""
    marker = _marker(Marker.SPHERE, ns, index, color)
    marker.pose.position = Point(*map(float, center))
    marker.scale = Vector3(diameter, diameter, diameter)
    return marker


def box(ns: str, index: int, center: np.ndarray, size: np.ndarray, color: tuple[float, float, float, float]) -> Marker:
    """An axis-aligned box (world, m)."""
    marker = _marker(Marker.CUBE, ns, index, color)
    marker.pose.position = Point(*map(float, center))
    marker.scale = Vector3(*map(float, size))
    return marker


def cylinder(
    ns: str, index: int, center: np.ndarray, radius: float, height: float, color: tuple[float, float, float, float]
) -> Marker:
    """A vertical cylinder (world, m)."""
    marker = _marker(Marker.CYLINDER, ns, index, color)
    marker.pose.position = Point(*map(float, center))
    marker.scale = Vector3(2.0 * radius, 2.0 * radius, height)
    return marker


def arrow(
    ns: str,
    index: int,
    start: np.ndarray,
    vector: np.ndarray,
    color: tuple[float, float, float, float],
    shaft: float = 0.01,
) -> Marker:
    """An arrow from ``start`` along ``vector`` (world, m)."""
    marker = _marker(Marker.ARROW, ns, index, color)
    marker.points = [Point(*map(float, start)), Point(*map(float, np.asarray(start) + np.asarray(vector)))]
    marker.scale = Vector3(shaft, 2.0 * shaft, 2.0 * shaft)
    return marker


def line_list(
    ns: str,
    index: int,
    segments: Iterable[tuple[np.ndarray, np.ndarray]],
    color: tuple[float, float, float, float],
    width: float = 0.005,
) -> Marker:
    """Segments (pairs of world points), e.g. control point to closest obstacle point."""
    marker = _marker(Marker.LINE_LIST, ns, index, color)
    for a, b in segments:
        marker.points.append(Point(*map(float, a)))
        marker.points.append(Point(*map(float, b)))
    marker.scale = Vector3(width, 0.0, 0.0)
    return marker


def marker_array(markers: Iterable[Marker]) -> MarkerArray:
    array = MarkerArray()
    array.markers = list(markers)
    return array
