"""Shared parts of the lab's fault tests: a ROS environment on a free port, launched processes, result checks.

Imported by the ``test_lab_*.py`` pytest files of this folder (pytest puts a
test file's folder first on ``sys.path``). Every process is started in its own
session and stopped by its own id; nothing here uses the default master port.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from ros_env import free_port, ros_env  # noqa: F401  (re-exported for the lab tests; tests/tools, on sys.path by tests/conftest.py)

REPO = Path(__file__).resolve().parents[2]
LAB_LAUNCH = REPO / "launch" / "L8_admittance.launch"
SIM_LAUNCH = REPO / "launch" / "ros_impedance_controller_ur5.launch"
HERE = Path(__file__).resolve().parent
Q0 = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
#: Joint speed no test run may exceed, measured, rad/s (the UR5's limit).
SPEED_LIMIT = 3.15
#: Wall time allowed for anything that should take seconds, s (generous: shared machine).
WAIT = 120.0


class Process:
    """A child process in its own session, output to a file; stopped by its own id.

    Args:
        args: the command.
        env: its environment.
        log: file receiving stdout and stderr.
    """

    def __init__(self, args: list[str], env: dict[str, str], log: Path) -> None:
        self.args = args
        self.log = log
        self._out = log.open("w")
        self.popen = subprocess.Popen(
            args, env=env, stdout=self._out, stderr=subprocess.STDOUT, start_new_session=True, cwd=str(REPO)
        )

    @property
    def pid(self) -> int:
        return self.popen.pid

    def output(self) -> str:
        if not self._out.closed:
            self._out.flush()
        return self.log.read_text(errors="replace")

    def wait(self, timeout: float) -> int:
        """Exit code; AssertionError (with the output) when it does not end in ``timeout`` s."""
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired as exc:
            raise AssertionError(f"{self.args[0]} did not end in {timeout} s:\n{self.output()[-5000:]}") from exc

    def interrupt(self) -> None:
        """Ctrl-C: SIGINT to the process itself (roslaunch forwards it to its nodes)."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)

    def stop(self) -> None:
        """Clean-up: SIGINT, then SIGKILL to its session (its own children) if it lingers."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(20.0)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait(10.0)
        self._out.close()


def roslaunch(
    launch: Path, arguments: dict[str, Any], env: dict[str, str], log: Path, port: int | None = None
) -> Process:
    """``roslaunch [-p port] launch name:=value ...`` (with -p it starts its own master when none runs)."""
    command = ["roslaunch"]
    if port is not None:
        command += ["-p", str(port)]
    command.append(str(launch))
    command += [f"{name}:={value}" for name, value in arguments.items()]
    return Process(command, env, log)


def watch_sim_time(env: dict[str, str], sim_time: float, timeout: float = 240.0) -> subprocess.Popen:
    """Start waiting for ``/clock`` to reach ``sim_time`` s: a process that subscribes as soon as the master is up.

    Started with the launch, it is subscribed long before a fast lab gets there; ``sim_time_reached`` waits for it.
    """
    return subprocess.Popen(
        [sys.executable, str(HERE / "lab_sim_clock.py"), str(sim_time), "--timeout", str(timeout)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def sim_time_reached(watch: subprocess.Popen, sim_time: float, timeout: float = 240.0) -> float:
    """Block until ``watch`` (``watch_sim_time``) saw ``/clock`` reach ``sim_time`` s; the time seen."""
    stdout, stderr = watch.communicate(timeout=timeout + 30.0)
    assert watch.returncode == 0, f"/clock did not reach {sim_time} s: {stderr}"
    return float(stdout.split()[-1])


def wait_sim_time(env: dict[str, str], sim_time: float, timeout: float = 240.0) -> float:
    """Block until ``/clock`` reaches ``sim_time`` s; the time seen."""
    return sim_time_reached(watch_sim_time(env, sim_time, timeout), sim_time, timeout)


def node_pid(env: dict[str, str], node: str) -> int:
    """Process id of the ROS node ``node`` on the master of ``env`` (asked through the node's XML-RPC API)."""
    import xmlrpc.client

    import rosgraph

    uri = rosgraph.Master("/lab_tools", master_uri=env["ROS_MASTER_URI"]).lookupNode(node)
    code, message, pid = xmlrpc.client.ServerProxy(uri).getPid("/lab_tools")
    assert code == 1, f"getPid of {node} failed: {message}"
    return int(pid)


def assert_png(path: Path) -> None:
    """``path`` is a complete PNG image (decoded in full)."""
    from PIL import Image

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f"{path.name} is not a PNG"
    with Image.open(path) as image:
        image.load()
        assert image.size[0] > 100 and image.size[1] > 100, f"{path.name}: {image.size}"


def read_summary(folder: Path) -> dict[str, Any]:
    """summary.json of a run, parsed (AssertionError when missing or not JSON)."""
    file = folder / "summary.json"
    assert file.exists(), f"no summary.json in {folder}: {sorted(p.name for p in folder.glob('*'))}"
    return json.loads(file.read_text())


def leftovers(folder: Path) -> list[str]:
    """Files a complete run does not leave: temporaries, hidden files, active bags."""
    names = [p.name for p in folder.iterdir()]
    return [n for n in names if n.startswith(".") or ".tmp" in n or n.endswith(".active")]


def finite_numbers(value: Any, where: str = "summary") -> list[str]:
    """Paths of the numbers in a JSON value that are null or not finite (JSON null stands for NaN)."""
    bad: list[str] = []
    if isinstance(value, dict):
        for key, item in value.items():
            bad += finite_numbers(item, f"{where}.{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            bad += finite_numbers(item, f"{where}[{i}]")
    elif value is None or (isinstance(value, float) and not math.isfinite(value)):
        bad.append(where)
    return bad


def wait_for(condition, timeout: float, what: str, period: float = 0.1) -> None:
    """Poll ``condition()`` until true; AssertionError naming ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"{what}: not within {timeout} s"
        time.sleep(period)
