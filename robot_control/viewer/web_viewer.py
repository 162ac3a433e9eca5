"""The live 3D view in the browser: the robot, the world, the lab's markers and a tool trail in meshcat (no rospy).

``WebViewer(zmq_url, robot, base_offset, world)`` fills a running meshcat
server (``meshcat_server.start_server``) with the scene and then updates it:

* ``show(q)`` places the robot's meshes at joint positions ``q`` (rad, model
  order) and extends the tool trail;
* ``set_markers(markers)`` draws visualization_msgs markers (``scene.marker_shapes``);
* ``set_visible(name, flag)`` shows or hides one part (``ROBOT``, ``WORLD``, ``MARKERS``, ``TRAIL``).

Scene tree (meshcat paths): ``/l8/robot/<geometry>/<part>``,
``/l8/world/<object>``, ``/l8/markers/<ns>/<id>/<k>``, ``/l8/trail``. Every
position under ``/l8`` is a world position (m); ``/l8`` itself is shifted by
``-camera.target`` so that the camera, which always looks at the meshcat
origin, looks at the workspace. Robot frames: the Pinocchio model's root
(``base_link``) sits at ``base_offset`` in the world, world-aligned.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import zmq
from numpy.typing import ArrayLike

with warnings.catch_warnings():
    # meshcat 0.3.2 imports pyzmq's deprecated eventloop shim; nothing here uses it.
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.visualizer import ViewerWindow

from .collada import ColladaError, load_collada
from .errors import WebViewerError
from .scene import ADD, DELETE, DELETEALL, CameraView, MarkerError, Shape, Trail, marker_shapes, translation

ROOT = "/l8"
ROBOT = "robot"
WORLD = "world"
MARKERS = "markers"
TRAIL = "trail"
#: Tool frame whose path the trail follows.
TOOL_FRAME = "tool0"
#: Trail colour (RGBA).
TRAIL_RGBA = (0.55, 0.2, 0.85, 1.0)
#: Side of the square slab drawn for a floor plane, m.
FLOOR_SIDE = 6.0
#: Background gradient (RGB in [0, 1]).
BACKGROUND_TOP = (0.97, 0.97, 0.98)
BACKGROUND_BOTTOM = (0.80, 0.82, 0.86)


#: How long one command may wait for the server's answer, ms.
COMMAND_TIMEOUT_MS = 5000


class ViewerError(WebViewerError, RuntimeError):
    """The scene cannot be built (unknown frame) or the server stopped answering."""


class ServerConnection(ViewerWindow):
    """meshcat's ZeroMQ client with timeouts: a dead server raises ViewerError instead of blocking forever."""

    def __init__(self, zmq_url: str, timeout_ms: int = COMMAND_TIMEOUT_MS) -> None:
        self.server_proc = None
        self.zmq_url = zmq_url
        self.web_url = ""
        self._timeout_ms = timeout_ms
        self.connect_zmq()

    def connect_zmq(self) -> None:
        self.zmq_socket = self.context.socket(zmq.REQ)
        self.zmq_socket.setsockopt(zmq.RCVTIMEO, self._timeout_ms)
        self.zmq_socket.setsockopt(zmq.SNDTIMEO, self._timeout_ms)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.zmq_socket.connect(self.zmq_url)

    def send(self, command: Any) -> None:
        try:
            super().send(command)
        except zmq.Again:
            raise ViewerError(f"meshcat server at {self.zmq_url} did not answer within {self._timeout_ms} ms") from None

    def close(self) -> None:
        """Close the socket (the server keeps running)."""
        self.zmq_socket.close(linger=0)


def client(zmq_url: str) -> meshcat.Visualizer:
    """A meshcat client of a running server (``ServerConnection``: commands time out instead of hanging)."""
    return meshcat.Visualizer(window=ServerConnection(zmq_url))


def colour_int(rgba: Sequence[float]) -> int:
    """0xRRGGBB of an RGB(A) colour in [0, 1]."""
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def material(rgba: Sequence[float]) -> mg.MeshLambertMaterial:
    """A matte material of colour ``rgba`` (transparent when alpha < 1)."""
    alpha = float(rgba[3]) if len(rgba) > 3 else 1.0
    return mg.MeshLambertMaterial(color=colour_int(rgba), opacity=alpha, transparent=alpha < 1.0)


#: Unit geometries the marker shapes are scaled from (see ``scene.Shape``).
_UNIT_GEOMETRY = {
    "sphere": lambda: mg.Sphere(0.5),
    "box": lambda: mg.Box([1.0, 1.0, 1.0]),
    "cylinder": lambda: mg.Cylinder(1.0, 0.5),
    "cone": lambda: mg.Cylinder(1.0, radiusTop=0.0, radiusBottom=0.5),
}


def _lines(points: np.ndarray, rgba: Sequence[float]) -> mg.LineSegments:
    positions = np.asarray(points, dtype=np.float32).reshape(-1, 3).T
    return mg.LineSegments(mg.PointsGeometry(positions), mg.LineBasicMaterial(color=colour_int(rgba), linewidth=2))


class WebViewer:
    """The lab's scene in a meshcat server, updated from joint positions and markers.

    ``robot``: a Pinocchio ``RobotWrapper`` with a visual model (e.g.
    ``robot_model.getRobotModel()``); ``base_offset``: world position of its
    root, m; ``world``: an object with ``objects`` (``world_description.World``)
    or None.
    """

    def __init__(
        self,
        zmq_url: str,
        robot: pin.RobotWrapper,
        base_offset: ArrayLike,
        world: Any | None = None,
        camera: CameraView = CameraView(),
        trail: Trail | None = None,
    ) -> None:
        self._connection = ServerConnection(zmq_url)
        self.vis = meshcat.Visualizer(window=self._connection)
        self._model = robot.model
        self._data = self._model.createData()
        self._visual_model = robot.visual_model
        self._visual_data = pin.GeometryData(self._visual_model)
        self._base = translation(base_offset)
        if not self._model.existFrame(TOOL_FRAME):
            raise ViewerError(f"robot model has no frame {TOOL_FRAME!r} for the trail")
        self._tool = self._model.getFrameId(TOOL_FRAME)
        self._camera = camera
        self._trail = trail or Trail()
        self._markers: dict[tuple[str, int], list[tuple[str, tuple[float, float, float, float], np.ndarray]]] = {}
        #: Problems met while building the scene (the caller logs them).
        self.warnings: list[str] = []
        #: Meshes sent for the robot and the world (a browser showing the whole scene holds at least these).
        self.mesh_count = 0
        self._build()
        if world is not None:
            self.set_world(world)

    # ------------------------------------------------------------------ building

    def _build(self) -> None:
        # The camera and background first: a browser that connects gets the scene tree in
        # creation order, so it frames the view before the (large) meshes arrive.
        self._set_camera()
        self.vis[ROOT].delete()
        self.vis[ROOT].set_transform(translation(-np.asarray(self._camera.target)))
        self._load_robot()

    def _set_camera(self) -> None:
        camera = self.vis["/Cameras/default/rotated/<object>"]
        camera.set_property("position", self._camera.meshcat_position())
        camera.set_property("fov", float(self._camera.fov))
        background = self.vis["/Background"]
        background.set_property("top_color", list(BACKGROUND_TOP))
        background.set_property("bottom_color", list(BACKGROUND_BOTTOM))
        # meshcat's axes and grid sit at its origin, here the camera target: the world's floor replaces them.
        self.vis["/Axes"].set_property("visible", False)
        self.vis["/Grid"].set_property("visible", False)

    def _load_robot(self) -> None:
        for geometry in self._visual_model.geometryObjects:
            node = self.vis[f"{ROOT}/{ROBOT}/{geometry.name}"]
            for index, (mesh, mat) in enumerate(self._meshes(geometry)):
                node[str(index)].set_object(mesh, mat)
                self.mesh_count += 1

    def _meshes(self, geometry: pin.GeometryObject) -> list[tuple[mg.Geometry, mg.Material]]:
        """meshcat geometries (with materials) of one visual geometry object, in its own frame."""
        path = Path(geometry.meshPath) if geometry.meshPath else None
        scale = np.asarray(geometry.meshScale, dtype=float)
        colour = tuple(float(c) for c in geometry.meshColor)
        if path is None or not path.is_file():
            self.warnings.append(f"visual {geometry.name}: no mesh file ({geometry.meshPath!r}), not drawn")
            return []
        suffix = path.suffix.lower()
        if suffix == ".dae":
            try:
                return [
                    (mg.TriangularMeshGeometry(p.vertices, p.faces), material(p.rgba))
                    for p in load_collada(path, scale)
                ]
            except ColladaError as exc:
                self.warnings.append(f"visual {geometry.name}: {exc}; drawn with meshcat's own .dae loader")
                return [(mg.DaeMeshGeometry.from_file(str(path)), material(colour))]
        if suffix == ".stl":
            return [(mg.StlMeshGeometry.from_file(str(path)), material(colour))]
        if suffix == ".obj":
            return [(mg.ObjMeshGeometry.from_file(str(path)), material(colour))]
        self.warnings.append(f"visual {geometry.name}: mesh format {suffix} not supported, not drawn")
        return []

    def _load_world(self, world: Any) -> None:
        for obj in world.objects:
            node = self.vis[f"{ROOT}/{WORLD}/{obj.name}"]
            position = np.asarray(obj.position, dtype=float)
            if obj.shape == "box":
                node.set_object(mg.Box(list(obj.size)), material(obj.rgba))
                node.set_transform(translation(position))
            elif obj.shape == "cylinder":
                node.set_object(mg.Cylinder(obj.height, obj.radius), material(obj.rgba))
                # meshcat's cylinder axis is y; the world's cylinders stand along z.
                node.set_transform(translation(position) @ _y_to_z())
            elif obj.shape == "plane":
                node.set_object(mg.Box([FLOOR_SIDE, FLOOR_SIDE, 0.01]), material(obj.rgba))
                node.set_transform(translation(position - np.array([0.0, 0.0, 0.005])))
            else:
                self.warnings.append(f"world object {obj.name}: shape {obj.shape!r} not drawn")
                continue
            self.mesh_count += 1

    # ------------------------------------------------------------------ updates

    def set_world(self, world: Any) -> None:
        """Draw the static objects of ``world`` (replacing those drawn before)."""
        self.vis[f"{ROOT}/{WORLD}"].delete()
        self._load_world(world)

    def show(self, q: np.ndarray) -> bool:
        """Place the robot at joint positions ``q`` (rad, model order) and extend the trail; True if the trail grew."""
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, self._visual_model, self._visual_data)
        for geometry, placement in zip(self._visual_model.geometryObjects, self._visual_data.oMg):
            self.vis[f"{ROOT}/{ROBOT}/{geometry.name}"].set_transform(self._base @ placement.homogeneous)
        tool = self._base @ pin.updateFramePlacement(model, data, self._tool).homogeneous
        return self._trail.add(tool[:3, 3])

    def tool_position(self) -> np.ndarray:
        """World position (m) of the tool frame at the last ``show``."""
        return (self._base @ self._data.oMf[self._tool].homogeneous)[:3, 3]

    def draw_trail(self) -> None:
        """Send the trail (call at a low rate: the whole line goes out each time)."""
        if len(self._trail) >= 2:
            points = self._trail.points()
            segments = np.repeat(points, 2, axis=0)[1:-1]
            self.vis[f"{ROOT}/{TRAIL}"].set_object(_lines(segments, TRAIL_RGBA))

    def set_markers(self, markers: Iterable[Any]) -> list[str]:
        """Apply visualization_msgs markers (ADD, DELETE, DELETEALL); the problems met, one line each."""
        problems = []
        for marker in markers:
            key = (str(marker.ns), int(marker.id))
            if marker.action == DELETEALL:
                self.vis[f"{ROOT}/{MARKERS}"].delete()
                self._markers.clear()
            elif marker.action == DELETE:
                self._delete_marker(key)
            elif marker.action == ADD:
                try:
                    self._draw_marker(key, marker_shapes(marker))
                except MarkerError as exc:
                    problems.append(str(exc))
            else:
                problems.append(f"marker {key[0]}/{key[1]}: action {marker.action} not supported")
        return problems

    def _delete_marker(self, key: tuple[str, int]) -> None:
        if self._markers.pop(key, None) is not None:
            self.vis[f"{ROOT}/{MARKERS}/{key[0]}/{key[1]}"].delete()

    def _draw_marker(self, key: tuple[str, int], shapes: list[Shape]) -> None:
        """Send only what changed: the object when its kind or colour changes, else the transform."""
        drawn = self._markers.get(key, [])
        if len(drawn) != len(shapes):
            self._delete_marker(key)
            drawn = []
        node = self.vis[f"{ROOT}/{MARKERS}/{key[0]}/{key[1]}"]
        updated = []
        for index, shape in enumerate(shapes):
            previous = drawn[index] if index < len(drawn) else None
            child = node[str(index)]
            if shape.kind == "lines":
                points = np.asarray(shape.points)
                if previous is None or previous[1] != shape.rgba or not np.array_equal(previous[2], points):
                    child.set_object(_lines(points, shape.rgba))
                updated.append((shape.kind, shape.rgba, points))
                continue
            if previous is None or previous[0] != shape.kind or previous[1] != shape.rgba:
                child.set_object(_UNIT_GEOMETRY[shape.kind](), material(shape.rgba))
                previous = None
            if previous is None or not np.array_equal(previous[2], shape.transform):
                child.set_transform(shape.transform)
            updated.append((shape.kind, shape.rgba, shape.transform))
        self._markers[key] = updated

    def set_visible(self, part: str, visible: bool) -> None:
        """Show or hide ``ROBOT``, ``WORLD``, ``MARKERS`` or ``TRAIL``."""
        if part not in (ROBOT, WORLD, MARKERS, TRAIL):
            raise ValueError(f"unknown part {part!r}; parts: {[ROBOT, WORLD, MARKERS, TRAIL]}")
        self.vis[f"{ROOT}/{part}"].set_property("visible", bool(visible))

    def close(self) -> None:
        """Close the connection to the server (the server keeps running)."""
        self._connection.close()


def scene_ready_expression(mesh_count: int) -> str:
    """JavaScript, true in a meshcat page once it holds ``mesh_count`` meshes and the viewer's camera (tests, docs)."""
    return (
        "(() => { if (typeof viewer === 'undefined') return 0; let n = 0;"
        " viewer.scene.traverse(o => { if (o.isMesh) n++; });"
        f" return (n >= {int(mesh_count)} && Math.abs(viewer.camera.fov - {CameraView().fov}) < 1e-6) ? n : 0; }})()"
    )


def scene_paths_expression() -> str:
    """JavaScript listing the meshcat paths under ``/l8`` that hold an object (for tests)."""
    return (
        "(() => { const out = []; const walk = (node, path) => {"
        " for (const [name, child] of Object.entries(node.children)) {"
        " const p = path + '/' + name; if (name === '<object>') out.push(path); else walk(child, p); } };"
        " walk(viewer.scene_tree.find(['l8']), '/l8'); return out; })()"
    )


def _y_to_z() -> np.ndarray:
    """4x4 rotation by +90 deg about x: meshcat's y axis onto the world's z."""
    return np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
