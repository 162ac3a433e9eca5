"""Convex obstacles of the planner: axis-aligned box and vertical cylinder (world frame, m).

Each obstacle holds its parameters, gives the lab's constraint form of eq. 6
(A y <= b; ||C y + d|| <= f) for the reference solver, and answers
closest-point queries in closed form through ``VerticalPrisms`` (see there
for the formulas and for the behaviour inside and on an obstacle).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from ros_impedance_controller.finite import finite_vector

from .vertical_prisms import UNBOUNDED, Proximity, VerticalPrisms

__all__ = ["BoxObstacle", "ConvexObstacle", "CylinderObstacle", "PrismObstacle", "Proximity"]


@runtime_checkable
class ConvexObstacle(Protocol):
    """A closed convex obstacle that answers closest-point queries."""

    @property
    def name(self) -> str:
        """The obstacle's name (unique in a collection)."""
        ...

    def proximity(self, points: np.ndarray) -> Proximity:
        """Closest points of the obstacle to ``points`` ((n, 3), m)."""
        ...


def _as_vector3(value: object, what: str) -> np.ndarray:
    """``value`` as a finite float (3,) array; ValueError naming ``what`` otherwise."""
    return finite_vector(what, value, 3)


def _positive(value: float, what: str) -> float:
    number = float(value)
    if not np.isfinite(number) or number <= 0.0:
        raise ValueError(f"{what} must be a positive finite number, got {value!r}")
    return number


@runtime_checkable
class PrismObstacle(ConvexObstacle, Protocol):
    """An obstacle the planner can batch with others: a box or a vertical cylinder."""

    def prism_parameters(self) -> tuple[np.ndarray, np.ndarray, float, float]:
        """(centre (3,), rectangle half-widths (2,), disk radius, half-height) as in ``VerticalPrisms``."""
        ...


def _single(proximity: Proximity) -> Proximity:
    """A one-obstacle query result without its obstacle axis: (n,), (n, 3)."""
    return Proximity(*(array[:, 0] for array in proximity))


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
    _prism: VerticalPrisms = field(init=False, repr=False)

    def __post_init__(self) -> None:
        center = _as_vector3(self.center, "box centre")
        size = _as_vector3(self.size, "box size")
        if np.any(size <= 0.0):
            raise ValueError(f"box sides must be positive, got {size}")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "lower", center - 0.5 * size)
        object.__setattr__(self, "upper", center + 0.5 * size)
        object.__setattr__(self, "_prism", VerticalPrisms(*self.prism_parameters()))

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

    def prism_parameters(self) -> tuple[np.ndarray, np.ndarray, float, float]:
        """The box as a vertical prism: rectangular cross-section, no disk."""
        return self.center, 0.5 * self.size[:2], UNBOUNDED, 0.5 * float(self.size[2])

    def proximity(self, points: np.ndarray) -> Proximity:
        """Closest points to ``points`` ((n, 3) or (3,), m): y = clip(p, lo, hi); arrays (n,), (n, 3)."""
        return _single(self._prism.proximity(points))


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
    _prism: VerticalPrisms = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _as_vector3(self.center, "cylinder centre"))
        object.__setattr__(self, "radius", _positive(self.radius, "cylinder radius"))
        object.__setattr__(self, "height", _positive(self.height, "cylinder height"))
        object.__setattr__(self, "_prism", VerticalPrisms(*self.prism_parameters()))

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

    def prism_parameters(self) -> tuple[np.ndarray, np.ndarray, float, float]:
        """The cylinder as a vertical prism: disk cross-section, no rectangle."""
        return self.center, np.full(2, UNBOUNDED), self.radius, 0.5 * self.height

    def proximity(self, points: np.ndarray) -> Proximity:
        """Closest points to ``points`` ((n, 3) or (3,), m): radial projection x clip on the axis."""
        return _single(self._prism.proximity(points))
