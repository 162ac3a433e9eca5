"""The automatic placement of the lockstep pair on one CPU (``cpu:=auto``, the default): its parts, free of rospy.

The lockstep pair is the simulator node and the lab node: they never run
at the same time, so on one CPU each of the two hand-overs a tick is a plain
context switch instead of a wake-up of the other CPU (``cpu_placement``'s
text gives the numbers). Placing them automatically needs three things a
fixed ``cpu:=N`` does not know:

- **the other launches**: each placed pair holds a claim on its CPU, an
  advisory lock (``flock``) on ``<tmp>/ros_lockstep_cpu<N>.lock``; a CPU
  another pair has claimed is not taken. The kernel drops the lock when the
  holding process ends, however it ends: no claim outlives its pair;
- **the load at start**: of the CPUs nobody has claimed, the least busy
  over a short sample of ``/proc/stat`` (:func:`busy_fractions`);
- **the load during the run**: :class:`OtherWork` compares, once a second,
  the CPU's busy time with the pair's own CPU time. When other work takes
  more than ``OTHER_WORK_LIMIT`` of the CPU for ``OTHER_WORK_WINDOWS``
  windows running, the pair goes back to the CPUs it had (the kernel's
  placement) for the rest of the run: a fixed CPU cannot move away from a
  busy process, the kernel can.

Linux only: ``os.sched_setaffinity`` and ``/proc``. Every function takes the
paths it reads, so the tests give them files of their own.
"""

from __future__ import annotations

import fcntl
import os
import socket
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

#: Share of the pair's CPU that other work may take before the pair leaves it (of one CPU, over a window).
OTHER_WORK_LIMIT = 0.25
#: Windows running with other work over the limit before the pair leaves its CPU.
OTHER_WORK_WINDOWS = 2
#: Name of a claim's lock file (in the machine's temporary directory), by CPU number.
CLAIM_NAME = "ros_lockstep_cpu{cpu}.lock"
#: The fields of a ``/proc/stat`` CPU line that count as busy: user, nice, system, irq, softirq
#: (idle, iowait and the hypervisor's steal are not this machine's work).
_BUSY_FIELDS = (0, 1, 2, 5, 6)


class PlacementError(OSError):
    """A placement that cannot be made: a process or thread that cannot be placed, a file that cannot be read."""


@dataclass(frozen=True)
class CpuTimes:
    """The cumulated time of one CPU from ``/proc/stat``, in clock ticks (``os.sysconf('SC_CLK_TCK')`` a second)."""

    busy: int
    total: int

    def busy_fraction_since(self, earlier: CpuTimes) -> float:
        """The busy share of the CPU between ``earlier`` and this reading, 0 to 1 (0 when no time passed)."""
        elapsed = self.total - earlier.total
        return (self.busy - earlier.busy) / elapsed if elapsed > 0 else 0.0


def cpu_times(stat: Path = Path("/proc/stat")) -> dict[int, CpuTimes]:
    """Each CPU's cumulated busy and total time (``cpuN`` lines of ``/proc/stat``).

    Raises:
        PlacementError: ``stat`` cannot be read or has no per-CPU line.
    """
    try:
        lines = stat.read_text().splitlines()
    except OSError as exc:
        raise PlacementError(f"cannot read {stat}: {exc}") from exc
    times = {}
    for line in lines:
        name, _, rest = line.partition(" ")
        if not name.startswith("cpu") or name == "cpu":
            continue
        fields = [int(value) for value in rest.split()[:8]]
        times[int(name[3:])] = CpuTimes(busy=sum(fields[i] for i in _BUSY_FIELDS), total=sum(fields))
    if not times:
        raise PlacementError(f"{stat} has no per-CPU line")
    return times


def busy_fractions(earlier: Mapping[int, CpuTimes], later: Mapping[int, CpuTimes]) -> dict[int, float]:
    """Each CPU's busy share (0 to 1) between two :func:`cpu_times` readings (CPUs in both)."""
    return {cpu: later[cpu].busy_fraction_since(earlier[cpu]) for cpu in later if cpu in earlier}


def process_ticks(pid: int, proc: Path = Path("/proc")) -> int:
    """The CPU time a process has used, every thread, user and system, in clock ticks (``/proc/<pid>/stat``).

    Raises:
        PlacementError: no such process (it ended) or its record cannot be read.
    """
    path = proc / str(pid) / "stat"
    try:
        record = path.read_text()
    except OSError as exc:
        raise PlacementError(f"cannot read {path}: {exc}") from exc
    # The command name (field 2) is in parentheses and may hold spaces: fields counted after it.
    fields = record.rpartition(")")[2].split()
    return int(fields[11]) + int(fields[12])  # utime, stime (fields 14 and 15)


def place(pid: int, cpus: Iterable[int], proc: Path = Path("/proc")) -> None:
    """Let every thread of process ``pid`` run on ``cpus`` only (threads it starts later inherit it).

    ``os.sched_setaffinity`` places one thread: each of ``/proc/<pid>/task``
    is placed. A thread that ends meanwhile is skipped.

    Raises:
        PlacementError: the process cannot be placed (it ended, or belongs to
            another user without the permission to place it).
    """
    chosen = set(cpus)
    try:
        threads = [int(name) for name in os.listdir(proc / str(pid) / "task")]
    except OSError as exc:
        raise PlacementError(f"cannot list the threads of process {pid}: {exc}") from exc
    for tid in threads:
        try:
            os.sched_setaffinity(tid, chosen)
        except ProcessLookupError:
            continue
        except OSError as exc:
            raise PlacementError(f"cannot place thread {tid} of process {pid} on CPUs {sorted(chosen)}: {exc}") from exc


class CpuClaim:
    """A pair's claim on one CPU: an exclusive ``flock`` on that CPU's lock file, held until :meth:`release`.

    The lock file is created readable by all (any user's pair can lock a file
    it may read); it is never deleted, a lock on it is what counts.
    """

    def __init__(self, cpu: int, fd: int) -> None:
        self.cpu = cpu
        self._fd: int | None = fd

    @classmethod
    def take(cls, cpu: int, directory: Path | None = None) -> CpuClaim | None:
        """The claim on ``cpu``; None when another pair holds it (or its file cannot be opened)."""
        path = Path(directory or tempfile.gettempdir()) / CLAIM_NAME.format(cpu=cpu)
        try:
            fd = os.open(path, os.O_RDONLY | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            return None
        return cls(cpu, fd)

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """Give the CPU back (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)  # closing the only descriptor of the lock releases it
            self._fd = None


def claim_least_busy(
    busy: Mapping[int, float], usable: Iterable[int], directory: Path | None = None
) -> CpuClaim | None:
    """A claim on the least busy usable CPU no other pair holds (ties: the lowest number); None when none is left.

    Args:
        busy: each CPU's busy share over a recent sample (:func:`busy_fractions`); a CPU without one counts as idle.
        usable: the CPUs the pair may run on.
        directory: where the lock files are (default: the machine's temporary directory).
    """
    for cpu in sorted(usable, key=lambda cpu: (busy.get(cpu, 0.0), cpu)):
        claim = CpuClaim.take(cpu, directory)
        if claim is not None:
            return claim
    return None


class OtherWork:
    """Whether other work has taken the pair's CPU: fed once a window with the CPU's and the pair's cumulated times.

    Other work in a window = the CPU's busy share - the pair's CPU time over
    the window's length (both in clock ticks). ``update`` returns True once
    it was over ``limit`` for ``windows`` windows running.
    """

    def __init__(self, limit: float = OTHER_WORK_LIMIT, windows: int = OTHER_WORK_WINDOWS) -> None:
        if not 0.0 < limit < 1.0 or windows < 1:
            raise ValueError(f"other work: limit must be in (0, 1) and windows >= 1, got {limit} and {windows}")
        self.limit = limit
        self.windows = windows
        self.share = 0.0
        self._previous: tuple[CpuTimes, int] | None = None
        self._over = 0

    def update(self, cpu: CpuTimes, pair_ticks: int) -> bool:
        """Take a reading of the pair's CPU (``cpu``) and of the pair's CPU time; True: the pair should leave."""
        previous, self._previous = self._previous, (cpu, pair_ticks)
        if previous is None:
            return False
        elapsed = cpu.total - previous[0].total
        if elapsed <= 0:
            return False
        self.share = max(0.0, (cpu.busy - previous[0].busy - (pair_ticks - previous[1])) / elapsed)
        self._over = self._over + 1 if self.share > self.limit else 0
        return self._over >= self.windows


def is_this_machine(host: str) -> bool:
    """Whether ``host`` (a node's URI host name or address) names this machine: one of its addresses can be bound.

    A node on another machine cannot be placed from here (its process numbers are another machine's).
    """
    try:
        addresses = {str(info[4][0]) for info in socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)}
    except (OSError, UnicodeError):
        return False
    for address in addresses:
        family = socket.AF_INET6 if ":" in address else socket.AF_INET
        try:
            with socket.socket(family, socket.SOCK_STREAM) as probe:
                probe.bind((address, 0))
        except OSError:
            continue
        return True
    return False
