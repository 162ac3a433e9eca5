cmake_minimum_required(VERSION 3.0.2)
project(ros_impedance_controller)

find_package(catkin REQUIRED COMPONENTS message_generation std_msgs geometry_msgs)
catkin_python_setup()

add_message_files(FILES pid.msg)
add_service_files(FILES set_pids.srv ApplyBodyWrench.srv SetModelConfiguration.srv)
generate_messages(DEPENDENCIES std_msgs geometry_msgs)

catkin_package(CATKIN_DEPENDS message_runtime std_msgs geometry_msgs)
