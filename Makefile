# ddpc: `make test` and `make demo` set everything up on a fresh machine.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PACKAGES := src/ddpc_common src/ddpc_plant src/ddpc_quadruple_tank src/ddpc_estimator src/ddpc_controller src/ddpc_experiment
STAMP := $(VENV)/.ddpc-installed
# tests/ros2 on PyPI's ROS 2 core wheels (rclpy on Fast DDS) in a venv of their own, so the nodes' rclpy path
# runs on every `make test` (rclpy in .venv would make it the default runtime of `make demo`)
VENV_ROS2 ?= .venv-ros2
PY_ROS2 := $(VENV_ROS2)/bin/python
STAMP_ROS2 := $(VENV_ROS2)/.ddpc-installed

.PHONY: venv venv-ros2 test test-fast test-rclpy test-ros2 demo table2 bench compare peers clean

venv: $(STAMP)

$(STAMP): requirements.txt $(addsuffix /setup.py,$(PACKAGES))
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps $(addprefix -e ,$(PACKAGES))
	touch $@

$(STAMP_ROS2): requirements.txt requirements-ros2-wheels.txt $(addsuffix /setup.py,$(PACKAGES))
	$(PYTHON) -m venv $(VENV_ROS2)
	$(PY_ROS2) -m pip install --quiet --upgrade pip
	$(PY_ROS2) -m pip install --quiet -r requirements.txt -r requirements-ros2-wheels.txt
	$(PY_ROS2) -m pip install --quiet --no-deps $(addprefix -e ,$(PACKAGES))
	touch $@

venv-ros2: $(STAMP_ROS2)

# tests/ros2 first (on PyPI's rclpy, in a network namespace with only loopback), then everything else
test: test-rclpy $(STAMP)
	$(PY) -m pytest --ignore=tests/ros2

test-rclpy: $(STAMP_ROS2)
	tests/ros2/isolated.sh $(PY_ROS2) -m pytest -p no:cacheprovider -rs tests/ros2

# the quick loop while working: everything but the tests marked slow
test-fast: $(STAMP)
	$(PY) -m pytest -m "not slow" --ignore=tests/ros2

# tests/ros2 on the ROS 2 the user sourced (README, "Tests on ROS 2"): builds the overlay, runs on rclpy
test-ros2:
	@test -n "$$ROS_DISTRO" || { echo "make test-ros2: source a ROS 2 first (e.g. . /opt/ros/jazzy/setup.sh)" >&2; exit 2; }
	cd ros2_ws && colcon build
	. ros2_ws/install/setup.sh && DDPC_RUNTIME=rclpy python3 -m pytest -p no:cacheprovider -p no:launch_testing \
		-p no:launch_ros -rs tests/ros2  # ROS's launch_testing plugins: not used here, and not for pytest >= 8

demo: $(STAMP)
	$(VENV)/bin/ddpc demo --out out

table2: demo

# optional: do-mpc and CasADi for the true-model NMPC row of `make compare`
peers: $(STAMP)
	$(PY) -m pip install --quiet -r requirements-peers.txt

# `make compare ENSEMBLE=32`: every figure as median [min, max] over 32 runs
ENSEMBLE ?= 1
compare: $(STAMP)
	$(VENV)/bin/ddpc compare --travel-window 500 700 --ensemble $(ENSEMBLE)
	$(VENV)/bin/ddpc compare --h3-max 0.3 --travel-window 500 700 --ensemble $(ENSEMBLE)
	$(VENV)/bin/ddpc compare --config scenarios/quadruple_tank_mp.yaml --ensemble $(ENSEMBLE)
	$(VENV)/bin/ddpc compare --config scenarios/quadruple_tank_nmp.yaml --ensemble $(ENSEMBLE)

clean:
	rm -rf $(VENV) $(VENV_ROS2) out .pytest_cache .hypothesis

bench: $(STAMP)
	$(VENV)/bin/ddpc bench --out out/bench.json
