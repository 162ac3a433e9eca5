"""catkin_python_setup for ros_impedance_controller: the PyBullet simulator core and its ROS node helpers."""

from catkin_pkg.python_setup import generate_distutils_setup
from setuptools import setup

setup(**generate_distutils_setup(packages=["ros_impedance_controller"], package_dir={"": "src"}))
