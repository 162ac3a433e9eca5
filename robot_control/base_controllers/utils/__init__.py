"""Utilities of the controller and the lab: math tools, parameters, plotting, rviz markers, logs."""
