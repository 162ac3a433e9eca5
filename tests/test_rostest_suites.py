"""Run every rostest suite (``tests/**/*.test``) as one pytest test each.

rostest starts its own master on a free port (``rostest`` picks one), runs the
suite's nodes and its ``<test>`` nodes, and exits non-zero when a test fails
or errors. The suite's output is shown when it fails.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
SUITES = sorted(TESTS.rglob("*.test"))
#: A suite that does not finish in this time is stuck: kill it and fail, s.
SUITE_TIMEOUT = 900


@pytest.mark.parametrize("suite", SUITES, ids=[str(s.relative_to(TESTS)) for s in SUITES])
def test_rostest_suite(suite: Path, tmp_path: Path) -> None:
    env = dict(os.environ)
    env["ROS_HOME"] = str(tmp_path / "ros_home")
    env["L8_TEST_TMP"] = str(tmp_path)
    try:
        result = subprocess.run(
            ["rostest", "--text", str(suite)],
            env=env,
            capture_output=True,
            text=True,
            timeout=SUITE_TIMEOUT,
            check=False,
        )
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"rostest {suite.name} did not finish in {SUITE_TIMEOUT} s:\n{exc.stdout or ''}")
    output = result.stdout + result.stderr
    assert result.returncode == 0, f"rostest {suite.name} failed (exit {result.returncode}):\n{output[-20000:]}"
    assert "SUMMARY" in output and "* RESULT: SUCCESS" in output, output[-20000:]
