"""The one parser of parameter values (no rospy): booleans, numbers, lists and vectors.

ROS parameters and launch arguments arrive as booleans, numbers, lists or
strings (a list possibly as YAML text, ``"[0, -1.5, 1]"``). Each function
converts one value or raises ``error`` (``ParameterError`` unless told)
with a message that starts with ``label`` (e.g. ``"parameter loop_hz"``) and
gives the refused value. Used by the simulator node, the video recorder,
the UR driver emulation, the web viewer, its console and the lab's
parameters (``base_controllers.utils.parameters``).
"""

from __future__ import annotations

import math
from typing import Any, Type

import numpy as np
import yaml

from .errors import ParameterError

#: What a failed conversion raises: an exception class taking the message.
ErrorType = Type[Exception]


def from_yaml_text(label: str, value: Any, *, error: ErrorType = ParameterError) -> Any:
    """``value`` with a non-blank string parsed as YAML ("[1, 2]" -> [1, 2], "true" -> True); others as given."""
    if not isinstance(value, str) or not value.strip():
        return value
    try:
        return yaml.safe_load(value)
    except yaml.YAMLError as exc:
        raise error(f"{label}: cannot parse {value!r}: {exc}") from exc


def as_bool(label: str, value: Any, *, error: ErrorType = ParameterError, empty: bool | None = None) -> bool:
    """True or False from a bool, "true" / "false" (any case), or the integers 0 and 1.

    ``empty``: the value of an empty string, when one is allowed (a launch argument left blank).
    """
    if isinstance(value, bool):
        return value
    if isinstance(value, str):
        text = value.strip().lower()
        if text in ("true", "false"):
            return text == "true"
        if not text and empty is not None:
            return empty
    if isinstance(value, int) and value in (0, 1):
        return bool(value)
    raise error(f"{label} must be true or false, got {value!r}")


def as_number(label: str, value: Any, *, error: ErrorType = ParameterError) -> float:
    """A finite float from a number or a numeric string (not a bool)."""
    if isinstance(value, bool):
        raise error(f"{label} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise error(f"{label} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise error(f"{label} must be finite, got {value!r}")
    return number


def as_list(label: str, value: Any, *, error: ErrorType = ParameterError) -> list:
    """A list from a list, a tuple or their YAML text."""
    try:
        items = from_yaml_text(label, value, error=error)
    except error:
        raise error(f"{label} must be a list, got {value!r}") from None
    if not isinstance(items, (list, tuple)):
        raise error(f"{label} must be a list, got {value!r}")
    return list(items)


def as_vector(label: str, value: Any, size: int, *, error: ErrorType = ParameterError) -> np.ndarray:
    """``size`` finite floats (a float array) from a list, a tuple or their YAML text."""
    items = as_list(label, value, error=error)
    if len(items) != size:
        raise error(f"{label} must have {size} values (a list of {size} numbers), got {len(items)}: {value!r}")
    return np.array([as_number(label, item, error=error) for item in items])
