"""pytest configuration shared by every test folder.

Unit tests (``tests/unit``) need no ROS master. rostest suites (``*.test``
anywhere under ``tests/``) are run by ``tests/test_rostest_suites.py``, each
with its own master on its own port.

``make test`` runs the tests on one pytest-xdist worker per core with
``--dist loadgroup``: the tests of a unit-test module stay on one worker
(they share module fixtures, some costly: a lab run, a browser), each
rostest suite and each lab launch of ``tests/fault`` is scheduled on its
own, and the launches whose figures depend on the wall clock (Ctrl-C must be
answered before roslaunch's SIGTERM) never run beside the determinism runs
with their busy processes. The longest tests are handed out first, so that
the workers finish together.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

TESTS = Path(__file__).resolve().parent
#: Modules run one after the other on one worker, in this group.
SERIAL_GROUPS = {
    "fault/test_lab_determinism.py": "lab_launches_under_load",
    "fault/test_lab_ctrl_c.py": "lab_launches_under_load",
}
#: Scheduling order: the longest first (each test of these files launches the lab or a rostest suite).
LONGEST_FIRST = (
    "fault/test_lab_determinism.py",
    "fault/test_lab_ctrl_c.py",
    "test_rostest_suites.py",
    "unit/test_video_run.py",
    "fault/test_lab_motion_faults.py",
    "unit/test_lab_in_process.py",
    "unit/test_obstacle_avoidance_closed_loop.py",
)


def _module(item: pytest.Item) -> str:
    return Path(str(item.path)).resolve().relative_to(TESTS).as_posix()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Group the tests for pytest-xdist's ``loadgroup`` and put the longest first."""
    for item in items:
        module = _module(item)
        if module in SERIAL_GROUPS:
            item.add_marker(pytest.mark.xdist_group(SERIAL_GROUPS[module]))
        elif module.startswith("unit/"):
            item.add_marker(pytest.mark.xdist_group(module))

    def rank(item: pytest.Item) -> int:
        module = _module(item)
        return LONGEST_FIRST.index(module) if module in LONGEST_FIRST else len(LONGEST_FIRST)

    items.sort(key=rank)
