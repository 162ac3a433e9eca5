"""An animated GIF of a simulator run, rendered by PyBullet's CPU renderer in a separate process (no rospy).

The simulator node calls ``VideoRecorder.on_step(state)`` after every step.
Every ``1 / fps`` s of simulated time (every 100th step at 10 frames per
simulated second and dt = 1 ms) it hands the simulated time and the joint
positions to a render process: 56 bytes through a pipe, never waiting (a
full pipe would drop the request and count it). The render process only
collects them while the simulation runs. When the node ends, ``finish()``
closes the pipe; the render process then places the robot in its own
PyBullet client (robot and world), renders each request from a fixed camera
with ``ER_TINY_RENDERER`` and writes ``<results_dir>/video.gif`` (Pillow; one
frame per 1 / fps s of simulated time, so it plays at the simulated pace,
each labelled with its simulated time), and reports its cost per frame.

Why not render while the simulation runs: one 480x360 frame costs about
15 ms of CPU, as much as 20 to 30 control steps. Rendered in the
simulator's thread that slows lockstep down by 15 to 30 %; rendered in
parallel, on a 2-CPU machine whose CPUs share a core, it still took 10 to
20 % from the loop. Collected and rendered afterwards it costs the loop
nothing (well under a microsecond per step) and the end of the run about
15 ms per frame (1.5 s for a 10 s run); runs longer than MAX_FRAMES frames
become a time lapse (every k-th request, each shown k / fps s).

The robot is drawn with its collision meshes (a tenth of the triangles of
the visual meshes, which the tiny renderer shows without their colours
anyway), in two greys; the world's objects with their own colours, but no
floor (a plane filling half the picture doubles the cost of a frame).

Parameters (private parameters of the simulator node, removed before the
node's own ones are checked): ``video`` (bool, default false),
``video_fps`` (frames per simulated second, default 10), ``video_size``
("480x360" or [480, 360], pixels), ``results_dir`` (folder of the GIF;
required with ``video``).
"""

from __future__ import annotations

import argparse
import copy
import fcntl
import math
import os
import struct
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ImpedanceControllerError, ParameterError
from .parameter_parsing import as_bool, as_number

#: Name of the GIF in the results folder.
VIDEO_FILE = "video.gif"
#: Frames in a GIF at most; a longer run keeps every k-th request, each shown k times as long (time lapse).
MAX_FRAMES = 1200
#: Colours in the GIF's shared palette.
PALETTE_COLOURS = 96
#: CPU priority of the render process (nice), below the simulator's.
RENDER_NICENESS = 10
#: Pipe to the render process, bytes: about 18,000 frame requests of a 6-joint robot (Linux's default maximum).
PIPE_BYTES = 1 << 20
#: Pause of the render process between two reads of the pipe while the simulation runs, s.
READ_PAUSE = 0.5
#: How long ``finish`` waits for the GIF, s of wall time (roslaunch escalates to SIGTERM 15 s after
#: its Ctrl-C); a longer render goes on in the background and the GIF appears when done.
FINISH_TIMEOUT = 12.0
#: Robot link colours in the video: links whose name has one of these words are light, the others dark.
LIGHT_LINKS = ("upper_arm", "forearm")
LIGHT_RGBA = "0.78 0.79 0.82 1"
DARK_RGBA = "0.30 0.32 0.36 1"
#: Colour of the simulated-time label (every frame differs, so the GIF keeps one frame per request).
LABEL_RGB = (40, 40, 40)
VIDEO_PARAMETERS: dict[str, str] = {
    "video": "record an animated GIF of the run into results_dir (bool, default false)",
    "video_fps": "frames per simulated second of the GIF (default 10)",
    "video_size": "GIF size in pixels, 'WIDTHxHEIGHT' or [width, height] (default 480x360)",
    "results_dir": "folder of the GIF (video.gif); required with video",
}


class VideoError(ImpedanceControllerError, ValueError):
    """A recording that cannot be made: a mesh or URDF the renderer cannot read, a render process that failed.

    A refused video parameter is a ``ParameterError``.
    """


@dataclass(frozen=True)
class VideoOptions:
    """What to record: ``fps`` frames per simulated second, ``size`` (width, height) px, into ``results_dir``."""

    enabled: bool = False
    fps: float = 10.0
    size: tuple[int, int] = (480, 360)
    results_dir: Path | None = None

    @property
    def path(self) -> Path:
        """The GIF's path (``results_dir`` / video.gif)."""
        if self.results_dir is None:
            raise VideoError("video needs results_dir (the folder of the GIF)")
        return self.results_dir / VIDEO_FILE


@dataclass(frozen=True)
class CameraSetup:
    """The fixed camera: looks at ``target`` (world, m) from ``distance`` m, ``yaw`` / ``pitch`` deg, ``fov`` deg."""

    target: tuple[float, float, float] = (0.5, 0.45, 1.25)
    distance: float = 1.85
    yaw: float = 40.0
    pitch: float = -18.0
    fov: float = 50.0


def parse_size(value: Any) -> tuple[int, int]:
    """(width, height) px from "480x360", "480,360" or [480, 360]; ParameterError otherwise."""
    items: Sequence[Any]
    if isinstance(value, str):
        items = value.lower().replace("x", ",").strip("[] ").split(",")
    elif isinstance(value, (list, tuple)):
        items = value
    else:
        raise ParameterError(f"parameter video_size must be 'WIDTHxHEIGHT' or [width, height], got {value!r}")
    try:
        width, height = (int(str(v).strip()) for v in items)
    except ValueError:
        raise ParameterError(f"parameter video_size must be 'WIDTHxHEIGHT' or [width, height], got {value!r}") from None
    if not (16 <= width <= 1920 and 16 <= height <= 1080):
        raise ParameterError(f"parameter video_size must be between 16x16 and 1920x1080 pixels, got {value!r}")
    return width, height


def pop_video_options(params: Mapping[str, Any]) -> tuple[VideoOptions, dict[str, Any]]:
    """The video options from the node's private parameters, and the other parameters.

    Raises ParameterError naming the bad value (also for ``video`` without ``results_dir``).
    """
    rest = {k: v for k, v in params.items() if k not in VIDEO_PARAMETERS}
    enabled = as_bool("parameter video", params.get("video", False), empty=False)
    fps = as_number("parameter video_fps", params.get("video_fps", 10.0))
    if not 0.1 <= fps <= 100.0:
        raise ParameterError(f"parameter video_fps must be in [0.1, 100] frames per simulated s, got {fps}")
    size = parse_size(params.get("video_size", "480x360"))
    folder = str(params.get("results_dir", "")).strip()
    if enabled and not folder:
        raise ParameterError("parameter video is true but results_dir is empty: the GIF needs a folder")
    options = VideoOptions(enabled=enabled, fps=fps, size=size, results_dir=Path(folder) if folder else None)
    return options, rest


# ---------------------------------------------------------------------- rendering (render process side)


def stl_with_normals(source: Path, target: Path) -> Path:
    """A copy of a binary STL file with its facet normals computed from the vertices.

    The UR5's collision meshes carry zero normals, which the tiny renderer
    shades black. Raises VideoError for an ASCII or truncated file.
    """
    data = source.read_bytes()
    if len(data) < 84:
        raise VideoError(f"{source.name}: not a binary STL file")
    count = struct.unpack_from("<I", data, 80)[0]
    facet = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])
    if len(data) != 84 + count * facet.itemsize:
        raise VideoError(f"{source.name}: not a binary STL file (size does not match {count} facets)")
    facets = np.frombuffer(data, dtype=facet, count=count, offset=84).copy()
    v = facets["vertices"].astype(float)
    normals = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    facets["normal"] = np.where(lengths > 0.0, normals / np.where(lengths > 0.0, lengths, 1.0), 0.0)
    target.write_bytes(data[:84] + facets.tobytes())
    return target


def render_urdf(urdf_text: str, mesh_dir: Path) -> str:
    """The URDF with every link drawn by its collision geometry, in two greys (cheap to rasterise).

    ``urdf_text`` must have its ``package://`` URIs resolved. STL meshes are
    copied into ``mesh_dir`` with proper normals (``stl_with_normals``).
    Links without a collision element keep their visual; the kinematics is
    untouched. Raises VideoError on malformed XML or an unreadable mesh.
    """
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as exc:
        raise VideoError(f"robot URDF is not valid XML: {exc}") from None
    copies: dict[str, str] = {}
    for link in root.iter("link"):
        collision = link.find("collision")
        if collision is None or collision.find("geometry") is None:
            continue
        for visual in link.findall("visual"):
            link.remove(visual)
        visual = ET.SubElement(link, "visual")
        for tag in ("origin", "geometry"):
            element = collision.find(tag)
            if element is not None:
                visual.append(copy.deepcopy(element))
        for mesh in visual.iter("mesh"):
            name = mesh.get("filename", "")
            if name.lower().endswith(".stl"):
                if name not in copies:
                    try:
                        target = mesh_dir / f"{len(copies)}_{Path(name).name}"
                        copies[name] = str(stl_with_normals(Path(name), target))
                    except OSError as exc:
                        raise VideoError(f"cannot read mesh {name}: {exc}") from None
                mesh.set("filename", copies[name])
        rgba = LIGHT_RGBA if any(word in link.get("name", "") for word in LIGHT_LINKS) else DARK_RGBA
        material = ET.SubElement(visual, "material", name=f"l8_video_{link.get('name')}")
        ET.SubElement(material, "color", rgba=rgba)
    return ET.tostring(root, encoding="unicode")


class FrameRenderer:
    """A PyBullet client holding the robot (``render_urdf``) and the world, rendering one fixed camera.

    ``urdf_path``: the robot's URDF (``package://`` URIs resolved here);
    ``joint_names``: order of the ``q`` given to ``render``; ``spawn``:
    world position of the root link, m; ``world``: world name or file, or None.
    """

    def __init__(
        self,
        urdf_path: Path,
        joint_names: Sequence[str],
        spawn: Sequence[float],
        world: str | None,
        size: tuple[int, int] = (480, 360),
        camera: CameraSetup = CameraSetup(),
    ) -> None:
        import pybullet as pb

        from .urdf_resources import resolve_package_uris
        from .world_builder import spawn_world
        from .world_description import World, load_world

        self._pb = pb
        self._client = pb.connect(pb.DIRECT)
        self._tmpdir = tempfile.TemporaryDirectory(prefix="l8_video_")
        try:
            robot_file = Path(self._tmpdir.name) / "robot.urdf"
            text = render_urdf(resolve_package_uris(Path(urdf_path).read_text()), Path(self._tmpdir.name))
            robot_file.write_text(text)
            self._robot = pb.loadURDF(
                str(robot_file), basePosition=list(spawn), useFixedBase=True, physicsClientId=self._client
            )
            names = {
                pb.getJointInfo(self._robot, j, physicsClientId=self._client)[1].decode(): j
                for j in range(pb.getNumJoints(self._robot, physicsClientId=self._client))
            }
            missing = [n for n in joint_names if n not in names]
            if missing:
                raise VideoError(f"robot URDF has no joints {missing}")
            self._joints = [names[n] for n in joint_names]
            if world:
                # No floor: a plane filling half the picture doubles the cost of a frame.
                loaded = load_world(world)
                spawn_world(self._client, World(loaded.name, tuple(o for o in loaded.objects if o.shape != "plane")))
        except BaseException:
            self.close()
            raise
        self.size = size
        width, height = size
        self._view = pb.computeViewMatrixFromYawPitchRoll(
            list(camera.target), camera.distance, camera.yaw, camera.pitch, 0.0, 2, physicsClientId=self._client
        )
        self._projection = pb.computeProjectionMatrixFOV(
            camera.fov, width / height, 0.05, 20.0, physicsClientId=self._client
        )

    def render(self, q: Sequence[float], sim_time: float | None = None) -> Any:
        """The robot at joint positions ``q`` (rad) as an RGB ``PIL.Image``, labelled with ``sim_time`` (s) if given."""
        from PIL import Image, ImageDraw

        pb = self._pb
        for joint, value in zip(self._joints, q):
            pb.resetJointState(self._robot, joint, float(value), 0.0, physicsClientId=self._client)
        width, height = self.size
        _, _, rgba, _, _ = pb.getCameraImage(
            width,
            height,
            self._view,
            self._projection,
            renderer=pb.ER_TINY_RENDERER,
            flags=pb.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self._client,
        )
        pixels = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
        image = Image.fromarray(pixels[:, :, :3], "RGB")
        if sim_time is not None:
            ImageDraw.Draw(image).text((8, 6), f"t = {sim_time:.2f} s", fill=LABEL_RGB)
        return image

    def close(self) -> None:
        """Disconnect from PyBullet and remove the temporary URDF."""
        if self._client >= 0:
            self._pb.disconnect(physicsClientId=self._client)
            self._client = -1
        self._tmpdir.cleanup()


class FrameStore:
    """Frames in one shared palette, each shown ``frame_ms`` ms, written as a looping GIF."""

    def __init__(self, frame_ms: float) -> None:
        if frame_ms <= 0.0:
            raise ValueError(f"frame_ms must be > 0, got {frame_ms}")
        self.frame_duration_ms = max(10, int(round(frame_ms)))
        self._frames: list[Any] = []
        self._palette: Any | None = None

    def __len__(self) -> int:
        return len(self._frames)

    def add(self, image: Any) -> None:
        """Append an RGB image, quantised to the palette of the first one."""
        from PIL import Image

        if self._palette is None:
            self._palette = image.quantize(colors=PALETTE_COLOURS, method=Image.Quantize.MEDIANCUT)
        self._frames.append(image.quantize(palette=self._palette, dither=Image.Dither.NONE))

    def save(self, path: Path) -> Path:
        """Write the GIF (looping) atomically; VideoError when there is no frame."""
        if not self._frames:
            raise VideoError("no frame was recorded")
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        first, *rest = self._frames
        first.save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=rest,
            duration=self.frame_duration_ms,
            loop=0,
            optimize=False,
        )
        tmp.replace(path)
        return path


def time_lapse_stride(requests: int, max_frames: int = MAX_FRAMES) -> int:
    """Keep every k-th of ``requests`` frame requests so that at most ``max_frames`` remain; k."""
    if max_frames < 1:
        raise ValueError(f"max_frames must be >= 1, got {max_frames}")
    return max(1, math.ceil(requests / max_frames))


# ---------------------------------------------------------------------- the simulator side


def _record_format(joints: int) -> struct.Struct:
    """One frame request: simulated time (s) then the joint positions (rad), float64 little-endian."""
    return struct.Struct(f"<{joints + 1}d")


@dataclass
class VideoReport:
    """What ``finish`` learnt: the GIF, frames kept, requests dropped, render cost per frame (ms of CPU time)."""

    path: Path | None
    frames: int
    dropped: int
    render_ms: float
    error: str | None = None

    def describe(self, options: VideoOptions) -> str:
        """One line for the log."""
        if self.error:
            return f"video: no GIF ({self.error})"
        width, height = options.size
        return (
            f"video: {self.path} ({self.frames} frames, {width}x{height}, {options.fps:g} per simulated s); "
            f"{self.render_ms:.1f} ms of CPU per frame, rendered after the run, {self.dropped} dropped"
        )


class VideoRecorder:
    """Frame requests of a running simulation, rendered by a child process (``python -m ...video_recorder``).

    ``urdf_path``, ``joint_names``, ``spawn``, ``world``: the simulated
    robot and world (``SimConfig``'s); ``options``: ``VideoOptions``.
    """

    def __init__(
        self,
        options: VideoOptions,
        urdf_path: Path,
        joint_names: Sequence[str],
        spawn: Sequence[float],
        world: str | None,
    ) -> None:
        self.options = options
        self._format = _record_format(len(joint_names))
        self._period = 1.0 / options.fps
        self._next_time = 0.0
        self.requested = 0
        self.dropped = 0
        self._stderr = tempfile.TemporaryFile()  # noqa: SIM115  (the renderer's stderr until close())
        width, height = options.size
        command = [
            sys.executable,
            "-m",
            "ros_impedance_controller.video_recorder",
            "--urdf",
            str(urdf_path),
            "--joints",
            ",".join(joint_names),
            "--spawn",
            ",".join(str(float(v)) for v in spawn),
            "--world",
            world or "",
            "--size",
            f"{width}x{height}",
            "--fps",
            str(options.fps),
            "--out",
            str(options.path),
        ]
        env = dict(os.environ)
        package_root = str(Path(__file__).resolve().parents[1])
        env["PYTHONPATH"] = package_root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        child_end, self._pipe = os.pipe()
        # Own session: roslaunch's Ctrl-C to the node's process group must not kill the GIF being written.
        self._process = subprocess.Popen(
            command, stdin=child_end, stdout=subprocess.PIPE, stderr=self._stderr, env=env, start_new_session=True
        )
        os.close(child_end)
        os.set_blocking(self._pipe, False)
        try:
            fcntl.fcntl(self._pipe, fcntl.F_SETPIPE_SZ, PIPE_BYTES)
        except (AttributeError, OSError):
            pass  # the default pipe (64 kB) holds about 1,000 requests

    @classmethod
    def for_simulation(cls, options: VideoOptions, config: Any) -> VideoRecorder:
        """A recorder of the robot and world of a ``SimConfig``."""
        return cls(options, config.urdf_path, config.joint_names, config.spawn, config.world)

    def on_step(self, state: Any) -> None:
        """After a step: request a frame when ``state.time`` (s) reaches the next frame time. Never blocks."""
        if state.time + 1e-9 < self._next_time:
            return
        self._next_time += self._period
        if self._next_time <= state.time:
            self._next_time = state.time + self._period
        if self._pipe < 0:
            return
        record = self._format.pack(state.time, *state.q)
        try:
            os.write(self._pipe, record)
            self.requested += 1
        except (BlockingIOError, BrokenPipeError):
            self.dropped += 1

    def finish(self, timeout: float = FINISH_TIMEOUT) -> VideoReport:
        """Close the pipe and wait for the GIF; a report (``error`` set when there is no GIF)."""
        if self._pipe >= 0:
            os.close(self._pipe)
            self._pipe = -1
        try:
            out, _ = self._process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            return VideoReport(
                None,
                0,
                self.dropped,
                0.0,
                f"still rendering after {timeout} s; {self.options.path} appears when it is done",
            )
        self._stderr.seek(0)
        errors = self._stderr.read().decode(errors="replace").strip().splitlines()
        self._stderr.close()
        fields = dict(item.split("=", 1) for item in out.decode().split() if "=" in item)
        if self._process.returncode != 0 or "frames" not in fields:
            reason = errors[-1] if errors else f"exit code {self._process.returncode}"
            return VideoReport(None, 0, self.dropped, 0.0, f"render process failed: {reason}")
        return VideoReport(self.options.path, int(fields["frames"]), self.dropped, float(fields["render_ms"]))


# ---------------------------------------------------------------------- render process entry point


def read_requests(fd: int, record: struct.Struct, pause: float = READ_PAUSE) -> list[tuple[float, ...]]:
    """Every frame request on ``fd`` until EOF, reading a few times per second (the pipe buffers the rest)."""
    data = bytearray()
    while True:
        chunk = os.read(fd, PIPE_BYTES)
        if not chunk:
            break
        data += chunk
        time.sleep(pause)
    whole = len(data) // record.size * record.size
    return [record.unpack_from(data, offset) for offset in range(0, whole, record.size)]


def main(argv: list[str] | None = None) -> int:
    """Render process: frame requests on stdin until EOF, then the GIF; prints ``frames=N render_ms=X``."""
    parser = argparse.ArgumentParser(description="render frame requests into an animated GIF")
    parser.add_argument("--urdf", required=True)
    parser.add_argument("--joints", required=True)
    parser.add_argument("--spawn", required=True)
    parser.add_argument("--world", default="")
    parser.add_argument("--size", default="480x360")
    parser.add_argument("--fps", type=float, default=10.0)
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    os.nice(RENDER_NICENESS)
    joints = args.joints.split(",")
    # Built first, so that a bad robot or world fails now rather than at the end of the run.
    renderer = FrameRenderer(
        Path(args.urdf), joints, [float(v) for v in args.spawn.split(",")], args.world or None, parse_size(args.size)
    )
    try:
        requests = read_requests(sys.stdin.fileno(), _record_format(len(joints)))
        stride = time_lapse_stride(len(requests))
        store = FrameStore(1000.0 * stride / args.fps)
        started = time.process_time()
        for values in requests[::stride]:
            store.add(renderer.render(values[1:], sim_time=values[0]))
        cpu = time.process_time() - started
    finally:
        renderer.close()
    store.save(Path(args.out))
    try:
        print(f"frames={len(store)} render_ms={1e3 * cpu / max(len(store), 1):.2f}", flush=True)
    except BrokenPipeError:
        pass  # the simulator node stopped waiting: the GIF is written all the same
    return 0


if __name__ == "__main__":
    sys.exit(main())
