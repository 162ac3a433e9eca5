"""The wrist force/torque sensor from PyBullet's joint reaction (no rospy).

With ``JOINT_FEEDBACK_IN_WORLD_SPACE``, PyBullet reports for a joint the
wrench that the parent exerts on the child subtree's joint, as a reaction:
measured here on the mounted UR5, a known world force F applied at the
child's frame origin reads (-F, (c - o) x F), where c is the child link's
centre of mass and o its frame origin, i.e. the reaction about c. The
sensor reports what the environment applies on the tool instead: the
negated reading, moved to the tool frame origin.
"""

from __future__ import annotations

import numpy as np


def environment_wrench(reaction: np.ndarray, child_com_world: np.ndarray, child_origin_world: np.ndarray) -> np.ndarray:
    """Wrench (N, N m) on the sensor's child about its frame origin, world axes.

    ``reaction`` is PyBullet's world-space joint reaction (fx, fy, fz, mx, my,
    mz) about the child's centre of mass ``child_com_world`` (m, world);
    ``child_origin_world`` is the child link frame's origin (m, world).
    Exact for a static tool; while the tool accelerates the reading also
    holds the inertial force of the mass beyond the sensor, as a real
    sensor's does.
    """
    reaction = np.asarray(reaction, dtype=float)
    force = -reaction[:3]
    torque_about_com = -reaction[3:]
    lever = np.asarray(child_com_world, dtype=float) - np.asarray(child_origin_world, dtype=float)
    torque_about_origin = torque_about_com + cross3(lever, force)
    return np.concatenate([force, torque_about_origin])


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (``np.cross`` costs ~30 us a call; this runs every sub-step)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
