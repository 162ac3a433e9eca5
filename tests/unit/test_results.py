"""write_json_atomic: what a reader of summary.json gets back."""

from __future__ import annotations

import json
import math

import numpy as np

from base_controllers.utils.results import write_json_atomic


def test_numbers_round_trip_exactly_and_non_finite_become_null(tmp_path) -> None:
    rng = np.random.default_rng(3)
    values = rng.normal(size=50) * 10.0 ** rng.integers(-12, 12, size=50)
    data = {
        "floats": values,
        "first": values[0],
        "count": np.int64(12),
        "ok": np.bool_(True),
        "nested": {"matrix": np.arange(6.0).reshape(2, 3), 7: (1.5, np.float32(0.25))},
        "bad": [math.nan, math.inf, -np.inf, np.float64("nan")],
        "text": "2.3",
    }
    path = write_json_atomic(tmp_path / "run" / "summary.json", data)
    back = json.loads(path.read_text())
    assert back["floats"] == values.tolist()  # repr of a float64 reads back as the same double
    assert back["first"] == float(values[0])
    assert back["count"] == 12 and type(back["count"]) is int
    assert back["ok"] is True
    assert back["nested"] == {"matrix": [[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]], "7": [1.5, 0.25]}
    assert back["bad"] == [None, None, None, None]
    assert back["text"] == "2.3"


def test_keys_sorted_indented_and_no_temporary_file_left(tmp_path) -> None:
    path = write_json_atomic(tmp_path / "summary.json", {"b": 1, "a": 2})
    assert path.read_text() == '{\n  "a": 2,\n  "b": 1\n}\n'
    write_json_atomic(path, {"a": 3})
    assert json.loads(path.read_text()) == {"a": 3}
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]
