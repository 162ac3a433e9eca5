"""A ROS environment of a test's own: a master port nothing else takes, its own ROS_HOME.

A tool of the tests (``tests/tools``), also used by the bench. Every suite,
launch and bench run starts its own master on ``free_port()`` with
``ros_env``: nothing uses the default master port.
"""

from __future__ import annotations

import os
import random
import socket
from pathlib import Path

#: The lab's launch file.
LAB_LAUNCH = Path(__file__).resolve().parents[2] / "launch" / "L8_admittance.launch"

#: Where ``free_port`` looks: below the kernel's ephemeral range, if it can be read (Linux's default starts at 32768).
_EPHEMERAL_RANGE = Path("/proc/sys/net/ipv4/ip_local_port_range")


def free_port() -> int:
    """A TCP port on loopback that nothing listens on now, outside the kernel's ephemeral range.

    A master is started on it seconds later (more on a busy machine). A port
    the kernel handed out (port 0) goes back to its ephemeral pool, and every
    ROS node of any test on the machine binds its XML-RPC and TCPROS servers
    from that pool: one of them could take it first (seen at load 24: the
    "master" answered "lookupNode is not supported"). Below the pool only
    another test's ``free_port`` can pick the same port.
    """
    try:
        low = int(_EPHEMERAL_RANGE.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        low = 32768
    candidates = random.Random().sample(range(max(1024, low - 12000), low), 200)
    for port in candidates:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
            try:
                sock.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    raise AssertionError(f"no free TCP port below {low} on 127.0.0.1")


def ros_env(port: int, home: Path) -> dict[str, str]:
    """The current environment with its own master on ``port`` and its own ROS_HOME (logs)."""
    env = dict(os.environ)
    env["ROS_MASTER_URI"] = f"http://127.0.0.1:{port}"
    env["ROS_IP"] = "127.0.0.1"
    env.pop("ROS_HOSTNAME", None)
    env["ROS_HOME"] = str(home)
    env["MPLBACKEND"] = "Agg"
    return env


def lab_launch(exercise: str, results: Path, *arguments: str) -> list[str]:
    """The command that runs the lab's launch for ``exercise`` with its results in ``results`` (roslaunch
    --screen: the output on stdout; roslaunch starts its own master on the environment's port)."""
    return ["roslaunch", "--screen", str(LAB_LAUNCH), f"exercise:={exercise}", f"results_dir:={results}", *arguments]
