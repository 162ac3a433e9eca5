"""A minimal COLLADA (.dae) reader: triangle meshes with their diffuse colours (no rospy).

meshcat's browser side merges every sub-mesh of a .dae file into one
geometry and then pairs materials with the wrong groups: on the UR5's meshes
the dark joint housings disappear and only the blue caps and the grey tubes
remain. This reader turns a .dae file into one ``MeshPart`` per (geometry,
material): plain triangle lists that meshcat shows as they are, coloured
with the material's diffuse colour.

Supported: ``<triangles>`` (and ``<polylist>`` / ``<polygons>`` made of
triangles) with a ``VERTEX`` input, node ``<matrix>`` / ``<translate>`` /
``<rotate>`` / ``<scale>`` transforms, ``<unit meter>``. Up axis: the
vertices are returned in the file's own axes, as URDF tools expect (ROS
meshes are exported Z_UP). Anything else raises ColladaError.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import WebViewerError

_NS = "{http://www.collada.org/2005/11/COLLADASchema}"
#: Colour of a material without a diffuse colour (RGBA).
DEFAULT_RGBA: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)


class ColladaError(WebViewerError, ValueError):
    """A .dae file this reader cannot turn into triangle meshes."""


@dataclass(frozen=True)
class MeshPart:
    """Triangles of one material: ``vertices`` (n, 3) in m in the file's frame, ``faces`` (m, 3) indices."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    rgba: tuple[float, float, float, float]


def _tag(name: str) -> str:
    return _NS + name


def _floats(text: str | None) -> np.ndarray:
    return np.array((text or "").split(), dtype=float)


def _ref(url: str) -> str:
    return url[1:] if url.startswith("#") else url


def _material_colours(root: ET.Element) -> dict[str, tuple[float, float, float, float]]:
    """material id -> diffuse RGBA (from its effect)."""
    effects: dict[str, tuple[float, float, float, float]] = {}
    for effect in root.iter(_tag("effect")):
        diffuse = effect.find(f".//{_tag('diffuse')}/{_tag('color')}")
        if diffuse is not None:
            values = _floats(diffuse.text)
            if values.size >= 3:
                alpha = float(values[3]) if values.size >= 4 else 1.0
                effects[effect.get("id", "")] = (float(values[0]), float(values[1]), float(values[2]), alpha)
    colours = {}
    for material in root.iter(_tag("material")):
        instance = material.find(_tag("instance_effect"))
        if instance is not None:
            colours[material.get("id", "")] = effects.get(_ref(instance.get("url", "")), DEFAULT_RGBA)
    return colours


def _node_matrix(node: ET.Element) -> np.ndarray:
    """The 4x4 transform of a ``<node>`` (its transform elements, in order)."""
    matrix = np.eye(4)
    for child in node:
        if child.tag == _tag("matrix"):
            matrix = matrix @ _floats(child.text).reshape(4, 4)
        elif child.tag == _tag("translate"):
            step = np.eye(4)
            step[:3, 3] = _floats(child.text)[:3]
            matrix = matrix @ step
        elif child.tag == _tag("scale"):
            matrix = matrix @ np.diag([*_floats(child.text)[:3], 1.0])
        elif child.tag == _tag("rotate"):
            axis_angle = _floats(child.text)
            matrix = matrix @ _rotation(axis_angle[:3], np.radians(axis_angle[3]))
    return matrix


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    step = np.eye(4)
    step[:3, :3] = np.eye(3) + s * k + (1.0 - c) * (k @ k)
    return step


def _positions(mesh: ET.Element, where: str) -> dict[str, np.ndarray]:
    """``<vertices>`` id -> (n, 3) positions of a ``<mesh>``."""
    sources = {}
    for source in mesh.findall(_tag("source")):
        array = source.find(_tag("float_array"))
        if array is not None:
            sources[source.get("id", "")] = _floats(array.text)
    vertices = {}
    for element in mesh.findall(_tag("vertices")):
        for item in element.findall(_tag("input")):
            if item.get("semantic") == "POSITION":
                data = sources.get(_ref(item.get("source", "")))
                if data is None or data.size % 3:
                    raise ColladaError(f"{where}: positions of {element.get('id')} are not xyz triples")
                vertices[element.get("id", "")] = data.reshape(-1, 3)
    return vertices


def _triangle_indices(primitive: ET.Element, where: str) -> tuple[str, np.ndarray]:
    """(vertices id, (m, 3) vertex indices) of a ``<triangles>`` / ``<polylist>`` / ``<polygons>``."""
    inputs = primitive.findall(_tag("input"))
    stride = max(int(i.get("offset", "0")) for i in inputs) + 1
    vertex_input = next((i for i in inputs if i.get("semantic") == "VERTEX"), None)
    if vertex_input is None:
        kind = primitive.tag.rpartition("}")[2]
        raise ColladaError(f"{where}: a {kind} without a VERTEX input")
    offset = int(vertex_input.get("offset", "0"))
    if primitive.tag == _tag("polylist"):
        counts = _floats(getattr(primitive.find(_tag("vcount")), "text", ""))
        if counts.size and np.any(counts != 3):
            raise ColladaError(f"{where}: polygons with more than 3 corners are not supported")
    index_text = " ".join(p.text or "" for p in primitive.findall(_tag("p")))
    indices = np.array(index_text.split(), dtype=np.int64)
    if indices.size % (3 * stride):
        raise ColladaError(f"{where}: index list is not a whole number of triangles")
    corners = indices.reshape(-1, stride)[:, offset]
    return _ref(vertex_input.get("source", "")), corners.reshape(-1, 3)


def _geometry_parts(geometry: ET.Element, where: str) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(material symbol, vertices, faces) per primitive of a ``<geometry>``; vertices compacted per part."""
    mesh = geometry.find(_tag("mesh"))
    if mesh is None:
        return []
    positions = _positions(mesh, where)
    parts = []
    for kind in ("triangles", "polylist", "polygons"):
        for primitive in mesh.findall(_tag(kind)):
            source, corners = _triangle_indices(primitive, where)
            if source not in positions:
                raise ColladaError(f"{where}: unknown vertex source {source!r}")
            used, faces = np.unique(corners, return_inverse=True)
            parts.append((primitive.get("material", ""), positions[source][used], faces.reshape(-1, 3)))
    return parts


def load_collada(path: Path | str, scale: np.ndarray | None = None) -> list[MeshPart]:
    """The triangle meshes of a .dae file, in m (``<unit>`` and ``scale`` applied), with node transforms.

    Raises ColladaError when the file cannot be read or uses an unsupported feature.
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ColladaError(f"cannot read {path.name}: {exc}") from None
    unit = root.find(f"{_tag('asset')}/{_tag('unit')}")
    meter = float(unit.get("meter", "1")) if unit is not None else 1.0
    factors = meter * (np.ones(3) if scale is None else np.asarray(scale, dtype=float))
    colours = _material_colours(root)
    geometries = {g.get("id", ""): g for g in root.iter(_tag("geometry"))}
    parts: list[MeshPart] = []

    def visit(node: ET.Element, parent: np.ndarray) -> None:
        matrix = parent @ _node_matrix(node)
        for instance in node.findall(_tag("instance_geometry")):
            geometry = geometries.get(_ref(instance.get("url", "")))
            if geometry is None:
                raise ColladaError(f"{path.name}: missing geometry {instance.get('url')}")
            bindings = {
                m.get("symbol", ""): _ref(m.get("target", "")) for m in instance.iter(_tag("instance_material"))
            }
            for symbol, vertices, faces in _geometry_parts(geometry, path.name):
                placed = vertices @ matrix[:3, :3].T + matrix[:3, 3]
                rgba = colours.get(bindings.get(symbol, symbol), DEFAULT_RGBA)
                parts.append(MeshPart(f"{geometry.get('id')}_{len(parts)}", placed * factors, faces, rgba))
        for child in node.findall(_tag("node")):
            visit(child, matrix)

    for scene in root.iter(_tag("visual_scene")):
        for node in scene.findall(_tag("node")):
            visit(node, np.eye(4))
    if not parts:
        raise ColladaError(f"{path.name}: no triangle mesh found")
    return parts
