"""Puts a ``World`` into a PyBullet client as static bodies (no rospy)."""

from __future__ import annotations

import pybullet as pb

from .world_description import World, WorldObject

#: Half thickness of the slab that stands for a plane (PyBullet's plane has no visual), m.
_PLANE_HALF_THICKNESS = 0.005
#: Half side of that slab, m.
_PLANE_HALF_SIDE = 5.0


def spawn_world(client: int, world: World) -> dict[str, int]:
    """Create every object of ``world`` as a static body; return name -> PyBullet body id."""
    return {obj.name: _spawn(client, obj) for obj in world.objects}


def _spawn(client: int, obj: WorldObject) -> int:
    position = list(obj.position)
    if obj.shape == "box":
        half = obj.half_extents.tolist()
        collision = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
        visual = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=list(obj.rgba), physicsClientId=client)
    elif obj.shape == "cylinder":
        collision = pb.createCollisionShape(
            pb.GEOM_CYLINDER, radius=obj.radius, height=obj.height, physicsClientId=client
        )
        visual = pb.createVisualShape(
            pb.GEOM_CYLINDER, radius=obj.radius, length=obj.height, rgbaColor=list(obj.rgba), physicsClientId=client
        )
    else:
        collision = pb.createCollisionShape(pb.GEOM_PLANE, planeNormal=[0, 0, 1], physicsClientId=client)
        half = [_PLANE_HALF_SIDE, _PLANE_HALF_SIDE, _PLANE_HALF_THICKNESS]
        visual = pb.createVisualShape(
            pb.GEOM_BOX,
            halfExtents=half,
            visualFramePosition=[0.0, 0.0, -_PLANE_HALF_THICKNESS],
            rgbaColor=list(obj.rgba),
            physicsClientId=client,
        )
    return pb.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=collision,
        baseVisualShapeIndex=visual,
        basePosition=position,
        physicsClientId=client,
    )
