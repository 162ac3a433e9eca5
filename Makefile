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
  ros_impedance_controller/msg/*.msg ros_impedance_controller/srv/*.srv \
  controller_manager_msgs/msg/*.msg controller_manager_msgs/srv/*.srv)

.PHONY: setup system venv build run test lint bench check-py38 clean FORCE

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

# requirements.txt pins Python 3.8 (Ubuntu 20.04, ROS Noetic) and >= 3.11 (Debian 12).
# $(call python_supported,PYTHON): refuse any other version before pip sees it.
define python_supported
$(1) -c 'import sys; v = sys.version_info[:2]; sys.exit(0 if v == (3, 8) or v >= (3, 11) else \
  "setup: $(1) is Python %d.%d; supported: 3.8 (Ubuntu 20.04, ROS Noetic) and 3.11 or newer (Debian 12)" % v)'
endef

# $(call ros_share,VENV): example-robot-data's share folder as the ROS package
# example_robot_data on VENV/ros_share, and VENV/ros_env.sh putting it on ROS_PACKAGE_PATH.
# Releases before 5.0 (Python 3.8's) name their package.xml example-robot-data: for
# those a folder with the renamed package.xml and a link to robots/.
define ros_share
share=$$($(1)/bin/python -c "import example_robot_data, pathlib; \
  print(pathlib.Path(example_robot_data.getModelPath('ur_description/urdf/ur5_robot.urdf')).parent.resolve())") && \
  mkdir -p $(1)/ros_share && link=$(1)/ros_share/example_robot_data && \
  if grep -q '<name>example_robot_data</name>' "$$share/package.xml"; then ln -sfn "$$share" "$$link"; \
  else rm -rf "$$link" && mkdir "$$link" && ln -s "$$share/robots" "$$link/robots" && \
    sed 's|<name>example-robot-data</name>|<name>example_robot_data</name>|' "$$share/package.xml" > "$$link/package.xml"; fi && \
  printf 'export ROS_PACKAGE_PATH="$${ROS_PACKAGE_PATH:+$$ROS_PACKAGE_PATH:}%s"\n' "$(ROOT)/$(1)/ros_share" > $(1)/ros_env.sh
endef

$(STAMPS)/venv: requirements.txt
	@mkdir -p $(STAMPS)
	@$(call python_supported,$(SYS_PYTHON))
	@[ -x $(VENV)/bin/python ] || $(SYS_PYTHON) -m venv --system-site-packages $(VENV)
	$(VENV)/bin/python -m pip install -q --disable-pip-version-check -r requirements.txt
	@touch $(VENV)/CATKIN_IGNORE
	@$(call ros_share,$(VENV))
	@touch $@

# controller_manager_msgs (ur_robot_driver's controller switching): the system's when it has
# one (ROS Noetic), else this repository's copy of the same definitions (Debian 12 has none).
# Decided at every setup, with the system's environment only (not this workspace's devel space):
# a CATKIN_IGNORE keeps catkin off our copy, and its generated code leaves devel/ so that
# nothing shadows the system package. The stamp changes only when the choice does.
CM_MSGS_GENERATED := devel/lib/python3/dist-packages/controller_manager_msgs devel/share/controller_manager_msgs \
  devel/include/controller_manager_msgs devel/share/roseus/ros/controller_manager_msgs \
  devel/share/common-lisp/ros/controller_manager_msgs devel/share/gennodejs/ros/controller_manager_msgs
$(STAMPS)/cm_msgs: FORCE
	@mkdir -p $(STAMPS)
	@ros=""; [ -f /opt/ros/noetic/setup.bash ] && ros="source /opt/ros/noetic/setup.bash &&"; \
	if env -u PYTHONPATH -u ROS_PACKAGE_PATH -u CMAKE_PREFIX_PATH -u ROS_DISTRO bash -c \
	  "cd / && $$ros $(SYS_PYTHON) -c 'from controller_manager_msgs.srv import SwitchController'" >/dev/null 2>&1; then \
	  touch controller_manager_msgs/CATKIN_IGNORE; rm -rf $(CM_MSGS_GENERATED) build/controller_manager_msgs; \
	  echo system > $@.new; \
	else rm -f controller_manager_msgs/CATKIN_IGNORE; echo ours > $@.new; fi; \
	cmp -s $@.new $@ || { echo "setup: controller_manager_msgs: $$(cat $@.new)"; mv $@.new $@; }; rm -f $@.new

$(STAMPS)/build: $(CATKIN_INPUTS) $(STAMPS)/venv $(STAMPS)/cm_msgs
	@mkdir -p $(STAMPS)
	@ros=""; [ -f /opt/ros/noetic/setup.bash ] && ros="source /opt/ros/noetic/setup.bash &&"; \
	eval "$$ros cmake -S . -B build -DCATKIN_DEVEL_PREFIX=$(ROOT)/devel -DPYTHON_EXECUTABLE=$(SYS_PYTHON) \
	  -DCATKIN_ENABLE_TESTING=OFF -DCMAKE_BUILD_TYPE=Release > build.log 2>&1 && make -C build >> build.log 2>&1" \
	  || { tail -40 build.log; echo "setup: catkin build failed (build.log)"; exit 1; }
	@rm -f build.log
	@touch $@

DURATION ?= 12

RESULTS_DIR ?= $(ROOT)/results/L8_$(EXERCISE)

# The lab headless: exercise $(EXERCISE) for $(DURATION) simulated seconds, then its plots and summary
# in $(RESULTS_DIR). roslaunch's exit status does not tell how the lab ended: the run fails when its
# summary.json reports an error, or when it wrote none.
run: setup
	@source setup.bash && rm -f "$(RESULTS_DIR)/summary.json" && \
	  roslaunch launch/L8_admittance.launch exercise:=$(EXERCISE) duration:=$(DURATION) results_dir:="$(RESULTS_DIR)" $(ARGS) && \
	  python -m lab_exercises.L8_check_run "$(RESULTS_DIR)"

# One pytest-xdist worker per core (JOBS=1 for one; PYTEST_ARGS="-n 0" without xdist): each rostest
# suite and each lab launch has its own master on its own port and its own ROS_HOME (tests/conftest.py
# says how the tests are grouped and ordered).
JOBS ?= $(shell nproc)

test: setup lint
	@source setup.bash && python -m pytest -n $(JOBS) --dist loadscope --durations=15 tests $(PYTEST_ARGS)

# Static checks, settings in pyproject.toml: ruff's lint and format check on every Python file,
# mypy on the product code (robot_control, ros_impedance_controller). A few seconds (mypy's first
# run about 20 s). `ruff check --fix .` then `ruff format .` repair most of what ruff reports.
lint: $(STAMPS)/venv
	@echo "lint: ruff check" && $(VENV)/bin/ruff check --output-format concise --quiet . || \
	  { echo "lint: '$(VENV)/bin/ruff check --fix .' repairs those marked [*]"; exit 1; }
	@echo "lint: ruff format --check" && $(VENV)/bin/ruff format --check --quiet . || \
	  { echo "lint: run '$(VENV)/bin/ruff format .' (ruff format --diff . shows the changes)"; exit 1; }
	@echo "lint: mypy" && source setup.bash && $(VENV)/bin/mypy

bench: setup
	@source setup.bash && python bench/run_bench.py

# Python 3.8 without ROS: the requirements.txt pins of 3.8 in their own venv ($(VENV38)),
# then the unit tests that need neither rospy, ROS messages nor a master. Not part of `make test`.
PYTHON38 ?= python3.8
VENV38 := .venv38
# What Noetic's apt provides on Ubuntu 20.04 and the simulator core uses (package:// URIs).
PY38_ROS_STANDINS := rospkg==1.6.3
# Unit tests that import ROS message packages (genpy, geometry_msgs, ...) or start
# roslaunch: not run here.
PY38_ROS_TESTS := test_topic_plot.py test_topic_plot_cli.py test_viewer_scene.py test_viewer_server.py test_rviz_markers.py \
  test_video_run.py
# Not run either: the messages catkin generates (devel/), and robot_urdf/ur5.urdf
# regenerated from example-robot-data 5.0's UR5 (the 3.11 pins; 4.3.0's URDF has no
# visual materials, and the generator uses ElementTree.indent, 3.9+).
PY38_DESELECT := test_foundation.py::test_set_pids_md5_is_locosims test_foundation.py::test_urdf_is_generator_output

check-py38: $(STAMPS)/venv38
	@export PYTHONPATH="$(ROOT)/robot_control:$(ROOT)/ros_impedance_controller/src" \
	  ROS_PACKAGE_PATH="$(ROOT):$(ROOT)/$(VENV38)/ros_share" ROS_HOME="$(ROOT)/.ros" \
	  L8_ROOT="$(ROOT)" MPLBACKEND=Agg && \
	$(VENV38)/bin/python -m pytest tests/unit -p no:cacheprovider \
	  $(addprefix --ignore=tests/unit/,$(PY38_ROS_TESTS)) $(addprefix --deselect=tests/unit/,$(PY38_DESELECT)) $(PYTEST_ARGS)

$(STAMPS)/venv38: requirements.txt
	@$(PYTHON38) -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 8) else \
	  "check-py38: $(PYTHON38) is Python %d.%d, not 3.8 (set PYTHON38=...)" % sys.version_info[:2])'
	@mkdir -p $(STAMPS)
	@[ -x $(VENV38)/bin/python ] || $(PYTHON38) -m venv $(VENV38)
	$(VENV38)/bin/python -m pip install -q --disable-pip-version-check -r requirements.txt $(PY38_ROS_STANDINS)
	@touch $(VENV38)/CATKIN_IGNORE
	@$(call ros_share,$(VENV38))
	@touch $@

clean:
	rm -rf build devel $(STAMPS) results .ros
