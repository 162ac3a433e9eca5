# A controller known to the controller manager
string name
# 'initialized' (loaded, stopped), 'running' or 'stopped'
string state
# Controller type, e.g. position_controllers/JointGroupPositionController
string type
HardwareInterfaceResources[] claimed_resources
