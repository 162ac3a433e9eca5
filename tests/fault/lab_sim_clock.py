#!/usr/bin/env python3
"""Wait until the simulated time on ``/clock`` reaches a value, then exit 0 (1 on timeout).

Used by the lab's fault tests to act at a moment of the run defined in
simulated time, not in wall time::

    python lab_sim_clock.py 4.0 --timeout 120

Waits for the master too (rospy retries until it is up). Prints the time
reached on standard output.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading

import rospy
from rosgraph_msgs.msg import Clock


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sim_time", type=float, help="simulated time to wait for, s")
    parser.add_argument("--timeout", type=float, default=120.0, help="wall time allowed, s")
    args = parser.parse_args(rospy.myargv(sys.argv[1:] if argv is None else argv))
    reached = threading.Event()
    seen = [0.0]

    def on_clock(msg: Clock) -> None:
        seen[0] = msg.clock.to_sec()
        if seen[0] >= args.sim_time:
            reached.set()

    def give_up() -> None:
        sys.stderr.write(
            f"lab_sim_clock: /clock at {seen[0]:.3f} s after {args.timeout} s of wall time, "
            f"waiting for {args.sim_time} s\n"
        )
        sys.stderr.flush()
        os._exit(1)

    # The deadline covers the wait for the master too (rospy.init_node retries until it answers).
    watchdog = threading.Timer(args.timeout, give_up)
    watchdog.daemon = True
    watchdog.start()
    rospy.init_node("lab_sim_clock", anonymous=True, disable_signals=True)
    rospy.Subscriber("/clock", Clock, on_clock, queue_size=1)
    reached.wait()
    watchdog.cancel()
    sys.stdout.write(f"{seen[0]:.3f}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
