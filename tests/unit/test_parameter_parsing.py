"""The one parameter parser and the one finite check: accepted forms, and refusals that name the parameter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from base_controllers.utils.parameters import ConfigError, coerce
from ros_impedance_controller.errors import ImpedanceControllerError, ParameterError
from ros_impedance_controller.finite import all_finite, finite_vector
from ros_impedance_controller.parameter_parsing import as_bool, as_list, as_number, as_vector, from_yaml_text
from viewer.console import ControlError, ControlRequest


@pytest.mark.parametrize(
    "value, expected",
    [
        (True, True),
        (False, False),
        ("true", True),
        (" False ", False),
        ("TRUE", True),
        (1, True),
        (0, False),
    ],
)
def test_as_bool_accepts_booleans_their_text_and_0_1(value: object, expected: bool) -> None:
    assert as_bool("parameter gui", value) is expected


@pytest.mark.parametrize("value", ["maybe", 2, 0.5, None, [True]])
def test_as_bool_refuses_naming_the_parameter_and_the_value(value: object) -> None:
    with pytest.raises(ParameterError, match=r"^parameter gui must be true or false, got ") as error:
        as_bool("parameter gui", value)
    assert repr(value) in str(error.value)


def test_an_empty_string_is_a_boolean_only_when_allowed() -> None:
    assert as_bool("parameter video", "", empty=False) is False
    with pytest.raises(ParameterError, match="parameter video must be true or false, got ''"):
        as_bool("parameter video", "")


@pytest.mark.parametrize("value, expected", [(3, 3.0), ("2.5", 2.5), (" -1e-3 ", -0.001), (np.float32(0.5), 0.5)])
def test_as_number_accepts_numbers_and_numeric_text(value: object, expected: float) -> None:
    assert as_number("parameter dt", value) == expected


@pytest.mark.parametrize(
    "value, words",
    [
        ("fast", "must be a number, got 'fast'"),
        (True, "must be a number, got True"),
        (None, "must be a number, got None"),
        ([1.0], "must be a number, got [1.0]"),
        ("nan", "must be finite, got 'nan'"),
        (math.inf, "must be finite, got inf"),
    ],
)
def test_as_number_refuses_naming_the_parameter(value: object, words: str) -> None:
    with pytest.raises(ParameterError) as error:
        as_number("parameter loop_hz", value)
    assert str(error.value) == f"parameter loop_hz {words}"


def test_lists_and_vectors_from_yaml_text() -> None:
    assert as_list("parameter joint_names", "[a, b]") == ["a", "b"]
    assert as_list("parameter joint_names", ("a",)) == ["a"]
    np.testing.assert_array_equal(as_vector("parameter q_init", "[0, -1.5, 1]", 3), [0.0, -1.5, 1.0])
    with pytest.raises(ParameterError, match=r"^parameter q_init must be a list, got 'oops: \[1'$"):
        as_list("parameter q_init", "oops: [1")
    with pytest.raises(ParameterError, match=r"parameter ft_bias must have 6 values \(a list of 6 numbers\), got 2"):
        as_vector("parameter ft_bias", "[1, 2]", 6)
    with pytest.raises(ParameterError, match="parameter ft_bias must be finite, got nan"):
        as_vector("parameter ft_bias", [1, 2, float("nan")], 3)


def test_yaml_text_errors_name_the_parameter() -> None:
    assert from_yaml_text("parameter x", "") == ""
    assert from_yaml_text("parameter x", 3) == 3
    with pytest.raises(ParameterError, match=r"^parameter x: cannot parse '\[1, 2': "):
        from_yaml_text("parameter x", "[1, 2")


def test_the_error_class_is_the_callers() -> None:
    with pytest.raises(ControlError, match="push duration"):
        as_number("push duration (s)", "x", error=ControlError)
    with pytest.raises(ControlError, match=r"^payload mass \(kg\) must be a number, got True$"):
        ControlRequest.parse({"action": "payload", "mass": True})


def test_one_parameter_error_family_one_base_per_package() -> None:
    assert issubclass(ParameterError, ImpedanceControllerError) and issubclass(ParameterError, ValueError)
    assert issubclass(ConfigError, ParameterError)
    with pytest.raises(ConfigError, match=r"^parameter 'dt': expected a number, got 'x'$"):
        coerce("dt", "x", 0.001)
    with pytest.raises(ConfigError, match=r"^parameter 'kp': \[1.0, inf\] is not finite$"):
        coerce("kp", "[1, .inf]", np.zeros(2))


def test_the_finite_check() -> None:
    assert all_finite([0.0, -1e308, 1e308, 1e308])  # the sum overflows; every value is finite
    assert not all_finite([1.0, math.nan])
    assert not all_finite([math.inf, -math.inf])  # sums to nan
    assert all_finite([])
    np.testing.assert_array_equal(finite_vector("force", (1, 2, 3), 3), [1.0, 2.0, 3.0])
    for bad in ([1, 2], [1, 2, math.nan], "abc", None):
        with pytest.raises(ValueError, match=r"^force must be 3 finite numbers, got "):
            finite_vector("force", bad, 3)
