"""Placing the lockstep pair (simulator node and lab node) on one CPU: the launch argument ``cpu``.

In lockstep the two nodes never run at the same time: the simulator steps
while the lab waits for the state, the lab computes while the simulator
waits for the command. Left to the kernel they sit on different CPUs, and
every hand-over (two a tick) wakes a process on the other CPU, which in a
virtual machine is an inter-processor interrupt and a halted vCPU coming
back with cold caches. On one CPU a hand-over is a plain context switch.

The values of ``cpu``:

- ``auto`` (the default): the lab node places both, once the simulator's
  first state has come, on the least busy CPU that no other pair has
  claimed, and takes them back to the kernel when other work comes onto
  that CPU (``cpu_pairing``, ``ros_pair_placement``). Not with
  ``gui:=true``, nor without lockstep, nor when the simulator runs on
  another machine: then the kernel places them;
- ``none`` (or empty): the kernel places them;
- a CPU number ``N``: both nodes start under ``taskset -c N``
  (launch-prefix: every thread, rospy's and PyBullet's, inherits the
  placement), whatever else runs there. Refused with ``gui:=true``:
  PyBullet's window thread runs in the simulator's process and never
  waits, so on the pair's CPU it takes the time slices the hand-overs need.

Linux only (``os.sched_getaffinity``); this module is free of rospy. Run as
``python3 -m base_controllers.transports.cpu_placement cpu=VALUE gui=VALUE``
it checks the two arguments (the simulator's launch does, before any node
starts): exit code 2 and the reason on standard error when they are refused.
"""

from __future__ import annotations

import os
import sys

from base_controllers.utils.parameters import ConfigError

#: The launch argument's name, as the messages give it.
CPU_ARG = "cpu"
#: The value of automatic placement (the default), and the values that leave the placement to the kernel.
AUTO = "auto"
KERNEL = ("", "none")


def usable_cpus() -> set[int]:
    """The CPUs this process may run on (its affinity: a container's or a cgroup's limit included).

    Raises:
        ConfigError: not on Linux (no ``os.sched_getaffinity``).
    """
    getaffinity = getattr(os, "sched_getaffinity", None)
    if getaffinity is None:
        raise ConfigError(f"launch argument '{CPU_ARG}': CPU placement needs Linux (os.sched_getaffinity)")
    return set(getaffinity(0))


def parse_cpu(value: str, usable: set[int] | None = None) -> int | None:
    """The CPU of launch argument ``cpu`` (``"1"`` -> 1); None for ``auto``, ``none`` or empty (no fixed CPU).

    Args:
        value: the argument as given (surrounding spaces ignored).
        usable: the CPUs that may be chosen; None: :func:`usable_cpus`.

    Raises:
        ConfigError: not ``auto``, ``none``, empty or a whole number, or a CPU this machine (or this
            process) cannot use.
    """
    text = value.strip()
    if text == AUTO or text in KERNEL:
        return None
    try:
        cpu = int(text)
    except ValueError:
        raise ConfigError(
            f"launch argument '{CPU_ARG}': {value!r} is not a CPU number (give one of {_listed(usable)}, "
            f"'{AUTO}' or 'none')"
        ) from None
    usable = usable_cpus() if usable is None else usable
    if cpu not in usable:
        raise ConfigError(f"launch argument '{CPU_ARG}': CPU {cpu} is not available here (usable: {_listed(usable)})")
    return cpu


def check_placement(cpu: str, gui: str = "") -> int | None:
    """The CPU of the pair (:func:`parse_cpu`), refused with the PyBullet window (``gui`` true, 1, yes).

    Raises:
        ConfigError: a bad ``cpu``, or a CPU given with the window on.
    """
    placed = parse_cpu(cpu)
    if placed is not None and gui.strip().lower() in ("true", "1", "yes"):
        raise ConfigError(
            f"launch argument '{CPU_ARG}': {placed} is refused with gui:=true: PyBullet's window thread runs in "
            "the simulator's process and would take that CPU from the lockstep pair (24 ticks/s measured against "
            "608 without cpu); leave cpu to its default"
        )
    return placed


def _listed(usable: set[int] | None) -> str:
    cpus = sorted(usable_cpus() if usable is None else usable)
    return ", ".join(str(cpu) for cpu in cpus)


def main(argv: list[str] | None = None) -> int:
    """Check ``cpu=VALUE gui=VALUE``; prints the CPU (nothing when empty), exit code 2 when refused."""
    values = dict(word.partition("=")[::2] for word in (sys.argv[1:] if argv is None else argv))
    try:
        cpu = check_placement(values.get(CPU_ARG, ""), values.get("gui", ""))
    except ConfigError as exc:
        sys.stderr.write(f"\nrefusing to start: {exc}\n\n")
        return 2
    sys.stdout.write("" if cpu is None else str(cpu))
    return 0


if __name__ == "__main__":
    sys.exit(main())
