"""Who is connected to whom on a rospy topic: the first command must reach the robot, not a bystander.

A message published before a subscriber's connection is up never reaches
that subscriber. A controller's first command must therefore wait until the
robot (the simulator node, the driver) is connected to the command topic.
Counting connections is not enough: a recorder (rosbag, a test's checker)
that subscribes the command topic may connect first, the count turns 1, the
command goes out, and the robot, connected a moment later, never gets it and
waits for it (in lockstep: forever).

The robot is the node that publishes the joint states the controller
answers: rospy hands each message its connection header, whose ``callerid``
names the publishing node, and a publisher's connection to a subscriber
carries that subscriber's node name as its endpoint id (rospy's TCPROS, the
same in ros_comm 1.15 and Noetic's 1.16). No rospy import here.
"""

from __future__ import annotations

from typing import Any


def publisher_node(message: Any) -> str | None:
    """Name of the node that published ``message`` (rospy's connection header), None when unknown."""
    header = getattr(message, "_connection_header", None)
    if not isinstance(header, dict):
        return None
    node = header.get("callerid")
    return node if isinstance(node, str) and node else None


def is_connected_to(publisher: Any, node: str | None) -> bool:
    """True when ``publisher`` (a rospy.Publisher) has a connection to the subscriber node ``node``.

    With ``node`` None (the robot's name is unknown) any connection counts.
    """
    if node is None:
        return publisher.get_num_connections() > 0
    impl = getattr(publisher, "impl", None)
    return impl is not None and bool(impl.has_connection(node))
