#!/usr/bin/env python3
"""Record every ``/ur5/joint_states`` message (stamp and positions) and write them when the node ends.

``joint_state_recorder.py OUTPUT.npz``: a node with an unbounded queue (no
message is dropped, however busy the machine: the simulator's publisher
then waits for this node's socket); at shutdown (SIGINT from roslaunch) it
writes ``stamp_ns`` (int64, ns) and ``position`` (float64, rad, one row a
message, in the order received) to OUTPUT.npz, through a temporary file.
"""
from __future__ import annotations

import sys
import threading
from pathlib import Path

import numpy as np
import rospy
from sensor_msgs.msg import JointState


class Recorder:
    """Stamps and positions of every joint state, in arrival order."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.stamps: list[int] = []
        self.positions: list[tuple[float, ...]] = []
        rospy.Subscriber("/ur5/joint_states", JointState, self._on_state, queue_size=None, tcp_nodelay=True)

    def _on_state(self, message: JointState) -> None:
        with self._lock:
            self.stamps.append(message.header.stamp.to_nsec())
            self.positions.append(tuple(message.position))

    def write(self, output: Path) -> None:
        with self._lock:
            stamps = np.array(self.stamps, dtype=np.int64)
            positions = np.array(self.positions, dtype=np.float64).reshape(len(self.positions), -1)
        tmp = output.with_name(output.name + ".tmp.npz")
        np.savez(tmp, stamp_ns=stamps, position=positions)
        tmp.replace(output)


def main() -> int:
    output = Path(rospy.myargv(sys.argv)[1])
    rospy.init_node("joint_state_recorder", disable_rostime=True)
    recorder = Recorder()
    rospy.spin()
    recorder.write(output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
