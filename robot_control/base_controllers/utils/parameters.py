"""Start-up parameters: defaults overridden by ROS params / launch arguments, validated.

Every value of ``params.robot_params[robot]`` and of ``L8_conf`` can be
overridden by a private parameter of the same name. Values may come as
numbers, booleans, lists or strings (``"[a, b, c]"`` is parsed as YAML). A
scalar given where a matrix is expected means that value times identity; a
scalar where a vector is expected is refused (give every element).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from base_controllers.errors import BaseControllersError
from ros_impedance_controller.errors import ParameterError
from ros_impedance_controller.finite import all_finite
from ros_impedance_controller.parameter_parsing import from_yaml_text


class ConfigError(BaseControllersError, ParameterError):
    """A lab or robot parameter that is unknown, malformed or out of range; the message names it."""


@dataclass(frozen=True)
class Constraint:
    """Admissible values of a parameter.

    Attributes:
        minimum / maximum: bounds on every element (inclusive unless strict).
        strict_minimum: the minimum itself is not allowed (e.g. a stiffness > 0).
        choices: allowed values of a string parameter.
    """

    minimum: float | None = None
    maximum: float | None = None
    strict_minimum: bool = False
    choices: tuple[str, ...] | None = None


def _check_numbers(name: str, value: np.ndarray, constraint: Constraint | None) -> None:
    if not all_finite(value.ravel().tolist()):
        raise ConfigError(f"parameter '{name}': {value.tolist()} is not finite")
    if constraint is None:
        return
    if constraint.minimum is not None:
        bad = value <= constraint.minimum if constraint.strict_minimum else value < constraint.minimum
        if np.any(bad):
            relation = ">" if constraint.strict_minimum else ">="
            raise ConfigError(f"parameter '{name}': {value.tolist()} must be {relation} {constraint.minimum}")
    if constraint.maximum is not None and np.any(value > constraint.maximum):
        raise ConfigError(f"parameter '{name}': {value.tolist()} must be <= {constraint.maximum}")


def coerce(name: str, raw: Any, default: Any, constraint: Constraint | None = None) -> Any:
    """Convert ``raw`` to the type and shape of ``default`` and validate it.

    Raises:
        ConfigError: naming ``name`` and the bad value.
    """
    value = from_yaml_text(f"parameter '{name}'", raw, error=ConfigError)
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
        raise ConfigError(f"parameter '{name}': expected true or false, got {raw!r}")
    if isinstance(default, str):
        text = str(value)
        if constraint is not None and constraint.choices is not None and text not in constraint.choices:
            raise ConfigError(f"parameter '{name}': {text!r} is not one of {', '.join(constraint.choices)}")
        return text
    if isinstance(default, list) and all(isinstance(v, str) for v in default):
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"parameter '{name}': expected a list of names, got {raw!r}")
        return list(value)
    if isinstance(default, (int, float)) and not isinstance(default, bool):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"parameter '{name}': expected a number, got {raw!r}")
        _check_numbers(name, np.array([float(value)]), constraint)
        return type(default)(value) if isinstance(default, float) or float(value).is_integer() else float(value)
    if isinstance(default, np.ndarray):
        return _coerce_array(name, raw, value, default, constraint)
    raise ConfigError(f"parameter '{name}': unsupported default type {type(default).__name__}")


def _coerce_array(name: str, raw: Any, value: Any, default: np.ndarray, constraint: Constraint | None) -> np.ndarray:
    if isinstance(value, bool):
        raise ConfigError(f"parameter '{name}': expected numbers, got {raw!r}")
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"parameter '{name}': expected numbers, got {raw!r}") from exc
    if default.ndim == 2 and array.ndim == 0:
        array = float(array) * np.eye(default.shape[0])
    if array.shape != default.shape:
        expected = "x".join(map(str, default.shape))
        raise ConfigError(
            f"parameter '{name}': expected {expected} values"
            + (" (or a scalar: that value times identity)" if default.ndim == 2 else "")
            + f", got {raw!r}"
        )
    _check_numbers(name, array, constraint)
    return array


def apply_overrides(
    defaults: Mapping[str, Any],
    lookup: Callable[[str], Any],
    constraints: Mapping[str, Constraint],
) -> dict[str, Any]:
    """Defaults with every key that ``lookup`` returns (not None) coerced and validated."""
    values = dict(defaults)
    for name, default in defaults.items():
        raw = lookup(name)
        if raw is None:
            continue
        values[name] = coerce(name, raw, default, constraints.get(name))
    return values


def refuse_unknown(given: set[str], known: set[str], where: str) -> None:
    """ConfigError when a parameter name is neither a params.py nor an L8_conf value."""
    unknown = sorted(given - known)
    if unknown:
        raise ConfigError(f"unknown parameter(s) {', '.join(unknown)} in {where}")
