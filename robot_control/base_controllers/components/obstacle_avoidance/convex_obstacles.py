"""Convex obstacles with closed-form closest points: axis-aligned box, vertical cylinder.

Everything is in one Cartesian frame (the planner uses the world frame), in m.

The closest point of a convex set K to a point p is the Euclidean projection
``y = argmin_{y in K} ||p - y||^2`` (the lab's eq. 6). Both shapes here are
Cartesian products of simple sets, and the projection onto a product is the
product of the projections:

- box = [lo_x, hi_x] x [lo_y, hi_y] x [lo_z, hi_z]: y = clip(p, lo, hi);
- vertical cylinder = disk(c_xy, R) x [c_z - h/2, c_z + h/2]:
  y_xy = c_xy + (p_xy - c_xy) min(1, R / ||p_xy - c_xy||), y_z = clip(p_z, ...).

These formulas are exact (side, caps, rims, edges, corners and points over
the cylinder's axis alike); no iteration is involved.

Inside or on an obstacle the closest point is p itself and the distance is 0
(a point within CONTACT_TOLERANCE of the surface counts as on it).
For a finite, defined repulsion there, each query also returns the signed
distance and an outward unit normal:

- outside: signed distance = distance > 0, normal = (p - y) / ||p - y||;
- inside or on the surface: signed distance = -(depth to the nearest face) <= 0
  and normal = outward normal of that face. The signed distance is the usual
  one for a convex set; the normal is its gradient wherever the nearest face
  is unique. Ties are broken deterministically (box: x before y before z, the
  upper face before the lower; cylinder: the side before the caps, the upper
  cap before the lower; a point on the axis of a cylinder whose side is
  nearest gets +x).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

#: Distances at or below this (m) count as "on the obstacle" (rounding of the closed forms).
CONTACT_TOLERANCE: float = 1e-12


class Proximity(NamedTuple):
    """Result of a closest-point query for n points (all arrays in the obstacle's frame, m).

    Attributes:
        distance: (n,) Euclidean distance to the obstacle, 0 inside or on it.
        closest_point: (n, 3) closest point y of the obstacle (y = p inside or on it).
        normal: (n, 3) unit vector: (p - y)/distance outside, outward normal of the
            nearest face inside or on the surface.
        signed_distance: (n,) distance outside, minus the depth below the nearest face inside.
    """

    distance: np.ndarray
    closest_point: np.ndarray
    normal: np.ndarray
    signed_distance: np.ndarray


@runtime_checkable
class ConvexObstacle(Protocol):
    """A closed convex obstacle that answers closest-point queries."""

    name: str

    def proximity(self, points: np.ndarray) -> Proximity:
        """Closest points of the obstacle to ``points`` ((n, 3), m)."""
        ...


def _as_points(points: np.ndarray) -> np.ndarray:
    """``points`` as a float (n, 3) array; a single point (3,) becomes (1, 3)."""
    array = np.asarray(points, dtype=float)
    if array.ndim == 1:
        array = array.reshape(1, -1)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"points must have shape (3,) or (n, 3), got {np.shape(points)}")
    return array


def _as_vector3(value: object, what: str) -> np.ndarray:
    vector = np.asarray(value, dtype=float).reshape(-1)
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise ValueError(f"{what} must be 3 finite numbers, got {value!r}")
    return vector


def _positive(value: float, what: str) -> float:
    number = float(value)
    if not np.isfinite(number) or number <= 0.0:
        raise ValueError(f"{what} must be a positive finite number, got {value!r}")
    return number


def _outside_normals(delta: np.ndarray, distance: np.ndarray) -> np.ndarray:
    """(p - y) / ||p - y|| where the distance exceeds the contact tolerance.

    Points within the tolerance get a meaningless value here; the callers
    overwrite it with the nearest face's normal.
    """
    return delta / np.maximum(distance, CONTACT_TOLERANCE)[:, None]


def _snap_contacts(p: np.ndarray, closest: np.ndarray, distance: np.ndarray, contact: np.ndarray) -> None:
    """Points within the contact tolerance are on the obstacle: y = p, distance 0 (in place)."""
    closest[contact] = p[contact]
    distance[contact] = 0.0


@dataclass(frozen=True, eq=False)
class BoxObstacle:
    """Axis-aligned box: centre (m) and full side lengths along x, y, z (m).

    Lab form (eq. 6): A y <= b with A = [I; -I], b = [hi; -lo].
    """

    center: np.ndarray
    size: np.ndarray
    name: str = "box"
    lower: np.ndarray = field(init=False, repr=False)
    upper: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        center = _as_vector3(self.center, "box centre")
        size = _as_vector3(self.size, "box size")
        if np.any(size <= 0.0):
            raise ValueError(f"box sides must be positive, got {size}")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "lower", center - 0.5 * size)
        object.__setattr__(self, "upper", center + 0.5 * size)

    @classmethod
    def cube(cls, side: float, center: np.ndarray, name: str = "cube") -> BoxObstacle:
        """A cube of the given side (m) centred at ``center`` (m)."""
        side = _positive(side, "cube side")
        return cls(center=center, size=np.full(3, side), name=name)

    def halfspaces(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, b) of the lab's linear description A y <= b (6 faces, outward normals as rows)."""
        a = np.vstack((np.eye(3), -np.eye(3)))
        b = np.concatenate((self.upper, -self.lower))
        return a, b

    def proximity(self, points: np.ndarray) -> Proximity:
        """Closest points: y = clip(p, lo, hi); inside: nearest face's outward normal."""
        p = _as_points(points)
        closest = np.minimum(np.maximum(p, self.lower), self.upper)
        delta = p - closest
        distance = np.sqrt(np.einsum("ij,ij->i", delta, delta))
        normal = _outside_normals(delta, distance)
        signed = distance.copy()
        contact = distance <= CONTACT_TOLERANCE
        if contact.any():
            _snap_contacts(p, closest, distance, contact)
            self._contact_normals(p[contact], normal, signed, contact)
        return Proximity(distance, closest, normal, signed)

    def _contact_normals(
        self, p: np.ndarray, normal: np.ndarray, signed: np.ndarray, contact: np.ndarray
    ) -> None:
        """Fill normal and signed distance of points inside or on the box (in place)."""
        to_upper = self.upper - p
        to_lower = p - self.lower
        upper_nearer = to_upper <= to_lower
        margin = np.where(upper_nearer, to_upper, to_lower)
        axis = np.argmin(margin, axis=1)
        rows = np.arange(p.shape[0])
        face_normal = np.zeros_like(p)
        face_normal[rows, axis] = np.where(upper_nearer[rows, axis], 1.0, -1.0)
        normal[contact] = face_normal
        signed[contact] = -np.maximum(margin[rows, axis], 0.0)


@dataclass(frozen=True, eq=False)
class CylinderObstacle:
    """Cylinder with its axis along z: centre (m, middle of the axis), radius (m), height (m).

    Lab form (eq. 6): ||C y + d|| <= f with C = [[1, 0, 0], [0, 1, 0]], d = -c_xy,
    f = R, plus the caps G y <= h: y_z <= c_z + h/2, -y_z <= -(c_z - h/2).
    """

    center: np.ndarray
    radius: float
    height: float
    name: str = "cylinder"

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _as_vector3(self.center, "cylinder centre"))
        object.__setattr__(self, "radius", _positive(self.radius, "cylinder radius"))
        object.__setattr__(self, "height", _positive(self.height, "cylinder height"))

    def second_order_cone(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(C, d, f) of the lab's side constraint ||C y + d|| <= f."""
        c = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        return c, -self.center[:2].copy(), self.radius

    def halfspaces(self) -> tuple[np.ndarray, np.ndarray]:
        """(G, h) of the two cap constraints G y <= h."""
        half = 0.5 * self.height
        g = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
        h = np.array([self.center[2] + half, -(self.center[2] - half)])
        return g, h

    def proximity(self, points: np.ndarray) -> Proximity:
        """Closest points: radial projection onto the disk times clip on the axis."""
        p = _as_points(points)
        half = 0.5 * self.height
        rel = p - self.center
        radial = np.hypot(rel[:, 0], rel[:, 1])
        scale = self.radius / np.maximum(radial, self.radius)
        closest = np.empty_like(p)
        closest[:, :2] = self.center[:2] + rel[:, :2] * scale[:, None]
        closest[:, 2] = self.center[2] + np.minimum(np.maximum(rel[:, 2], -half), half)
        delta = p - closest
        distance = np.sqrt(np.einsum("ij,ij->i", delta, delta))
        normal = _outside_normals(delta, distance)
        signed = distance.copy()
        contact = distance <= CONTACT_TOLERANCE
        if contact.any():
            _snap_contacts(p, closest, distance, contact)
            self._contact_normals(rel[contact], radial[contact], normal, signed, contact)
        return Proximity(distance, closest, normal, signed)

    def _contact_normals(
        self,
        rel: np.ndarray,
        radial: np.ndarray,
        normal: np.ndarray,
        signed: np.ndarray,
        contact: np.ndarray,
    ) -> None:
        """Fill normal and signed distance of points inside or on the cylinder (in place)."""
        side_margin = self.radius - radial
        cap_margin = 0.5 * self.height - np.abs(rel[:, 2])
        side_nearer = side_margin <= cap_margin
        face_normal = np.zeros_like(rel)
        on_axis = radial <= CONTACT_TOLERANCE
        radial_safe = np.where(on_axis, 1.0, radial)
        face_normal[:, 0] = np.where(on_axis, 1.0, rel[:, 0] / radial_safe)
        face_normal[:, 1] = np.where(on_axis, 0.0, rel[:, 1] / radial_safe)
        face_normal[~side_nearer, :2] = 0.0
        face_normal[~side_nearer, 2] = np.where(rel[~side_nearer, 2] >= 0.0, 1.0, -1.0)
        normal[contact] = face_normal
        signed[contact] = -np.maximum(np.where(side_nearer, side_margin, cap_margin), 0.0)
