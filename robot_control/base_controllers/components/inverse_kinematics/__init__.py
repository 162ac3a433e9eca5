"""Numerical inverse kinematics on Pinocchio."""
