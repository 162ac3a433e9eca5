"""spawn_world: the bodies PyBullet gets, checked by casting rays at them (the world file's numbers)."""

from __future__ import annotations

import pybullet as pb
import pytest

from ros_impedance_controller.world_builder import spawn_world
from ros_impedance_controller.world_description import load_world


@pytest.fixture()
def client():
    handle = pb.connect(pb.DIRECT)
    yield handle
    pb.disconnect(physicsClientId=handle)


def _surface_below(client: int, x: float, y: float) -> tuple[int, float]:
    """(body hit, height m) of the first surface under (x, y), from a ray cast down from z = 3 m."""
    body, _link, fraction, position, _normal = pb.rayTest([x, y, 3.0], [x, y, -1.0], physicsClientId=client)[0]
    assert fraction < 1.0, f"nothing under ({x}, {y})"
    return body, position[2]


def test_tavolo_obstacles_bodies_are_static_and_where_the_file_puts_them(client: int) -> None:
    world = load_world("tavolo_obstacles")
    bodies = spawn_world(client, world)
    assert sorted(bodies) == sorted(o.name for o in world.objects)
    for obj in world.objects:
        assert pb.getDynamicsInfo(bodies[obj.name], -1, physicsClientId=client)[0] == 0.0, obj.name
        position, orientation = pb.getBasePositionAndOrientation(bodies[obj.name], physicsClientId=client)
        assert position == pytest.approx(obj.position, abs=1e-12)
        assert orientation == pytest.approx((0.0, 0.0, 0.0, 1.0), abs=1e-12)


@pytest.mark.parametrize(
    ("x", "y", "hit", "height"),
    [
        (0.125, 0.75, "cube", 0.975 + 0.125),  # cube top: centre z + side / 2
        (0.24, 0.86, "cube", 1.1),  # just inside a corner of the 0.25 m cube
        (0.6, 0.25, "cylinder", 1.0 + 0.15),  # cylinder top: centre z + height / 2
        (0.6 + 0.12, 0.25, "cylinder", 1.15),  # 0.12 m off the axis: within the 0.125 m radius
        (0.6 + 0.0884, 0.25 + 0.0884, "cylinder", 1.15),  # on a diagonal, 0.125 m * 0.99995 off the axis
        (0.6 + 0.13, 0.25, "table_top", 0.85 + 0.02),  # past the radius: the table top
        (0.6 + 0.0893, 0.25 + 0.0893, "table_top", 0.87),  # diagonal 0.1263 m: outside (not a box)
        (1.5, 1.5, "floor", 0.0),  # off the table: the floor plane
    ],
)
def test_surfaces_are_at_the_heights_of_the_file(client: int, x: float, y: float, hit: str, height: float) -> None:
    bodies = spawn_world(client, load_world("tavolo_obstacles"))
    body, z = _surface_below(client, x, y)
    assert body == bodies[hit]
    assert z == pytest.approx(height, abs=1e-6)


def test_empty_world_is_a_floor_at_zero_everywhere(client: int) -> None:
    bodies = spawn_world(client, load_world("empty"))
    assert list(bodies) == ["floor"]
    for x, y in ((0.0, 0.0), (0.5, 0.35), (-3.0, 4.0)):
        assert _surface_below(client, x, y) == (bodies["floor"], pytest.approx(0.0, abs=1e-9))
