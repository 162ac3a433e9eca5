"""Closest points of many vertical prisms (boxes and vertical cylinders) to many points, in one pass.

All in one Cartesian frame (the planner uses the world frame), in m.

A vertical prism here is a cross-section in the xy plane times an interval
along z: the cross-section is either a rectangle of half-widths (a_x, a_y)
(an axis-aligned box) or a disk of radius R (a cylinder with its axis along
z). Both are stored for every prism, the unused one as UNBOUNDED, a huge
finite value that makes it a no-op and keeps the arithmetic exact and NaN-free.

The closest point of a convex set K to p is its Euclidean projection (the
lab's eq. 6). A box and a vertical cylinder are Cartesian products (interval
x interval x interval, disk x interval), and the projection onto a product is
the product of the projections. With rel = p - c:

    y_xy = disk_R(clip(rel_xy, -a, a)),  disk_R(v) = v R / max(||v||, R)
    y_z  = clip(rel_z, -h/2, h/2),       y = c + (y_xy, y_z)

where one of clip / disk_R is the identity. These formulas are exact for every
region (faces, side, caps, edges, rims, corners, over the axis); no iteration.

Inside or on a prism (distance <= CONTACT_TOLERANCE) the closest point is p
itself and the distance 0. For a finite, defined repulsion there the query
also gives the signed distance and an outward unit normal:

- outside: signed distance = distance > 0, normal = (p - y) / ||p - y||;
- inside or on it: signed distance = -(depth below the nearest face) <= 0,
  normal = that face's outward normal (the gradient of the signed distance
  wherever the nearest face is unique). Ties are broken in the order
  x faces, y faces, cylinder side, z faces (so a cylinder's side before its
  caps), the upper face before the lower; on a cylinder's axis the side's
  normal is +x.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

#: Distances at or below this (m) count as "on the obstacle" (rounding of the closed forms).
CONTACT_TOLERANCE: float = 1e-12

#: Half-width or radius of a cross-section that does not bound the prism, m.
UNBOUNDED: float = 1e300


class Proximity(NamedTuple):
    """Closest-point query result for n points and m obstacles (m axis absent for one obstacle).

    Attributes:
        distance: (n, m) distance to the obstacle, m; 0 inside or on it.
        closest_point: (n, m, 3) closest point y of the obstacle (y = p inside or on it).
        normal: (n, m, 3) unit vector: (p - y)/distance outside, outward normal of the
            nearest face inside or on the surface.
        signed_distance: (n, m) distance outside, minus the depth below the nearest face inside.
    """

    distance: np.ndarray
    closest_point: np.ndarray
    normal: np.ndarray
    signed_distance: np.ndarray


def as_points(points: np.ndarray) -> np.ndarray:
    """``points`` as a float (n, 3) array; a single point (3,) becomes (1, 3)."""
    array = np.asarray(points, dtype=float)
    if array.ndim == 1:
        array = array.reshape(1, -1)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"points must have shape (3,) or (n, 3), got {np.shape(points)}")
    return array


class VerticalPrisms:
    """m vertical prisms (boxes and vertical cylinders) queried together.

    Args:
        centers: (m, 3) centres, m.
        half_widths: (m, 2) half-widths of the rectangular cross-section (UNBOUNDED for a cylinder), m.
        radii: (m,) radii of the disk cross-section (UNBOUNDED for a box), m.
        half_heights: (m,) half-heights along z, m.
    """

    def __init__(self, centers: ArrayLike, half_widths: ArrayLike, radii: ArrayLike, half_heights: ArrayLike) -> None:
        self._centers = np.asarray(centers, dtype=float).reshape(-1, 3)
        count = self._centers.shape[0]
        self._half_widths = np.asarray(half_widths, dtype=float).reshape(count, 2)
        self._radii = np.asarray(radii, dtype=float).reshape(count)
        self._half_heights = np.asarray(half_heights, dtype=float).reshape(count)
        sizes = np.concatenate((self._half_widths.ravel(), self._radii, self._half_heights))
        if np.any(~(sizes > 0.0)) or not np.all(np.isfinite(self._centers)):
            raise ValueError("prism centres must be finite and their sizes positive")
        if np.any(np.minimum(self._half_widths.min(axis=1), self._radii) >= UNBOUNDED):
            raise ValueError("every prism needs a bounded cross-section (a rectangle or a disk)")
        self._upper = np.column_stack((self._half_widths, self._half_heights))
        self._lower = -self._upper

    def __len__(self) -> int:
        return self._centers.shape[0]

    def proximity(self, points: np.ndarray) -> Proximity:
        """Closest points of every prism to every point ((n, 3) or (3,), m): arrays (n, m[, 3])."""
        p = as_points(points)
        rel = p[:, None, :] - self._centers
        local = np.minimum(np.maximum(rel, self._lower), self._upper)  # rectangle and z interval
        radial = np.hypot(local[..., 0], local[..., 1])
        local[..., :2] *= (self._radii / np.maximum(radial, self._radii))[..., None]  # disk
        delta = rel - local
        distance = np.sqrt(np.einsum("ijk,ijk->ij", delta, delta))
        closest = local + self._centers
        normal = delta / np.maximum(distance, CONTACT_TOLERANCE)[..., None]
        signed = distance.copy()
        if distance.min(initial=np.inf) <= CONTACT_TOLERANCE:
            contact = distance <= CONTACT_TOLERANCE
            closest[contact] = np.broadcast_to(p[:, None, :], rel.shape)[contact]
            distance[contact] = 0.0
            normal[contact], signed[contact] = self._contact_normals(rel[contact], np.nonzero(contact)[1])
        return Proximity(distance, closest, normal, signed)

    def _contact_normals(self, rel: np.ndarray, prism: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Outward normal of the nearest face and signed distance for k points inside or on prisms."""
        radial = np.hypot(rel[:, 0], rel[:, 1])
        margins = np.column_stack(
            (
                self._half_widths[prism, 0] - np.abs(rel[:, 0]),
                self._half_widths[prism, 1] - np.abs(rel[:, 1]),
                self._radii[prism] - radial,
                self._half_heights[prism] - np.abs(rel[:, 2]),
            )
        )
        face = np.argmin(margins, axis=1)
        rows = np.arange(rel.shape[0])
        sign = np.where(rel >= 0.0, 1.0, -1.0)
        normal = np.zeros_like(rel)
        for axis, column in ((0, 0), (1, 1), (2, 3)):
            on_face = face == column
            normal[on_face, axis] = sign[on_face, axis]
        side = face == 2
        on_axis = side & (radial <= CONTACT_TOLERANCE)
        off_axis = side & ~on_axis
        normal[off_axis, :2] = rel[off_axis, :2] / radial[off_axis, None]
        normal[on_axis, 0] = 1.0
        return normal, -np.maximum(margins[rows, face], 0.0)
