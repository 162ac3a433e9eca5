#!/usr/bin/env python3
"""``/web_viewer``: a live 3D view of the lab in the browser (meshcat) and the lab console, on 127.0.0.1 only.

The console page (``/console/``) shows the 3D view beside strip charts of
topic fields and the lab's controls (``base_controllers.utils.console``).

Subscribes ``/<robot>/joint_states`` (raw bytes, read in batches of half a
frame, ``console.BurstPacer``; only the newest state is deserialised when a
frame is drawn) and ``/vis`` (visualization_msgs/MarkerArray: targets, goal, contact
force, closest points, repulsive forces). A loop at ``~viewer_rate`` Hz of
wall time draws the newest state, never a backlog: the control loop never
waits for the view; frames in which no joint moved are skipped, and the
node (with its meshcat server) runs at a lower CPU priority (nice 10), so
that on a busy machine the view slows down, not the control loop. Static
scene: the UR5's meshes, the world file's objects.

Private parameters:

* ``~viewer_port`` (7000): web port on 127.0.0.1, 0 = a free one;
* ``~mode`` ("web"): the launch's ``viewer`` argument, only "web" is known;
* ``~world`` ("tavolo"): world name or .yaml file (as the simulator's), "none" = nothing;
* ``~robot_name`` ("ur5"); ``~viewer_rate`` (40 Hz); ``~trail_length`` (2000 points);
* ``~plot`` (""): the console's fields, plot_topics' arguments separated by spaces;
  empty = the preset of ``~exercise`` (``console.DEFAULT_PLOTS``).

Sets ``~url``, ``~zmq_url``, ``~console_url`` (the console page) and
``~mesh_count`` once the scene is up, logs ``web viewer:
http://127.0.0.1:PORT/static/`` and ``lab console:
http://127.0.0.1:PORT/console/``; at the end it logs the frame
rate it achieved. Exit code 2 on a refused parameter, 1 when the server
cannot start (port in use): the lab does not depend on this node.
"""
from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path

import genpy
import numpy as np
import rospy
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from base_controllers.params import base_offset
from base_controllers.utils.console import BurstPacer, default_plot
from base_controllers.utils.meshcat_server import (
    DEFAULT_PORT,
    MeshcatServer,
    ViewerServerError,
    check_port,
    start_server,
)
from base_controllers.utils.robot_model import getRobotModel
from base_controllers.utils.scene import Trail
from base_controllers.utils.web_viewer import ViewerError, WebViewer

#: Seconds of wall time between two trail updates (the whole line is sent each time).
TRAIL_PERIOD = 0.1
#: Marker namespaces not drawn: the world file already shows the obstacles.
SKIPPED_NAMESPACES = frozenset({"obstacles"})
#: Joint motion below which a frame is not redrawn, rad (far below a pixel).
STILL = 1e-5
#: CPU priority of the view (and its server): below the control loop's.
NICENESS = 10
#: Frames per wall second by default: above the 30 asked for, and each frame costs the browser a render.
DEFAULT_RATE = 40.0
#: Joint states rospy may hand over in one batch (seconds of them at 1 kHz: none is dropped).
STATE_QUEUE = 10_000


class ParameterError(ValueError):
    """A private parameter the node refuses."""


class NewestOnly:
    """The newest value put, taken at most once (thread-safe): a slot, not a queue."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._value: object | None = None

    def put(self, value: object) -> None:
        with self._lock:
            self._value = value

    def take(self) -> object | None:
        with self._lock:
            value, self._value = self._value, None
            return value


class MarkerBuffer:
    """Markers received since the last take, the newest per (ns, id), in arrival order (thread-safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._markers: dict[tuple[str, int], object] = {}

    def put(self, message: MarkerArray) -> None:
        with self._lock:
            for marker in message.markers:
                if marker.ns in SKIPPED_NAMESPACES:
                    continue
                key = (marker.ns, marker.id)
                self._markers.pop(key, None)
                self._markers[key] = marker

    def take(self) -> list:
        with self._lock:
            markers, self._markers = list(self._markers.values()), {}
            return markers


def _read_parameters() -> dict:
    """The private parameters, checked; ParameterError names the bad one."""
    mode = str(rospy.get_param("~mode", "web")).strip()
    if mode != "web":
        raise ParameterError(f"viewer must be 'web' (or empty for no viewer), got {mode!r}")
    try:
        port = check_port(rospy.get_param("~viewer_port", DEFAULT_PORT))
    except ViewerServerError as exc:
        raise ParameterError(str(exc)) from None
    rate = rospy.get_param("~viewer_rate", DEFAULT_RATE)
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not 1.0 <= rate <= 240.0:
        raise ParameterError(f"viewer_rate must be a number of Hz in [1, 240], got {rate!r}")
    trail = rospy.get_param("~trail_length", 2000)
    if isinstance(trail, bool) or not isinstance(trail, int) or trail < 2:
        raise ParameterError(f"trail_length must be an integer >= 2 (points), got {trail!r}")
    return {
        "port": port,
        "rate": float(rate),
        "trail": trail,
        "world": str(rospy.get_param("~world", "tavolo")).strip(),
        "robot": str(rospy.get_param("~robot_name", "ur5")),
        "plot": default_plot(str(rospy.get_param("~exercise", "")), str(rospy.get_param("~plot", ""))),
    }


def _load_world(name: str) -> object | None:
    """The world to draw (``world_description.World``), None for "none" / ""."""
    if name in ("", "none"):
        return None
    from ros_impedance_controller.world_description import load_world

    return load_world(name)


class FrameRate:
    """Frames per wall second (a frame: the view brought up to the newest state), in 1 s windows.

    Only windows in which states came faster than frames count: when fewer
    states arrive than frames could be drawn (the simulator idle, before the
    lab starts or after it ends), the window says nothing about the view.
    """

    WINDOW = 1.0

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._start = time.monotonic()
        self._frames = 0
        self._states = 0
        self.total_frames = 0
        self.busy_rates: list[float] = []

    def state_received(self) -> None:
        with self._lock:
            self._states += 1

    def frame_drawn(self) -> None:
        now = time.monotonic()
        with self._lock:
            self._frames += 1
            self.total_frames += 1
            if now - self._start >= self.WINDOW:
                if self._states > self._frames:
                    self.busy_rates.append(self._frames / (now - self._start))
                self._start, self._frames, self._states = now, 0, 0

    def median(self) -> float | None:
        """Median frames per second over the busy windows (None before the first)."""
        with self._lock:
            rates = sorted(self.busy_rates)
        return rates[len(rates) // 2] if rates else None


class ViewerNode:
    """Subscriptions, the drawing loop and its frame-rate bookkeeping."""

    def __init__(self, viewer: WebViewer, robot_name: str, joint_names: list[str], rate: float) -> None:
        self._viewer = viewer
        self._joint_names = joint_names
        self._period = 1.0 / rate
        self._pacer = BurstPacer(0.5 / rate)
        self._order: np.ndarray | None = None
        self._drawn: np.ndarray | None = None
        #: Frames actually sent (the others showed a robot that had not moved).
        self.drawn_frames = 0
        self._states = NewestOnly()
        self._markers = MarkerBuffer()
        self._marker_problems: set[str] = set()
        self._rate = FrameRate()
        self._topic = f"/{robot_name}/joint_states"
        # A large queue: the console's plots may share this subscription and read every message's stamp.
        rospy.Subscriber(self._topic, rospy.AnyMsg, self._on_state, queue_size=STATE_QUEUE, tcp_nodelay=True)
        rospy.Subscriber("/vis", MarkerArray, self._markers.put, queue_size=10)

    def _on_state(self, message: rospy.AnyMsg) -> None:
        """Keep the raw bytes of the newest state; after a burst, hold the receiving thread for half a frame.

        While it sleeps the states pile up in the socket (a few kB); rospy then
        reads them in one go and calls this back to back for each, which only
        replaces the newest. The node wakes up about twice per frame instead
        of once per control step (1 to 2 kHz), which would take CPU time from
        the control loop.
        """
        self._states.put(message._buff)
        self._rate.state_received()
        self._pacer.pace()

    def _positions(self, raw: bytes) -> np.ndarray | None:
        """The positions of a serialised JointState in model order (None if malformed or a joint is missing)."""
        try:
            message = JointState().deserialize(raw)
        except genpy.DeserializationError as exc:
            rospy.logwarn_throttle(10.0, f"{self._topic}: not a sensor_msgs/JointState ({exc})")
            return None
        if self._order is None or len(message.name) != len(self._order):
            try:
                self._order = np.array([list(message.name).index(j) for j in self._joint_names])
            except ValueError:
                rospy.logwarn_throttle(10.0, f"joint_states without the joints {self._joint_names}: {message.name}")
                self._order = None
                return None
        return np.asarray(message.position)[self._order]

    def spin(self) -> None:
        """Draw until shutdown; each frame takes the newest state and the markers since the last frame."""
        next_frame = time.monotonic()
        next_trail = next_frame
        trail_pending = False
        while not rospy.is_shutdown():
            raw = self._states.take()
            q = self._positions(raw) if raw is not None else None
            if q is not None:
                if self._drawn is None or np.max(np.abs(q - self._drawn)) > STILL:
                    trail_pending |= self._viewer.show(q)
                    self._drawn = q
                    self.drawn_frames += 1
                self._rate.frame_drawn()
            markers = self._markers.take()
            if markers:
                for problem in self._viewer.set_markers(markers):
                    if problem not in self._marker_problems:
                        self._marker_problems.add(problem)
                        rospy.logwarn(problem)
            now = time.monotonic()
            if trail_pending and now >= next_trail:
                self._viewer.draw_trail()
                trail_pending = False
                next_trail = now + TRAIL_PERIOD
            next_frame += self._period
            delay = next_frame - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)
            else:
                next_frame = time.monotonic()

    @property
    def rate(self) -> "FrameRate":
        """Frame-rate bookkeeping of the loop."""
        return self._rate


def _cpu_seconds(pid: int) -> float:
    """CPU time (user + system, s) a process has used so far; 0 when it cannot be read."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> int:
    """Start the server and the view; exit codes: 0 done, 1 cannot serve, 2 refused parameter."""
    # Wall time only: the view follows the newest state whatever the simulated clock does,
    # and does not subscribe to /clock (1 kHz) for nothing.
    rospy.init_node("web_viewer", disable_rostime=True)
    os.nice(NICENESS)
    try:
        params = _read_parameters()
        world = _load_world(params["world"])
    except (ParameterError, ValueError) as exc:
        rospy.logfatal(f"web viewer not started: {exc}")
        return 2
    try:
        server: MeshcatServer = start_server(params["port"], console=True)
    except ViewerServerError as exc:
        rospy.logfatal(f"web viewer not started: {exc} (set viewer_port:=0 for a free port); the lab runs without it")
        return 1
    console = None
    try:
        from base_controllers.utils.console_ros import Console

        robot = getRobotModel(params["robot"])
        viewer = WebViewer(server.zmq_url, robot, base_offset(params["robot"]), world,
                           trail=Trail(max_points=params["trail"]))
        for warning in viewer.warnings:
            rospy.logwarn(f"web viewer: {warning}")
        joint_names = [robot.model.names[i] for i in range(1, robot.model.njoints)]
        node = ViewerNode(viewer, params["robot"], joint_names, params["rate"])
        rospy.set_param("~url", server.web_url)
        rospy.set_param("~zmq_url", server.zmq_url)
        rospy.set_param("~mesh_count", viewer.mesh_count)
        console = Console(server.console_url, params["robot"], params["plot"])
        rospy.set_param("~console_url", server.console_page)
        rospy.loginfo(f"web viewer: {server.web_url}")
        rospy.loginfo(f"lab console: {server.console_page}")
        started, cpu_started = time.monotonic(), time.process_time() + _cpu_seconds(server.process.pid)
        node.spin()
        fps = node.rate.median()
        cpu_used = time.process_time() + _cpu_seconds(server.process.pid) - cpu_started
        cpu = cpu_used / max(time.monotonic() - started, 1e-9)
        rospy.loginfo(
            f"web viewer: {node.rate.total_frames} frames ({node.drawn_frames} redrawn, the others unchanged), "
            + (f"{fps:.0f} frames per wall second while the robot ran ({len(node.rate.busy_rates)} s)"
               if fps is not None else "the robot never ran faster than the view")
            + f"; CPU {100 * cpu:.0f} % of a core (node and server)"
        )
    except ViewerError as exc:
        rospy.logerr(f"web viewer stopped: {exc}")
        return 1
    finally:
        if console is not None:
            console.close()
        server.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
