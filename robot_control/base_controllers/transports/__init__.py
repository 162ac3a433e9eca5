"""How the controller reaches the robot: one interface, two transports.

* :class:`~base_controllers.transports.ros_transport.RosTransport`: ROS topics
  and services of the simulator node (the product; also a real robot driver
  with the same interface).
* :class:`~base_controllers.transports.in_process_transport.InProcessTransport`:
  direct calls to the PyBullet simulator core, no master (tests, sweeps).
"""
