"""Attractive and repulsive artificial potential fields (lab 8, eqs. 3-5).

Units: positions and distances in m, forces in N, potentials in J (N m).
A force is always f = -grad_p U.

Attractive field on the end-effector p towards the goal p_g, e = p_g - p (eq. 3):

    U_a = k_a ||e||^2 / 2                     f_a = k_a e                if ||e|| <= d
    U_a = k_b (||e|| - d) + k_a d^2 / 2       f_a = k_b e / ||e||        if ||e|| >  d

With k_b = d k_a (the default) the force is continuous at ||e|| = d; the
potential is continuous for any k_b.

Repulsive field of one convex obstacle as a function of the signed distance
s (= rho, the distance to the closest point, outside the obstacle; minus
the depth inside it) and the outward unit normal n (= grad rho = (p - y)/rho
outside, eq. 5):

    U_r = k_r (1/s - 1/d_0)^2 / 2             f_r = k_r / s^2 (1/s - 1/d_0) n       rho_min <= s < d_0
    U_r = 0                                   f_r = 0                               s >= d_0

Eq. 4 diverges at the surface. Below ``rho_min`` (and inside the obstacle,
where eq. 5 is undefined) the field is continued linearly in s: the force
keeps the magnitude it has at rho_min, F_min = k_r / rho_min^2 (1/rho_min - 1/d_0),
along the outward normal, and U_r = U_r(rho_min) + F_min (rho_min - s). Both
are continuous in s, and f_r = -grad U_r still holds wherever n is the
gradient of s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class FieldGains:
    """Gains of the potential fields (Locosim's values by default).

    Attributes:
        k_a: attractive gain in the parabolic zone, N/m.
        d: radius of the parabolic zone around the goal (Locosim's ``goal_influence``), m.
        k_b: attractive force magnitude in the conical zone, N; None means d k_a (continuity).
        k_r: repulsive gain, N m^2.
        d_0: distance beyond which an obstacle does not repel, m.
        rho_min: distance below which the repulsive force stops growing, m (0 < rho_min < d_0).
    """

    k_a: float = 8.0
    d: float = 0.2
    k_b: float | None = None
    k_r: float = 0.1
    d_0: float = 0.3
    rho_min: float = 0.01
    attractive_slope: float = field(init=False, repr=False)
    repulsive_force_cap: float = field(init=False, repr=False)
    repulsive_potential_cap: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("k_a", "d", "k_r", "d_0", "rho_min"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise ValueError(f"FieldGains.{name} must be a positive finite number, got {value!r}")
        if self.k_b is not None and (not np.isfinite(self.k_b) or self.k_b < 0.0):
            raise ValueError(f"FieldGains.k_b must be None or a non-negative number, got {self.k_b!r}")
        if self.rho_min >= self.d_0:
            raise ValueError(f"FieldGains.rho_min ({self.rho_min}) must be smaller than d_0 ({self.d_0})")
        slope = self.d * self.k_a if self.k_b is None else float(self.k_b)
        inverse_gap = 1.0 / self.rho_min - 1.0 / self.d_0
        object.__setattr__(self, "attractive_slope", slope)
        object.__setattr__(self, "repulsive_force_cap", self.k_r * inverse_gap / self.rho_min**2)
        object.__setattr__(self, "repulsive_potential_cap", 0.5 * self.k_r * inverse_gap**2)


def attractive_force(position: np.ndarray, goal: np.ndarray, gains: FieldGains) -> np.ndarray:
    """f_a (N, (3,)) of eq. 3 at ``position`` towards ``goal`` (both m, same frame)."""
    error = np.asarray(goal, dtype=float) - np.asarray(position, dtype=float)
    norm = math.sqrt(float(error @ error))
    if norm <= gains.d:
        return gains.k_a * error
    return (gains.attractive_slope / norm) * error


def attractive_potential(position: np.ndarray, goal: np.ndarray, gains: FieldGains) -> float:
    """U_a (J) of eq. 3 at ``position`` (m) for ``goal`` (m)."""
    error = np.asarray(goal, dtype=float) - np.asarray(position, dtype=float)
    norm = float(np.sqrt(error @ error))
    if norm <= gains.d:
        return 0.5 * gains.k_a * norm**2
    return gains.attractive_slope * (norm - gains.d) + 0.5 * gains.k_a * gains.d**2


def repulsive_magnitude(signed_distance: np.ndarray, gains: FieldGains) -> np.ndarray:
    """|f_r| (N) of eq. 4 for an array of signed distances (m), capped below rho_min."""
    s = np.asarray(signed_distance, dtype=float)
    inverse = 1.0 / np.maximum(s, gains.rho_min)
    magnitude = (inverse - 1.0 / gains.d_0) * inverse * inverse * gains.k_r
    return np.where(s < gains.d_0, magnitude, 0.0)


def repulsive_potential(signed_distance: np.ndarray, gains: FieldGains) -> np.ndarray:
    """U_r (J) for an array of signed distances (m), continued linearly below rho_min."""
    s = np.asarray(signed_distance, dtype=float)
    clamped = np.maximum(s, gains.rho_min)
    inverse_gap = 1.0 / clamped - 1.0 / gains.d_0
    potential = 0.5 * gains.k_r * inverse_gap**2 + gains.repulsive_force_cap * (clamped - s)
    return np.where(s < gains.d_0, potential, 0.0)


def repulsive_forces(signed_distance: np.ndarray, normal: np.ndarray, gains: FieldGains) -> np.ndarray:
    """f_r (N, (..., 3)) = |f_r|(s) n for signed distances (...,) and unit normals (..., 3)."""
    return repulsive_magnitude(signed_distance, gains)[..., None] * normal
