"""IKSettings: every field checked on construction, the refusal naming it."""

from __future__ import annotations

import dataclasses
import math

import pytest

from base_controllers.components.inverse_kinematics.ik_settings import _POSITIVE, IKSettings


@pytest.mark.parametrize("name", _POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1e-3, math.nan, math.inf])
def test_positive_fields_refuse_zero_negative_and_non_finite(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"^IKSettings\.{name} must be finite and > 0"):
        IKSettings(**{name: value})


@pytest.mark.parametrize(
    ("changes", "named"),
    [
        ({"chord_radius": -1e-6}, "chord_radius"),
        ({"chord_radius": math.nan}, "chord_radius"),
        ({"line_search_factor": 0.0}, "line_search_factor"),
        ({"line_search_factor": 1.0}, "line_search_factor"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"max_line_search_steps": 0}, "max_line_search_steps"),
    ],
)
def test_bounded_fields_are_refused_outside_their_range(changes: dict, named: str) -> None:
    with pytest.raises(ValueError, match=rf"^IKSettings\.{named} "):
        IKSettings(**changes)


def test_every_field_but_the_bounded_ones_is_checked_positive() -> None:
    bounded = {"chord_radius", "line_search_factor", "max_iterations", "max_line_search_steps"}
    assert set(_POSITIVE) | bounded == {f.name for f in dataclasses.fields(IKSettings)}


def test_defaults_and_edge_values_are_accepted_and_frozen() -> None:
    settings = IKSettings(chord_radius=0.0, line_search_factor=0.999, max_iterations=1, max_line_search_steps=1)
    assert settings.chord_radius == 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        settings.max_step = 1.0  # type: ignore[misc]
    IKSettings()
