"""PyBullet stand-in for Locosim's ``ros_impedance_controller`` (no rospy in this package).

``simulator_core.PyBulletSimulator`` steps a simulated robot one control
period at a time; the ROS node ``scripts/ros_impedance_controller_node.py``
wraps it with Locosim's topics and services.
"""
