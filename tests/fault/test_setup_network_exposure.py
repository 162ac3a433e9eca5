"""Network exposure: ``source setup.bash`` keeps ROS on loopback unless the user chose otherwise.

ROS 1 has no authentication; a master or node reachable from the network can
command the arm. Sourced in a clean environment, setup.bash must give
``ROS_MASTER_URI=http://127.0.0.1:11311`` and ``ROS_IP=127.0.0.1``; a user's
own ``ROS_MASTER_URI`` / ``ROS_IP`` / ``ROS_HOSTNAME`` are kept as they are.
"""

from __future__ import annotations

import os
import subprocess

import pytest
from lab_tools import REPO

PRINT = (
    'source "$1" >/dev/null && printf "%s|%s|%s\\n" "${ROS_MASTER_URI-unset}" "${ROS_IP-unset}" "${ROS_HOSTNAME-unset}"'
)


def sourced(**user: str) -> tuple[str, str, str]:
    """(ROS_MASTER_URI, ROS_IP, ROS_HOSTNAME) after sourcing setup.bash in a clean environment plus ``user``."""
    env = {"HOME": os.environ.get("HOME", "/root"), "PATH": "/usr/local/bin:/usr/bin:/bin", **user}
    result = subprocess.run(
        ["bash", "-c", PRINT, "bash", str(REPO / "setup.bash")],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    master, ip, hostname = result.stdout.strip().splitlines()[-1].split("|")
    return master, ip, hostname


def test_clean_environment_stays_on_loopback() -> None:
    """Not ``http://localhost:11311``: ROS's own profile hook (10.roslaunch.sh) must not decide the master."""
    assert sourced() == ("http://127.0.0.1:11311", "127.0.0.1", "unset")


@pytest.mark.parametrize(
    ("user", "expected"),
    [
        (
            {"ROS_MASTER_URI": "http://192.0.2.10:11311", "ROS_IP": "192.0.2.10"},
            ("http://192.0.2.10:11311", "192.0.2.10", "unset"),
        ),
        ({"ROS_MASTER_URI": "http://127.0.0.1:23456"}, ("http://127.0.0.1:23456", "127.0.0.1", "unset")),
        ({"ROS_MASTER_URI": "http://localhost:11311"}, ("http://localhost:11311", "127.0.0.1", "unset")),
        ({"ROS_HOSTNAME": "simulator.example"}, ("http://127.0.0.1:11311", "unset", "simulator.example")),
    ],
    ids=["own-master-and-ip", "own-port", "own-localhost", "own-hostname"],
)
def test_user_values_are_kept(user: dict[str, str], expected: tuple[str, str, str]) -> None:
    assert sourced(**user) == expected
