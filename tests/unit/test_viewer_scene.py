"""The web viewer's ROS-free geometry: camera, marker shapes (rviz semantics), tool trail, COLLADA reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from geometry_msgs.msg import Point

from base_controllers.utils import rviz_markers as rm
from base_controllers.utils.robot_model import getRobotModel
from viewer.collada import ColladaError, load_collada
from viewer.scene import (
    CameraView,
    MarkerError,
    Trail,
    marker_shapes,
    quaternion_matrix,
    rotation_y_to,
)

RGBA = (0.1, 0.2, 0.3, 0.4)


def test_camera_offset_in_meshcats_y_up_frame() -> None:
    view = CameraView(target=(0.0, 0.0, 0.0), offset=(1.0, 2.0, 3.0))
    x, y, z = view.meshcat_position()
    # The camera frame is the world rotated by +90 deg about x: world (x, y, z) = (x, -z_cam, y_cam).
    np.testing.assert_allclose([x, -z, y], [1.0, 2.0, 3.0])


def test_quaternion_and_axis_alignment() -> None:
    q = pin.Quaternion(pin.rpy.rpyToMatrix(0.3, -0.2, 1.1))
    np.testing.assert_allclose(quaternion_matrix(q.x, q.y, q.z, q.w), q.matrix(), atol=1e-12)
    np.testing.assert_allclose(quaternion_matrix(0.0, 0.0, 0.0, 0.0), np.eye(3))
    for direction in ([1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 1.0, 0.0], [0.3, -0.4, 0.87]):
        d = np.asarray(direction) / np.linalg.norm(direction)
        rotation = rotation_y_to(d)
        np.testing.assert_allclose(rotation @ [0.0, 1.0, 0.0], d, atol=1e-12)
        np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)


def test_sphere_box_cylinder_markers_are_scaled_unit_shapes() -> None:
    (sphere,) = marker_shapes(rm.sphere("target", 0, np.array([1.0, 2.0, 3.0]), 0.04, RGBA))
    assert sphere.kind == "sphere" and sphere.rgba == pytest.approx(RGBA)
    expected = np.diag([0.04, 0.04, 0.04, 1.0])
    expected[:3, 3] = [1.0, 2.0, 3.0]
    np.testing.assert_allclose(sphere.transform, expected)
    (box,) = marker_shapes(rm.box("obstacles", 0, np.zeros(3), np.array([0.1, 0.2, 0.3]), RGBA))
    np.testing.assert_allclose(np.diag(box.transform)[:3], [0.1, 0.2, 0.3])
    (cylinder,) = marker_shapes(rm.cylinder("obstacles", 1, np.array([0.6, 0.25, 1.0]), 0.125, 0.3, RGBA))
    # meshcat's unit cylinder (axis y, diameter 1, height 1) mapped onto a vertical cylinder.
    axis = cylinder.transform[:3, :3] @ [0.0, 1.0, 0.0]
    np.testing.assert_allclose(axis, [0.0, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(cylinder.transform[:3, :3] @ [1.0, 0.0, 0.0]), 0.25)
    np.testing.assert_allclose(cylinder.transform[:3, 3], [0.6, 0.25, 1.0])


def test_arrow_marker_is_a_shaft_and_a_head_ending_at_the_tip() -> None:
    start, vector = np.array([0.5, 0.4, 1.0]), np.array([0.0, 0.3, 0.4])
    shaft, head = marker_shapes(rm.arrow("contact_force", 0, start, vector, RGBA, shaft=0.01))
    assert (shaft.kind, head.kind) == ("cylinder", "cone")
    head_length = 0.02  # rviz_markers.arrow: scale.z = 2 x shaft
    direction = vector / 0.5
    # Unit shapes span y in [-0.5, 0.5]: the head's far end is the arrow's tip, the shaft starts at start.
    tip = head.transform @ [0.0, 0.5, 0.0, 1.0]
    base = shaft.transform @ [0.0, -0.5, 0.0, 1.0]
    np.testing.assert_allclose(tip[:3], start + vector, atol=1e-12)
    np.testing.assert_allclose(base[:3], start, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(head.transform[:3, 1]), head_length)
    np.testing.assert_allclose(shaft.transform[:3, 1] / np.linalg.norm(shaft.transform[:3, 1]), direction)
    np.testing.assert_allclose(np.linalg.norm(shaft.transform[:3, 0]), 0.01)


def test_zero_arrow_stays_finite() -> None:
    shapes = marker_shapes(rm.arrow("contact_force", 0, np.zeros(3), np.zeros(3), RGBA))
    assert all(np.all(np.isfinite(s.transform)) for s in shapes)


def test_line_list_and_strip() -> None:
    segments = [(np.zeros(3), np.ones(3)), (np.ones(3), np.array([2.0, 0.0, 0.0]))]
    (lines,) = marker_shapes(rm.line_list("closest_points", 0, segments, RGBA))
    assert lines.kind == "lines" and lines.points.shape == (4, 3)
    strip = rm.line_list("path", 0, [], RGBA)
    strip.type = 4
    strip.points = [Point(0, 0, 0), Point(1, 0, 0), Point(1, 1, 0)]
    (drawn,) = marker_shapes(strip)
    np.testing.assert_allclose(drawn.points, [[0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 1, 0]])


def test_unsupported_marker_type_is_named() -> None:
    marker = rm.sphere("text", 7, np.zeros(3), 0.1, RGBA)
    marker.type = 9  # TEXT_VIEW_FACING
    with pytest.raises(MarkerError, match="text/7: type 9"):
        marker_shapes(marker)


def test_trail_keeps_the_newest_points_a_step_apart() -> None:
    trail = Trail(max_points=3, min_step=0.01)
    assert trail.add(np.zeros(3))
    assert not trail.add(np.array([0.005, 0.0, 0.0]))
    for x in (0.02, 0.04, 0.06):
        assert trail.add(np.array([x, 0.0, 0.0]))
    np.testing.assert_allclose(trail.points()[:, 0], [0.02, 0.04, 0.06])
    with pytest.raises(ValueError, match="at least 2"):
        Trail(max_points=1)


def test_collada_reader_gives_the_ur5_meshes_with_their_materials() -> None:
    robot = getRobotModel()
    for geometry in robot.visual_model.geometryObjects:
        parts = load_collada(geometry.meshPath)
        assert parts, geometry.name
        for part in parts:
            assert part.vertices.ndim == 2 and part.vertices.shape[1] == 3
            assert part.faces.min() >= 0 and part.faces.max() < len(part.vertices)
            # UR5 link meshes are tens of centimetres across, in metres.
            assert 0.01 < np.ptp(part.vertices, axis=0).max() < 0.5, geometry.name
        colours = {p.rgba for p in parts}
        assert all(len(c) == 4 and all(0.0 <= v <= 1.0 for v in c) for c in colours)
    shoulder = next(g for g in robot.visual_model.geometryObjects if g.name.startswith("shoulder"))
    # The shoulder has a dark housing and a blue cap: at least two distinct colours.
    assert len({p.rgba for p in load_collada(shoulder.meshPath)}) >= 2


def test_collada_reader_refuses_what_it_cannot_read(tmp_path: Path) -> None:
    bad = tmp_path / "bad.dae"
    bad.write_text("<COLLADA>")
    with pytest.raises(ColladaError, match=r"cannot read bad\.dae"):
        load_collada(bad)
    empty = tmp_path / "empty.dae"
    empty.write_text('<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema"/>')
    with pytest.raises(ColladaError, match="no triangle mesh"):
        load_collada(empty)
