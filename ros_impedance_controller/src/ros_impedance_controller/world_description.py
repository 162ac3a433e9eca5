"""World descriptions: static boxes, vertical cylinders and a floor, from YAML (no rospy).

A world file (``worlds/<name>.yaml`` of this package) holds::

    objects:
      - name: table_top
        shape: box            # box | cylinder | plane
        size: [1.0, 0.8, 0.04]  # box: full side lengths along world x, y, z, m
        position: [0.5, 0.4, 0.85]  # centre in the world frame, m
        rgba: [0.6, 0.4, 0.2, 1.0]  # optional colour
        obstacle: false       # optional: true for the planner's obstacles
      - name: cylinder
        shape: cylinder       # axis along world z
        radius: 0.125
        height: 0.3
        position: [0.6, 0.25, 1.0]
        obstacle: true
      - name: floor
        shape: plane          # the plane z = position[2], normal +z

Every object is static and world-aligned.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .errors import ImpedanceControllerError
from .finite import all_finite

#: Folder of the world files shipped with this package.
WORLDS_DIR: Path = Path(__file__).resolve().parents[2] / "worlds"

SHAPES: tuple[str, ...] = ("box", "cylinder", "plane")
_DEFAULT_RGBA: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1.0)


class WorldError(ImpedanceControllerError, ValueError):
    """A world name or file that cannot be used."""


@dataclass(frozen=True)
class WorldObject:
    """One static, world-aligned object. Lengths in m, world frame."""

    name: str
    shape: str
    position: tuple[float, float, float]
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.0
    height: float = 0.0
    rgba: tuple[float, float, float, float] = _DEFAULT_RGBA
    obstacle: bool = False

    @property
    def half_extents(self) -> np.ndarray:
        """Half sizes along world x, y, z (m) of the object's bounding box (a plane has none)."""
        if self.shape == "box":
            return np.asarray(self.size) / 2.0
        if self.shape == "cylinder":
            return np.array([self.radius, self.radius, self.height / 2.0])
        raise WorldError(f"object {self.name!r}: a {self.shape} has no extent")


@dataclass(frozen=True)
class World:
    """A named set of static objects."""

    name: str
    objects: tuple[WorldObject, ...]

    @property
    def obstacles(self) -> tuple[WorldObject, ...]:
        """The objects marked ``obstacle: true``."""
        return tuple(o for o in self.objects if o.obstacle)

    def get(self, name: str) -> WorldObject:
        """The object called ``name``; WorldError if there is none."""
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise WorldError(f"world {self.name!r} has no object {name!r}; it has {[o.name for o in self.objects]}")


def available_worlds() -> list[str]:
    """Names of the world files shipped with this package."""
    return sorted(p.stem for p in WORLDS_DIR.glob("*.yaml"))


def world_path(name_or_path: str) -> Path:
    """The file of a shipped world name (``tavolo``) or an explicit ``.yaml`` path."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml"):
        if not candidate.is_file():
            raise WorldError(f"world file not found: {name_or_path}")
        return candidate
    path = WORLDS_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        raise WorldError(f"unknown world {name_or_path!r}; shipped worlds: {available_worlds()}")
    return path


def load_world(name_or_path: str) -> World:
    """Parse and check a world by shipped name or file path; WorldError names the bad entry."""
    path = world_path(name_or_path)
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict) or not isinstance(data.get("objects", []), list):
        raise WorldError(f"world {path.name}: expected a mapping with an 'objects' list")
    objects = tuple(_parse_object(path.name, i, entry) for i, entry in enumerate(data.get("objects", [])))
    names = [o.name for o in objects]
    if len(set(names)) != len(names):
        raise WorldError(f"world {path.name}: repeated object names in {names}")
    return World(name=path.stem, objects=objects)


def _floats(where: str, key: str, value: object, size: int, positive: bool = False) -> tuple[float, ...]:
    try:
        array = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise WorldError(f"{where}: {key} must be {size} numbers, got {value!r}") from None
    if array.size != size or not all_finite(array.tolist()):
        raise WorldError(f"{where}: {key} must be {size} finite numbers, got {value!r}")
    if positive and np.any(array <= 0.0):
        raise WorldError(f"{where}: {key} must be positive, got {value!r}")
    return tuple(float(v) for v in array)


def _parse_object(file_name: str, index: int, entry: object) -> WorldObject:
    if not isinstance(entry, dict):
        raise WorldError(f"world {file_name}: object #{index} must be a mapping, got {entry!r}")
    name = str(entry.get("name", f"object_{index}"))
    where = f"world {file_name}, object {name!r}"
    shape = entry.get("shape")
    if shape not in SHAPES:
        raise WorldError(f"{where}: shape must be one of {list(SHAPES)}, got {shape!r}")
    known = {"name", "shape", "position", "rgba", "obstacle", "size", "radius", "height"}
    extra = sorted(set(entry) - known)
    if extra:
        raise WorldError(f"{where}: unknown keys {extra}")
    position = _floats(where, "position", entry.get("position", (0.0, 0.0, 0.0)), 3)
    rgba = _floats(where, "rgba", entry.get("rgba", _DEFAULT_RGBA), 4)
    obstacle = entry.get("obstacle", False)
    if not isinstance(obstacle, bool):
        raise WorldError(f"{where}: obstacle must be true or false, got {obstacle!r}")
    fields: dict = {"name": name, "shape": shape, "position": position, "rgba": rgba, "obstacle": obstacle}
    if shape == "box":
        fields["size"] = _floats(where, "size", entry.get("size"), 3, positive=True)
    elif shape == "cylinder":
        fields["radius"] = _floats(where, "radius", entry.get("radius"), 1, positive=True)[0]
        fields["height"] = _floats(where, "height", entry.get("height"), 1, positive=True)[0]
    return WorldObject(**fields)
