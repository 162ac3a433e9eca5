cmake_minimum_required(VERSION 3.0.2)
project(robot_urdf)
find_package(catkin REQUIRED)
catkin_package()
