# Type of the hardware interface
string hardware_interface
# Resources (joints) of that interface claimed by a controller
string[] resources
