"""The lockstep hand-over between the simulator and its controller, as far as stamps go (no rospy).

In lockstep the simulator publishes the state of step k (stamp t_k) and
steps once the command of step k is in; a controller answers each state with
one command stamped with the stamp of the state it answers (Locosim's
controllers and this project's ``RosTransport`` do). A command stamped with an
earlier step's stamp answers a state that is no longer the current one: the
simulator stepped without it (no controller was connected: a lockstep
timeout), and the controller has the newer state in hand or on its way.
Stepping with it would put that controller one step behind for the rest of
the run (each of its commands one step late), so it does not drive a step;
the controller's answer to the newer state does. An unstamped command (stamp
0) answers whatever is current.
"""

from __future__ import annotations

#: Nanoseconds in a second.
NS = 1_000_000_000


def stamp_ns(secs: int, nsecs: int) -> int:
    """A ROS stamp (``secs``, ``nsecs``) in ns."""
    return secs * NS + nsecs


def answers_an_earlier_step(command_ns: int, state_ns: int) -> bool:
    """True when a command stamped ``command_ns`` answers a step before the one stamped ``state_ns`` (ns)."""
    return 0 < command_ns < state_ns
