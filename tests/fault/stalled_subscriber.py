#!/usr/bin/env python3
"""A subscriber of sensor_msgs/JointState topics whose reading the test stops (SIGSTOP) and resumes (SIGCONT).

    python stalled_subscriber.py /ur5/joint_states /command

Prints ``receiving`` once a message of every topic has arrived; on SIGINT
or SIGTERM, one JSON line: per topic the messages received, how many came
with a stamp earlier than the one before, and the newest stamp (s). A
stream torn by a writer (a frame cut short) would leave rospy waiting for
bytes that never come: the newest stamp would stay where it tore.
"""

from __future__ import annotations

import json
import signal
import sys
import threading

import rospy
from sensor_msgs.msg import JointState


class _Tally:
    def __init__(self) -> None:
        self.count = 0
        self.backwards = 0
        self.newest = 0.0


def main() -> int:
    topics = rospy.myargv(sys.argv[1:])
    tallies = {topic: _Tally() for topic in topics}
    lock = threading.Lock()
    done = threading.Event()

    def on_message(topic: str, message: JointState) -> None:
        stamp = message.header.stamp.to_sec()
        with lock:
            tally = tallies[topic]
            tally.count += 1
            tally.backwards += stamp < tally.newest
            tally.newest = max(tally.newest, stamp)
            if tally.count == 1 and all(t.count for t in tallies.values()):
                print("receiving", flush=True)

    rospy.init_node("stalled_subscriber", anonymous=True, disable_signals=True)
    for topic in topics:
        rospy.Subscriber(topic, JointState, lambda message, topic=topic: on_message(topic, message), queue_size=1)
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda *_: done.set())
    while not done.wait(0.2):
        pass
    with lock:
        report = {t: {"count": v.count, "backwards": v.backwards, "newest": v.newest} for t, v in tallies.items()}
    print(json.dumps(report), flush=True)
    rospy.signal_shutdown("done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
