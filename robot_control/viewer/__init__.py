"""The web viewer (meshcat in a browser) and its lab console.

* ``web_viewer``: the robot, the world and rviz markers drawn in meshcat;
* ``scene`` and ``collada``: what is drawn (markers, trail, camera) and the meshes;
* ``meshcat_server``: the loopback-only meshcat server process;
* ``console``, ``console_server``, ``console_ros`` and ``console_page/``: the lab
  console, a page of the same server (``/console/``) with live plots and controls.

The ROS node is ``robot_control/scripts/web_viewer_node.py``.
"""
