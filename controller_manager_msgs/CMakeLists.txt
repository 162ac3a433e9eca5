cmake_minimum_required(VERSION 3.0.2)
project(controller_manager_msgs)

# Built only where the system has no controller_manager_msgs (see package.xml and the Makefile's setup).
find_package(catkin REQUIRED COMPONENTS message_generation std_msgs)

add_message_files(FILES ControllerState.msg HardwareInterfaceResources.msg)
add_service_files(FILES ListControllers.srv LoadController.srv UnloadController.srv SwitchController.srv)
generate_messages(DEPENDENCIES std_msgs)

catkin_package(CATKIN_DEPENDS message_runtime std_msgs)
