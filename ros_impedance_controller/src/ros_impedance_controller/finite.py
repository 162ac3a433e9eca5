"""The one finite-value check of the project (no rospy): commands, states and parameters.

``all_finite`` is the fast test on plain floats (commands arrive at 1 kHz);
``finite_vector`` converts and checks a vector of a given size, with a
message naming what is wrong.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def all_finite(values: Sequence[float]) -> bool:
    """True when every number of ``values`` is finite (neither nan nor +-inf).

    A sum of finite floats is finite unless it overflows (values near 1e308):
    only then, or when the sum is not finite, is each value looked at.
    """
    return math.isfinite(sum(values)) or all(math.isfinite(v) for v in values)


def finite_vector(name: str, value: object, size: int) -> np.ndarray:
    """``value`` as a new float array of ``size`` finite entries; ValueError naming ``name`` otherwise."""
    try:
        vector = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {size} finite numbers, got {value!r}") from None
    if vector.shape != (size,) or not all_finite(vector.tolist()):
        raise ValueError(f"{name} must be {size} finite numbers, got {value!r}")
    return vector
