"""A SIGINT while the main thread publishes on a queued topic: rospy's handler deadlocks there, the deferred one not.

rospy's handler closes every topic inside the interrupted main thread; closing
a queued publisher's connection takes that connection's lock, which the
interrupted ``publish`` holds (``QueuedConnection.write_data``). Here the main
thread takes that lock itself and signals itself while holding it, which is
the moment the Ctrl-C test met by chance: deterministic, whatever the
machine's speed.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from lab_tools import free_port, ros_env

from base_controllers.utils import deferred_signals

SIGNAL_INSIDE_PUBLISH = """
import os, signal, sys, time
import rospy
from std_msgs.msg import Float64
from base_controllers.utils import deferred_signals

rospy.init_node("signal_inside_publish", disable_rostime=True)
if sys.argv[1] == "deferred":
    deferred_signals.defer(signal.SIGINT)
pub = rospy.Publisher("/probe", Float64, queue_size=1)
rospy.Subscriber("/probe", Float64, lambda message: None)
deadline = time.monotonic() + 20.0
while not pub.impl.connections and time.monotonic() < deadline:
    time.sleep(0.01)
connection = pub.impl.connections[0]
with connection._lock:  # as QueuedConnection.write_data holds it
    print("signalling", flush=True)
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.01)  # the handler runs here, in this thread
deadline = time.monotonic() + 20.0
while not rospy.is_shutdown() and time.monotonic() < deadline:
    time.sleep(0.01)
print("shut down" if rospy.is_shutdown() else "still running", flush=True)
"""

#: Long enough for a node to start, signal itself and shut down on a loaded machine.
WAIT = 45.0
#: A shutdown after the signal takes well under a second; still running this long after it: the deadlock.
DEADLOCKED_AFTER = 5.0


@pytest.fixture
def master(tmp_path: Path) -> Iterator[dict[str, str]]:
    port = free_port()
    env = ros_env(port, tmp_path / "ros_home")
    process = subprocess.Popen(
        ["rosmaster", "--core", "-p", str(port)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    time.sleep(1.0)
    yield env
    process.terminate()
    process.wait(10)


def _probe(env: dict[str, str], mode: str) -> subprocess.Popen[str]:
    """The probe node, once it has signalled itself (its first line of output)."""
    process = subprocess.Popen(
        [sys.executable, "-c", SIGNAL_INSIDE_PUBLISH, mode],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    assert process.stdout is not None
    assert process.stdout.readline().strip() == "signalling", f"the {mode} probe did not start"
    return process


def test_the_deferred_handler_shuts_the_node_down_where_rospys_own_deadlocks(master: dict[str, str]) -> None:
    deferred = _probe(master, "deferred")
    try:
        out, _ = deferred.communicate(timeout=WAIT)
    finally:
        deferred.kill()
    assert deferred.returncode == 0 and "shut down" in out, out
    plain = _probe(master, "rospy")
    try:
        with pytest.raises(subprocess.TimeoutExpired):
            plain.wait(DEADLOCKED_AFTER)  # rospy's handler waits for the lock its own thread holds
    finally:
        plain.kill()
        plain.wait(10)


def test_defer_wraps_a_python_handler_once_and_leaves_the_default_alone() -> None:
    previous = signal.getsignal(signal.SIGUSR1)
    calls: list[int] = []
    try:
        signal.signal(signal.SIGUSR1, lambda signum, frame: calls.append(signum))
        assert deferred_signals.defer(signal.SIGUSR1)
        assert not deferred_signals.defer(signal.SIGUSR1)  # already deferred
        signal.raise_signal(signal.SIGUSR1)
        deadline = time.monotonic() + 10.0
        while not calls and time.monotonic() < deadline:
            time.sleep(0.01)
        assert calls == [signal.SIGUSR1]
        signal.signal(signal.SIGUSR1, signal.SIG_DFL)
        assert not deferred_signals.defer(signal.SIGUSR1)
        assert signal.getsignal(signal.SIGUSR1) is signal.SIG_DFL
    finally:
        signal.signal(signal.SIGUSR1, previous)
