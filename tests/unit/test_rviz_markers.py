"""The lab's rviz markers: the geometry each message carries (world frame, m), from the arguments."""

from __future__ import annotations

import numpy as np
import pytest
from visualization_msgs.msg import Marker

from base_controllers.utils import rviz_markers

RED = (1.0, 0.0, 0.0, 0.8)


def _xyz(point) -> list[float]:
    return [point.x, point.y, point.z]


def _common(marker: Marker, kind: int, ns: str, index: int) -> None:
    assert marker.type == kind and marker.action == Marker.ADD
    assert marker.header.frame_id == "world" and marker.ns == ns and marker.id == index
    assert [
        marker.pose.orientation.x,
        marker.pose.orientation.y,
        marker.pose.orientation.z,
        marker.pose.orientation.w,
    ] == [0.0, 0.0, 0.0, 1.0]
    assert [marker.color.r, marker.color.g, marker.color.b, marker.color.a] == pytest.approx(RED)


def test_sphere_box_and_cylinder_are_centred_with_their_full_sizes() -> None:
    center = np.array([0.1, -0.2, 1.3])
    sphere = rviz_markers.sphere("goal", 1, center, 0.05, RED)
    _common(sphere, Marker.SPHERE, "goal", 1)
    assert _xyz(sphere.pose.position) == center.tolist()
    assert _xyz(sphere.scale) == [0.05, 0.05, 0.05]
    box = rviz_markers.box("obstacles", 2, center, np.array([0.25, 0.25, 0.5]), RED)
    _common(box, Marker.CUBE, "obstacles", 2)
    assert _xyz(box.pose.position) == center.tolist() and _xyz(box.scale) == [0.25, 0.25, 0.5]
    cylinder = rviz_markers.cylinder("obstacles", 3, center, 0.125, 0.3, RED)
    _common(cylinder, Marker.CYLINDER, "obstacles", 3)
    # rviz's cylinder scale is the diameter in x and y, the height in z.
    assert _xyz(cylinder.pose.position) == center.tolist() and _xyz(cylinder.scale) == [0.25, 0.25, 0.3]


def test_arrow_runs_from_start_to_start_plus_vector() -> None:
    start, vector = np.array([0.5, 0.4, 1.0]), np.array([0.0, -0.1, 0.25])
    arrow = rviz_markers.arrow("forces", 0, start, vector, RED, shaft=0.02)
    _common(arrow, Marker.ARROW, "forces", 0)
    assert [_xyz(p) for p in arrow.points] == [start.tolist(), (start + vector).tolist()]
    # Shaft diameter, head diameter, head length.
    assert _xyz(arrow.scale) == [0.02, 0.04, 0.04]


def test_line_list_has_both_ends_of_every_segment_in_order() -> None:
    rng = np.random.default_rng(1)
    segments = [(rng.normal(size=3), rng.normal(size=3)) for _ in range(4)]
    lines = rviz_markers.line_list("closest", 7, segments, RED, width=0.01)
    _common(lines, Marker.LINE_LIST, "closest", 7)
    assert [_xyz(p) for p in lines.points] == [end.tolist() for segment in segments for end in segment]
    assert lines.scale.x == 0.01


def test_marker_array_keeps_the_markers_in_order() -> None:
    markers = [rviz_markers.sphere("s", i, np.zeros(3), 0.1, RED) for i in range(3)]
    array = rviz_markers.marker_array(iter(markers))
    assert [m.id for m in array.markers] == [0, 1, 2]
