# Top-level CMakeLists.txt of this catkin workspace (the repository root is the
# source space). It stands in for the usual symlink to catkin's toplevel.cmake,
# which points into the system and differs between Debian and Ubuntu.
#
# Debian 12: Debian's catkin under /usr. Ubuntu 20.04: catkin under
# /opt/ros/noetic (the Makefile sources its setup.bash).
cmake_minimum_required(VERSION 3.0.2)
project(Project)

set(CATKIN_TOPLEVEL TRUE)
# Tells catkin's config file that a workspace top level is asking, so that it
# brings in catkin_workspace() in this scope.
set(CATKIN_TOPLEVEL_FIND_PACKAGE TRUE)
find_package(catkin REQUIRED NO_POLICY_SCOPE PATHS /opt/ros/noetic /usr)
unset(CATKIN_TOPLEVEL_FIND_PACKAGE)

catkin_workspace()
