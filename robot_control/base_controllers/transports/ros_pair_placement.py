"""``cpu:=auto``: the lab node places itself and the simulator node on one CPU, watches it, undoes it at the end.

The lab's transport starts it on the first joint state, in lockstep, when
the parameter ``CPU_PARAM`` is ``auto`` (the launch's default without the
PyBullet window). On a thread of its own, off the control loop:

1. the simulator's process: the publisher of the joint states, asked its
   process number through the ROS node API (``getPid``, as ``rosnode info``
   does), when its URI names this machine;
2. a CPU: the least busy over ``START_SAMPLE`` s of those no other pair has
   claimed (``cpu_pairing.claim_least_busy``); none left, the kernel places;
3. both processes placed on it, every thread (``cpu_pairing.place``);
4. once a second, the other work on that CPU (``cpu_pairing.OtherWork``):
   too much, and both go back where they were, for the rest of the run.

``stop()`` (the transport's shutdown) puts both back and gives up the claim.
A placement that fails (a process of another user, a node that ended) is a
warning: the loop runs on as the kernel places it; placing never changes a
number of the run, only its speed.
"""

from __future__ import annotations

import os
import threading
import xmlrpc.client
from typing import Any
from urllib.parse import urlparse

import rosgraph
import rospy

from base_controllers.transports import cpu_pairing

#: Launch-set parameter: ``auto`` places the lockstep pair (anything else: the kernel's or taskset's placement).
CPU_PARAM = "/ros_transport/cpu"
AUTO = "auto"
#: Length of the busy sample that chooses the CPU, s (wall).
START_SAMPLE = 0.2
#: Period of the look at the other work on the pair's CPU, s (wall).
WATCH_PERIOD = 1.0
#: Longest wait for the watch to end when stopping, s (wall).
_STOP_WAIT = 2.0


def wanted() -> bool:
    """True when the launch asked for the automatic placement (``CPU_PARAM`` is ``auto``)."""
    try:
        return str(rospy.get_param(CPU_PARAM, "")).strip() == AUTO
    except OSError:
        return False


def simulator_pid(node: str) -> int | None:
    """The process number of ROS node ``node`` when it runs on this machine; None otherwise.

    Raises:
        cpu_pairing.PlacementError: the master or the node does not answer.
    """
    try:
        uri = rosgraph.Master(rospy.get_name()).lookupNode(node)
        reply: Any = xmlrpc.client.ServerProxy(uri).getPid(rospy.get_name())
        code, _, pid = reply  # the node API's (code, status message, value)
    except (OSError, rosgraph.MasterException, xmlrpc.client.Error) as exc:
        raise cpu_pairing.PlacementError(f"cannot ask {node} its process number: {exc}") from exc
    host = urlparse(uri).hostname or ""
    if code != 1 or not isinstance(pid, int) or not cpu_pairing.is_this_machine(host):
        return None
    return pid


class PairPlacement:
    """The placement of this process and the simulator node's on one CPU, for one run (see the module's text)."""

    def __init__(self, simulator_node: str) -> None:
        self.simulator_node = simulator_node
        #: The pair's CPU once both processes are placed on it; None before and after.
        self.cpu: int | None = None
        self._stop = threading.Event()
        self._claim: cpu_pairing.CpuClaim | None = None
        self._placed: dict[int, set[int]] = {}  # pid -> the CPUs it had
        self._thread = threading.Thread(target=self._run, name="lockstep_cpu", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self, wait: float = _STOP_WAIT) -> None:
        """Put both processes back and give the CPU up (idempotent).

        Waits up to ``wait`` s (wall) for the placement's thread, which does
        it; past that the thread still does it, while the caller goes on.
        """
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(wait)

    def _run(self) -> None:
        try:
            cpu = self._place()
            if cpu is not None:
                self._watch(cpu)
        except cpu_pairing.PlacementError as exc:
            # A simulator that ended while this run was stopping is no fault.
            log = rospy.logdebug if self._stop.is_set() else rospy.logwarn
            log(f"CPU placement of the lockstep pair: {exc}; the kernel places it")
        finally:
            self._undo()

    def _place(self) -> int | None:
        """Claim a CPU and place both processes on it: the CPU; None when there is nothing to place."""
        pid = simulator_pid(self.simulator_node)
        if pid is None:
            rospy.loginfo(f"{self.simulator_node} runs on another machine: the lab node stays where the kernel puts it")
            return None
        usable = os.sched_getaffinity(0)
        before = cpu_pairing.cpu_times()
        if self._stop.wait(START_SAMPLE):
            return None
        busy = cpu_pairing.busy_fractions(before, cpu_pairing.cpu_times())
        self._claim = cpu_pairing.claim_least_busy(busy, usable)
        if self._claim is None:
            rospy.loginfo("every CPU holds a lockstep pair already: this one stays where the kernel puts it")
            return None
        cpu = self._claim.cpu
        for process in (os.getpid(), pid):
            self._placed[process] = os.sched_getaffinity(process)
            cpu_pairing.place(process, {cpu})
        self.cpu = cpu  # both placed
        rospy.loginfo(
            f"lockstep pair on CPU {cpu} (busy {busy.get(cpu, 0.0):.0%} before): this node and "
            f"{self.simulator_node} (cpu:=none leaves them to the kernel)"
        )
        return cpu

    def _watch(self, cpu: int) -> None:
        """Until stopped: leave ``cpu`` when other work takes it (``cpu_pairing.OtherWork``)."""
        other = cpu_pairing.OtherWork()
        while not self._stop.wait(WATCH_PERIOD):
            try:
                ticks = sum(cpu_pairing.process_ticks(pid) for pid in self._placed)
            except cpu_pairing.PlacementError as exc:  # the simulator ended: nothing left to watch
                rospy.logdebug(f"CPU placement of the lockstep pair: {exc}")
                return
            if other.update(cpu_pairing.cpu_times()[cpu], ticks):  # the placement adapting: no fault
                rospy.loginfo(
                    f"other work takes {other.share:.0%} of CPU {cpu}: the lockstep pair leaves it "
                    "(the kernel places it from now on)"
                )
                return

    def _undo(self) -> None:
        for pid, cpus in self._placed.items():
            try:
                cpu_pairing.place(pid, cpus)
            except cpu_pairing.PlacementError as exc:
                rospy.logdebug(f"CPU placement not undone for process {pid}: {exc}")
        self._placed.clear()
        if self._claim is not None:
            self._claim.release()
        self.cpu = None
