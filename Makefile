# peakforce_ros: one entry point.  make setup | make demo | make test
SHELL := /bin/bash
.SHELLFLAGS := -e -o pipefail -c
.DEFAULT_GOAL := help

PYTHON_FOR_VENV ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
VENV_STAMP := $(VENV)/.peakforce-setup-stamp
BUILD_STAMP := install/.peakforce-build-stamp
PIP_VERSION := 26.3
BUILD_INPUTS := requirements.txt setup.py setup.cfg package.xml $(wildcard peakforce_interfaces/*.txt peakforce_interfaces/*.xml peakforce_interfaces/src/* peakforce_interfaces/python/* peakforce_interfaces/msg/* peakforce_interfaces/srv/* peakforce_interfaces/action/*) $(wildcard config/*.yaml config/urdf/* config/scenarios/* launch/*)
# Every ROS process started from here stays on loopback, in its own domain.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: help setup demo test bench bench-random bench-minimum-time compare clean

help:
	@echo "make setup    create .venv from requirements.txt, build peakforce_interfaces and peakforce_ros with colcon"
	@echo "make demo     plan the paper's two-link maneuver through the ROS service (sets up first)"
	@echo "make test     run the whole test suite (sets up first)"
	@echo "make bench    benchmarks in one run: planner (peakforce-bench), pipeline, service round trip and its breakdown, idle CPU"
	@echo "make bench-random  random UR5/Panda/two-link maneuvers against min-jerk, TOPP-RA, OMPL+TOPP-RA (peakforce-bench-random)"
	@echo "make bench-minimum-time  minimum-time requests on the random UR5/Panda scenes (peakforce-bench-minimum-time)"
	@echo "make compare  comparison against min-jerk, ruckig, TOPP-RA (peakforce-compare)"

setup: $(BUILD_STAMP)

$(VENV_STAMP): requirements.txt
	@test -n "$(PYTHON_FOR_VENV)" || { echo "make setup: no python3.11 or python3 on PATH" >&2; exit 1; }
	@test -x $(PY) || $(PYTHON_FOR_VENV) -m venv $(VENV) || { echo "make setup: could not create $(VENV) with $(PYTHON_FOR_VENV)" >&2; exit 1; }
	$(PY) -m pip install --quiet --disable-pip-version-check pip==$(PIP_VERSION) setuptools==65.5.0 wheel==0.48.0 \
	  || { echo "make setup: installing pip/setuptools/wheel into $(VENV) failed" >&2; exit 1; }
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt \
	  || { echo "make setup: pip install -r requirements.txt failed (see above)" >&2; exit 1; }
	$(PY) scripts/repair_wheel_cmake_paths.py $(VENV) \
	  || { echo "make setup: repairing the wheels' CMake paths failed" >&2; exit 1; }
	@touch $@

$(BUILD_STAMP): $(VENV_STAMP) $(BUILD_INPUTS)
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e . \
	  || { echo "make setup: installing peakforce_ros into $(VENV) failed" >&2; exit 1; }
	export PATH="$(CURDIR)/$(VENV)/bin:$$PATH" AMENT_PREFIX_PATH="$(CURDIR)/$(VENV)" CMAKE_PREFIX_PATH="$(CURDIR)/$(VENV)"; \
	  colcon --log-base log build --symlink-install --base-paths . peakforce_interfaces \
	    --event-handlers console_cohesion- summary+ \
	    --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$(CURDIR)/$(PY)" \
	  || { echo "make setup: colcon build failed (logs under log/latest_build)" >&2; exit 1; }
	@touch $@

demo: setup
	source scripts/env.sh && python -m peakforce_ros.demo

test: setup
	source scripts/env.sh && python -m pytest test -q

bench: setup
	source scripts/env.sh && peakforce-bench && peakforce-bench-pipeline && peakforce-bench-service && peakforce-bench-service --breakdown && peakforce-bench-idle

bench-random: setup
	source scripts/env.sh && peakforce-bench-random --robot ur5 panda two_link --scenes 100 --boxes 0 1-3 --seed 1

bench-minimum-time: setup
	source scripts/env.sh && peakforce-bench-minimum-time --robot ur5 panda --scenes 30 --boxes 0 1-3 --seed 1 --limit 3

compare: setup
	source scripts/env.sh && peakforce-compare

clean:
	rm -rf build install log
