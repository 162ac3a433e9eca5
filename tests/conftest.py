"""pytest configuration shared by every test folder.

Unit tests (``tests/unit``) need no ROS master. rostest suites (``*.test``
anywhere under ``tests/``) are run by ``tests/test_rostest_suites.py``, each
with its own master on its own port.

``make test`` runs the tests on one pytest-xdist worker per core
(``--dist loadscope``, with the scopes below): the tests of a unit-test
module stay on one worker (they share module fixtures, some costly: a lab
run, a browser), each rostest suite and each lab launch of ``tests/fault``
is a unit of its own, and the launches whose outcome depends on the wall
clock (Ctrl-C must be answered before roslaunch's SIGTERM) run one after the
other with the determinism runs and their busy processes, never beside
them. The longest units are handed out first, so that the workers finish
together.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

TESTS = Path(__file__).resolve().parent
#: Modules whose tests run one after the other on one worker, as one unit of this name.
SERIAL_GROUPS = {
    "fault/test_lab_determinism.py": "lab_launches_under_load",
    "fault/test_lab_ctrl_c.py": "lab_launches_under_load",
}
#: Modules each of whose tests is a unit of its own (a suite, a lab launch).
ONE_BY_ONE = ("test_rostest_suites.py", "fault/")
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


def _module(path: str) -> str:
    """``path`` (a file, or a node id's file part) relative to this folder, '/'-separated."""
    file = Path(path.split("::")[0])
    if not file.is_absolute():
        file = TESTS.parent / file
    try:
        return file.resolve().relative_to(TESTS).as_posix()
    except ValueError:
        return file.as_posix()


def scope(nodeid: str) -> str:
    """The scheduling unit of the test ``nodeid`` (see the module docstring)."""
    module = _module(nodeid)
    if module in SERIAL_GROUPS:
        return SERIAL_GROUPS[module]
    if module.startswith(ONE_BY_ONE):
        return nodeid
    return module


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The longest tests first (a stable sort: the order within a file stays)."""

    def rank(item: pytest.Item) -> int:
        module = _module(str(item.path))
        return LONGEST_FIRST.index(module) if module in LONGEST_FIRST else len(LONGEST_FIRST)

    items.sort(key=rank)


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config: pytest.Config, log):  # noqa: ANN201 (xdist's Scheduling)
    """With ``--dist loadscope``: xdist's scope scheduler on ``scope()``, in collection order."""
    if config.getvalue("dist") != "loadscope":
        return None
    from xdist.scheduler import LoadScopeScheduling

    class LabScheduling(LoadScopeScheduling):
        def _split_scope(self, nodeid: str) -> str:
            return scope(nodeid)

    # xdist 3.7+ sorts the scopes by size unless told not to; the order here is the collection's.
    config.option.loadscopereorder = False
    return LabScheduling(config, log)
