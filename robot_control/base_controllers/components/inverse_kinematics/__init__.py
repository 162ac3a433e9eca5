"""Numerical inverse kinematics on Pinocchio: ``inv_kinematics_pinocchio.robotKinematics`` (Locosim's API).

One concept a module: ``ik_settings`` (tuning), ``ik_numerics`` (damping, line
search, Hessian, wrapping), ``gauss_newton`` (the damped Gauss-Newton loop of
the 3D and 6D tasks), ``postural_sqp`` (the 3D task with the postural task),
``warm_start`` (what a call leaves for the next).
"""
