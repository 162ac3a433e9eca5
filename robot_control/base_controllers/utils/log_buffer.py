"""Growable per-tick log of named numpy signals (Locosim's ``*_log`` arrays)."""

from __future__ import annotations

import numpy as np


class LogBuffer:
    """Stores one row per control tick for each named signal.

    Storage is preallocated for ``capacity`` ticks and doubles when full, so
    appending is O(1) amortised and a run longer than ``buffer_size`` loses
    nothing.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"buffer_size must be >= 1, got {capacity}")
        self._capacity = int(capacity)
        self._arrays: dict[str, np.ndarray] = {}
        self._count = 0

    def __len__(self) -> int:
        return self._count

    def append(self, **signals: np.ndarray | float) -> None:
        """Append one tick: every signal of the first call must be given each time."""
        if self._count == self._capacity:
            self._grow()
        index = self._count
        for name, value in signals.items():
            array = self._arrays.get(name)
            if array is None:
                value = np.asarray(value, dtype=float)
                array = np.full((self._capacity, *value.shape), np.nan)
                self._arrays[name] = array
            array[index] = value
        self._count += 1

    def _grow(self) -> None:
        self._capacity *= 2
        for name, array in self._arrays.items():
            grown = np.full((self._capacity, *array.shape[1:]), np.nan)
            grown[: self._count] = array[: self._count]
            self._arrays[name] = grown

    def __getitem__(self, name: str) -> np.ndarray:
        """The logged rows of ``name`` (a view, ticks along axis 0)."""
        return self._arrays[name][: self._count]

    def __contains__(self, name: str) -> bool:
        return name in self._arrays

    def names(self) -> list[str]:
        return list(self._arrays)
