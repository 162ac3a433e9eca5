"""The planner's obstacles: an ordered, uniquely named list queried for all points at once.

Boxes and vertical cylinders (``PrismObstacle``) are packed into one
``VerticalPrisms`` batch, so a tick costs one vectorised pass whatever their
number; any other ``ConvexObstacle`` is queried on its own. Query results are
in the list's order (column i = obstacle i).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from .convex_obstacles import ConvexObstacle, PrismObstacle
from .vertical_prisms import Proximity, VerticalPrisms


def _check(obstacle: object) -> None:
    if not isinstance(obstacle, ConvexObstacle):
        raise TypeError(f"an obstacle needs a name and proximity(points), got {type(obstacle).__name__}")


class ObstacleCollection:
    """Ordered obstacles with unique names (world frame)."""

    def __init__(self, obstacles: Iterable[ConvexObstacle] = ()) -> None:
        self._obstacles: list[ConvexObstacle] = []
        self._rebuild()
        for obstacle in obstacles:
            self.add(obstacle)

    def __len__(self) -> int:
        return len(self._obstacles)

    @property
    def obstacles(self) -> tuple[ConvexObstacle, ...]:
        """The obstacles, in query order."""
        return tuple(self._obstacles)

    @property
    def names(self) -> tuple[str, ...]:
        """Their names, in query order."""
        return self._names

    def add(self, obstacle: ConvexObstacle) -> None:
        """Append an obstacle; its name must be new."""
        _check(obstacle)
        if obstacle.name in self._names:
            raise ValueError(f"an obstacle named {obstacle.name!r} already exists")
        self._obstacles.append(obstacle)
        self._rebuild()

    def put(self, obstacle: ConvexObstacle) -> None:
        """Replace the obstacle of the same name in place, or append it if there is none."""
        _check(obstacle)
        if obstacle.name in self._names:
            self._obstacles[self._names.index(obstacle.name)] = obstacle
        else:
            self._obstacles.append(obstacle)
        self._rebuild()

    def remove(self, name: str) -> None:
        """Remove the obstacle called ``name`` (KeyError if there is none)."""
        self._obstacles.pop(self.index(name))
        self._rebuild()

    def clear(self) -> None:
        """Remove every obstacle."""
        self._obstacles.clear()
        self._rebuild()

    def index(self, name: str) -> int:
        """Position of the obstacle called ``name`` (KeyError if there is none)."""
        try:
            return self._names.index(name)
        except ValueError:
            raise KeyError(f"no obstacle named {name!r}; obstacles: {list(self._names)}") from None

    def get(self, name: str) -> ConvexObstacle:
        """The obstacle called ``name`` (KeyError if there is none)."""
        return self._obstacles[self.index(name)]

    def proximity(self, points: np.ndarray) -> Proximity:
        """Closest points of every obstacle to every point ((n, 3), m): arrays (n, m[, 3])."""
        batched = self._prisms.proximity(points)
        if not self._others:
            return batched
        n_points, n_obstacles = batched.distance.shape[0], len(self._obstacles)
        result = Proximity(
            np.empty((n_points, n_obstacles)),
            np.empty((n_points, n_obstacles, 3)),
            np.empty((n_points, n_obstacles, 3)),
            np.empty((n_points, n_obstacles)),
        )
        for target, source in zip(result, batched):
            target[:, self._prism_columns] = source
        for column, obstacle in self._others:
            for target, source in zip(result, obstacle.proximity(points)):
                target[:, column] = source
        return result

    def _rebuild(self) -> None:
        """Names, the prism batch and the list of other obstacles after a change."""
        self._names = tuple(obstacle.name for obstacle in self._obstacles)
        prisms = [(i, obstacle) for i, obstacle in enumerate(self._obstacles) if isinstance(obstacle, PrismObstacle)]
        columns = [i for i, _ in prisms]
        parameters = [obstacle.prism_parameters() for _, obstacle in prisms]
        self._prism_columns = np.array(columns, dtype=int)
        self._prisms = VerticalPrisms(
            np.array([p[0] for p in parameters]).reshape(-1, 3),
            np.array([p[1] for p in parameters]).reshape(-1, 2),
            np.array([p[2] for p in parameters], dtype=float),
            np.array([p[3] for p in parameters], dtype=float),
        )
        self._others = [(i, o) for i, o in enumerate(self._obstacles) if not isinstance(o, PrismObstacle)]
