# Two commands: `make run` (the lab) and `make test` (the tests). Both run
# `make setup` first, which is idempotent and quick when nothing changed.
SHELL := /bin/bash
.DEFAULT_GOAL := run
ROOT := $(CURDIR)
SYS_PYTHON := /usr/bin/python3
VENV := .venv
STAMPS := .stamps
EXERCISE ?= 2.3
ARGS ?=

APT_PACKAGES := ros-core python3-rospy python3-rostest python3-roslaunch python3-rostopic \
  python3-rosnode python3-rosservice python3-rosparam python3-rosbag rosbash catkin \
  python3-catkin-pkg ros-message-generation libstd-msgs-dev python3-std-msgs python3-std-srvs \
  python3-sensor-msgs python3-geometry-msgs python3-visualization-msgs python3-rosgraph-msgs \
  librostest-dev libgeometry-msgs-dev ros-geometry-msgs ros-std-msgs ros-robot-state-publisher python3-venv cmake g++ make \
  rviz chromium tf2-tools libtf2-ros-dev python3-tk python3-pil.imagetk

CATKIN_INPUTS := CMakeLists.txt $(wildcard */package.xml */CMakeLists.txt */setup.py \
  ros_impedance_controller/msg/*.msg ros_impedance_controller/srv/*.srv)

.PHONY: setup system venv build run test bench clean

setup: system $(STAMPS)/venv $(STAMPS)/build

# ROS 1: Ubuntu 20.04 uses /opt/ros/noetic (install ros-noetic-ros-base yourself);
# Debian 12 gets Debian's own ROS 1 packages from apt, installed when missing.
system:
	@if [ -f /opt/ros/noetic/setup.bash ]; then exit 0; fi; \
	missing=""; \
	for p in $(APT_PACKAGES); do \
	  dpkg-query -W -f='$${db:Status-Abbrev}' $$p 2>/dev/null | grep -q '^ii' || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "setup: installing ROS 1 packages:$$missing"; \
	  sudo=""; [ "$$(id -u)" = 0 ] || sudo=sudo; \
	  $$sudo apt-get update -q && DEBIAN_FRONTEND=noninteractive $$sudo apt-get install -y -q $$missing; \
	fi

$(STAMPS)/venv: requirements.txt
	@mkdir -p $(STAMPS)
	@[ -x $(VENV)/bin/python ] || $(SYS_PYTHON) -m venv --system-site-packages $(VENV)
	$(VENV)/bin/python -m pip install -q --disable-pip-version-check -r requirements.txt
	@touch $(VENV)/CATKIN_IGNORE
	@share=$$($(VENV)/bin/python -c "import example_robot_data, pathlib; \
	  print(pathlib.Path(example_robot_data.getModelPath('ur_description/urdf/ur5_robot.urdf')).parent.resolve())") && \
	  mkdir -p $(VENV)/ros_share && ln -sfn "$$share" $(VENV)/ros_share/example_robot_data && \
	  printf 'export ROS_PACKAGE_PATH="$${ROS_PACKAGE_PATH:+$$ROS_PACKAGE_PATH:}%s"\n' "$(ROOT)/$(VENV)/ros_share" > $(VENV)/ros_env.sh
	@touch $@

$(STAMPS)/build: $(CATKIN_INPUTS) $(STAMPS)/venv
	@mkdir -p $(STAMPS)
	@ros=""; [ -f /opt/ros/noetic/setup.bash ] && ros="source /opt/ros/noetic/setup.bash &&"; \
	eval "$$ros cmake -S . -B build -DCATKIN_DEVEL_PREFIX=$(ROOT)/devel -DPYTHON_EXECUTABLE=$(SYS_PYTHON) \
	  -DCATKIN_ENABLE_TESTING=OFF -DCMAKE_BUILD_TYPE=Release > build.log 2>&1 && make -C build >> build.log 2>&1" \
	  || { tail -40 build.log; echo "setup: catkin build failed (build.log)"; exit 1; }
	@rm -f build.log
	@touch $@

DURATION ?= 12

# The lab headless: exercise $(EXERCISE) for $(DURATION) simulated seconds, then its plots and summary.
run: setup
	@source setup.bash && roslaunch launch/L8_admittance.launch exercise:=$(EXERCISE) duration:=$(DURATION) $(ARGS)
	@echo "plots and summary.json: $(ROOT)/results/L8_$(EXERCISE)/"

test: setup
	@source setup.bash && python -m pytest tests $(PYTEST_ARGS)

bench: setup
	@source setup.bash && python bench/run_bench.py

clean:
	rm -rf build devel $(STAMPS) results .ros
