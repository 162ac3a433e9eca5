"""The simulator's video recorder without ROS: options, render URDF, frames, GIF, the render process."""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageChops

from base_controllers.utils.robot_model import urdf_path
from ros_impedance_controller.errors import ParameterError
from ros_impedance_controller.sim_config import UR5_JOINT_NAMES
from ros_impedance_controller.urdf_resources import resolve_package_uris
from ros_impedance_controller.video_recorder import (
    FrameRenderer,
    FrameStore,
    VideoError,
    VideoOptions,
    VideoRecorder,
    parse_size,
    pop_video_options,
    render_urdf,
    stl_with_normals,
    time_lapse_stride,
)

Q_HOME = np.array([0.0, -0.8, 1.0, -1.8, -1.57, 0.0])
SPAWN = (0.5, 0.35, 1.75)
SIZE = (160, 120)


@dataclass
class State:
    time: float
    q: np.ndarray


def changed_pixels(a: Image.Image, b: Image.Image) -> int:
    """Pixels that differ between two images of the same size."""
    return int(np.count_nonzero(np.asarray(ImageChops.difference(a.convert("RGB"), b.convert("RGB"))).max(axis=2)))


@pytest.fixture(scope="module")
def renderer():
    frame_renderer = FrameRenderer(urdf_path(), UR5_JOINT_NAMES, SPAWN, "tavolo_obstacles", SIZE)
    yield frame_renderer
    frame_renderer.close()


def test_options_defaults_and_removal_from_the_node_parameters() -> None:
    options, rest = pop_video_options({"dt": 0.001, "world": "tavolo", "results_dir": ""})
    assert options == VideoOptions() and rest == {"dt": 0.001, "world": "tavolo"}
    options, _ = pop_video_options({"video": "true", "video_fps": "20", "video_size": [320, 240], "results_dir": "/r"})
    assert options.enabled and options.fps == 20.0 and options.size == (320, 240)
    assert options.path == Path("/r/video.gif")
    assert parse_size("480x360") == (480, 360) and parse_size("640,480") == (640, 480)


@pytest.mark.parametrize(
    "params, message",
    [
        ({"video": True}, "results_dir is empty"),
        ({"video": "yes"}, "video must be true or false"),
        ({"video_fps": "fast"}, "video_fps must be a number"),
        ({"video_fps": 0}, r"video_fps must be in \[0.1, 100\]"),
        ({"video_size": "480"}, "video_size must be 'WIDTHxHEIGHT'"),
        ({"video_size": "4x3"}, "between 16x16 and 1920x1080"),
    ],
)
def test_bad_options_are_refused_by_name(params: dict, message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        pop_video_options(params)


def test_stl_normals_are_recomputed(tmp_path: Path) -> None:
    text = resolve_package_uris(urdf_path().read_text())
    source = Path(ET.fromstring(text).find("link/collision/geometry/mesh").get("filename"))
    fixed = stl_with_normals(source, tmp_path / "fixed.stl")
    data = fixed.read_bytes()
    count = struct.unpack_from("<I", data, 80)[0]
    facets = np.frombuffer(data, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")], count=count, offset=84)
    np.testing.assert_allclose(np.linalg.norm(facets["n"], axis=1), 1.0, atol=1e-5)
    original = np.frombuffer(source.read_bytes(), dtype=facets.dtype, count=count, offset=84)
    assert facets["v"].tobytes() == original["v"].tobytes()
    (tmp_path / "ascii.stl").write_text("solid x")
    with pytest.raises(VideoError, match="not a binary STL"):
        stl_with_normals(tmp_path / "ascii.stl", tmp_path / "out.stl")


def test_render_urdf_draws_links_with_their_collision_meshes(tmp_path: Path) -> None:
    text = resolve_package_uris(urdf_path().read_text())
    root = ET.fromstring(render_urdf(text, tmp_path))
    for link in root.iter("link"):
        if link.find("collision") is None:
            continue
        visuals = link.findall("visual")
        assert len(visuals) == 1, link.get("name")
        mesh = visuals[0].find("geometry/mesh").get("filename")
        assert Path(mesh).parent == tmp_path and mesh.endswith(".stl")
        assert visuals[0].find("material/color") is not None
    joints = [j.get("name") for j in ET.fromstring(text).iter("joint")]
    assert [j.get("name") for j in root.iter("joint")] == joints
    with pytest.raises(VideoError, match="not valid XML"):
        render_urdf("<robot>", tmp_path)


def test_rendered_frames_show_the_arm_moving(renderer) -> None:
    home = renderer.render(Q_HOME)
    moved = renderer.render(Q_HOME + np.array([0.6, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert home.size == SIZE and home.mode == "RGB"
    assert changed_pixels(home, moved) > 0.02 * SIZE[0] * SIZE[1]
    # The arm is drawn in greys, not black (the collision meshes' zero normals are recomputed).
    pixels = np.asarray(home).reshape(-1, 3)
    light = np.all((pixels > 150) & (pixels < 235) & (np.ptp(pixels, axis=1, keepdims=True) < 20), axis=1)
    assert light.sum() > 0.002 * SIZE[0] * SIZE[1]
    labelled = renderer.render(Q_HOME, sim_time=1.25)
    assert 0 < changed_pixels(home, labelled) < 0.02 * SIZE[0] * SIZE[1]


def test_frame_store_keeps_every_frame(tmp_path: Path) -> None:
    store = FrameStore(frame_ms=100.0)
    image = Image.new("RGB", SIZE, (200, 200, 200))
    for k in range(7):
        labelled = image.copy()
        labelled.putpixel((k, 0), (0, 0, 0))
        store.add(labelled)
    path = store.save(tmp_path / "v.gif")
    with Image.open(path) as gif:
        assert gif.n_frames == 7 and gif.info["duration"] == 100 and gif.info["loop"] == 0
    with pytest.raises(VideoError, match="no frame"):
        FrameStore(frame_ms=100.0).save(tmp_path / "none.gif")


def test_long_runs_become_a_time_lapse() -> None:
    assert time_lapse_stride(0) == 1 and time_lapse_stride(1200) == 1
    assert time_lapse_stride(1201) == 2 and time_lapse_stride(6000, max_frames=1000) == 6


def test_recorder_requests_one_frame_per_period_and_writes_the_gif(tmp_path: Path) -> None:
    options = VideoOptions(enabled=True, fps=10.0, size=SIZE, results_dir=tmp_path)
    recorder = VideoRecorder(options, urdf_path(), UR5_JOINT_NAMES, SPAWN, "tavolo")
    dt, duration = 0.001, 1.2
    for step in range(1, int(round(duration / dt)) + 1):
        q = Q_HOME + np.array([0.5 * step * dt, 0.0, 0.0, 0.0, 0.0, 0.0])
        recorder.on_step(State(time=step * dt, q=q))
    report = recorder.finish(timeout=240.0)
    assert report.error is None, report.error
    expected = int(duration * options.fps) + 1
    assert recorder.requested == expected and report.frames == expected and report.dropped == 0
    assert report.render_ms > 0.0
    with Image.open(report.path) as gif:
        assert gif.n_frames == expected
        gif.seek(0)
        first = gif.convert("RGB")
        gif.seek(expected - 1)
        last = gif.convert("RGB")
    assert changed_pixels(first, last) > 0.02 * SIZE[0] * SIZE[1]


def test_recorder_reports_a_render_process_that_fails(tmp_path: Path) -> None:
    options = VideoOptions(enabled=True, results_dir=tmp_path, size=SIZE)
    recorder = VideoRecorder(options, tmp_path / "missing.urdf", UR5_JOINT_NAMES, SPAWN, None)
    recorder.on_step(State(time=0.001, q=Q_HOME))
    report = recorder.finish(timeout=240.0)
    assert report.path is None and "render process failed" in report.error and "missing.urdf" in report.error
    assert "no GIF" in report.describe(options)
