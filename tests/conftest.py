"""pytest configuration shared by every test folder.

Unit tests (``tests/unit``) need no ROS master. rostest suites (``*.test``
anywhere under ``tests/``) are run by ``tests/test_rostest_suites.py``, each
with its own master on its own port.

``make test`` runs the tests on one pytest-xdist worker per core
(``--dist loadscope``, with the scopes below): the tests of a unit-test
module stay on one worker (they share module fixtures, some costly: a lab
run, a browser), each rostest suite and each lab launch of ``tests/fault``
is a unit of its own, and the determinism runs (with their busy processes)
run one after the other. No test depends on the wall clock: a Ctrl-C launch
may run beside the busy processes (its record is written before the plots,
whatever a SIGTERM does to them). The one suite that a loaded machine can
fail, ``inspect_plot.test`` (rosbag's queue of 100 messages drops the
states it cannot take in time, and the suite asks for 95 % of them in the
bag), joins the determinism runs' unit instead: never beside their busy
processes. The longest units are handed out first,
so that the workers finish together.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

TESTS = Path(__file__).resolve().parent
#: Helpers of the tests only (a headless browser, the convex-program reference), importable by every test.
sys.path.append(str(TESTS / "tools"))
#: Modules (or single tests, ``module::test``) that run one after the other on one worker, as one unit of this name.
SERIAL_GROUPS = {
    "fault/test_lab_determinism.py": "lab_launches_under_load",
    "test_rostest_suites.py::test_rostest_suite[ros/inspect_plot.test]": "lab_launches_under_load",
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
    test = f"{module}::{nodeid.split('::', 1)[1]}" if "::" in nodeid else module
    for name in (module, test):
        if name in SERIAL_GROUPS:
            return SERIAL_GROUPS[name]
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
def pytest_xdist_make_scheduler(config: pytest.Config, log):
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
