# Source me: `source setup.bash` (after `make setup`) gives a shell where
# roslaunch, rostest, rostopic, rospack find robot_control and
# `python -c "import base_controllers.params"` work.
#
# Network exposure: ROS 1 has no authentication. Unless you set them yourself
# before sourcing, the master and every node stay on loopback
# (ROS_MASTER_URI=http://127.0.0.1:11311, ROS_IP=127.0.0.1). To run across
# hosts deliberately, export your own ROS_MASTER_URI and ROS_IP first
# (README, "Simulator and lab on two hosts").

_l8_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"

if [ ! -f "$_l8_root/devel/setup.bash" ] || [ ! -f "$_l8_root/.venv/bin/activate" ]; then
    echo "setup.bash: run 'make setup' in $_l8_root first" >&2
    return 1 2>/dev/null || exit 1
fi

# The user's own network settings, before ROS's environment hooks set their defaults
# (catkin's 10.ros.sh sets ROS_MASTER_URI=http://localhost:11311 when it is unset).
_l8_master="${ROS_MASTER_URI:-}"
_l8_ip="${ROS_IP:-}"
_l8_hostname="${ROS_HOSTNAME:-}"

if [ -f /opt/ros/noetic/setup.bash ] && [ -z "${ROS_DISTRO:-}" ]; then
    # shellcheck disable=SC1091
    source /opt/ros/noetic/setup.bash
fi

# shellcheck disable=SC1091
source "$_l8_root/devel/setup.bash"
# The venv last, so that `python3` (and nodes with `#!/usr/bin/env python3`) is the venv's.
# shellcheck disable=SC1091
source "$_l8_root/.venv/bin/activate"
# Written by `make setup`: puts example-robot-data's share folder on ROS_PACKAGE_PATH
# so that package://example-robot-data/... meshes resolve for rviz and the simulator.
if [ -f "$_l8_root/.venv/ros_env.sh" ]; then
    # shellcheck disable=SC1091
    source "$_l8_root/.venv/ros_env.sh"
fi

export ROS_PYTHON_VERSION=3
export ROS_MASTER_URI="${_l8_master:-http://127.0.0.1:11311}"
if [ -z "$_l8_ip" ] && [ -z "$_l8_hostname" ]; then
    unset ROS_HOSTNAME
    export ROS_IP=127.0.0.1
fi
export ROS_HOME="${ROS_HOME:-$_l8_root/.ros}"
export MPLBACKEND="${MPLBACKEND:-Agg}"
export L8_ROOT="$_l8_root"
unset _l8_root _l8_master _l8_ip _l8_hostname
