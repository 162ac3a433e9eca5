"""catkin_python_setup for robot_control: the Locosim packages base_controllers and lab_exercises, and the tools
topic_plot and viewer."""

from catkin_pkg.python_setup import generate_distutils_setup
from setuptools import setup

setup(
    **generate_distutils_setup(
        packages=["base_controllers", "lab_exercises", "topic_plot", "viewer"], package_dir={"": "."}
    )
)
