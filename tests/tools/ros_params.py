"""Waiting for a ROS parameter that a node sets once it is up (the web viewer's ``~url``, ``~console_url``)."""

from __future__ import annotations

import time

import rospy


def wait_for_param(name: str, timeout: float) -> object:
    """The value of the parameter ``name`` once set; AssertionError after ``timeout`` s of wall time."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if rospy.has_param(name):
            return rospy.get_param(name)
        time.sleep(0.2)
    raise AssertionError(f"{name} not set within {timeout} s: the viewer did not start")
