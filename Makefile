# ddpc: `make test` and `make demo` set everything up on a fresh machine (Jazzy's rclpy from PyPI included).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PACKAGES := src/ddpc_common src/ddpc_plant src/ddpc_quadruple_tank src/ddpc_estimator src/ddpc_controller src/ddpc_experiment
STAMP := $(VENV)/.ddpc-installed
# the console's browser tests drive Debian's chromium (installed with apt when missing; root: CI and these machines are)
CHROMIUM := /usr/bin/chromium

.PHONY: venv test test-fast test-ros2 demo table2 bench compare peers screenshot clean

venv: $(STAMP)

$(STAMP): requirements.txt requirements-console.txt $(addsuffix /setup.py,$(PACKAGES))
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt -r requirements-console.txt
	$(PY) -m pip install --quiet --no-deps $(addprefix -e ,$(PACKAGES))
	touch $@

$(CHROMIUM):
	apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null

# the whole suite on rclpy (Jazzy's, from PyPI), the console's in headless chromium, in a network namespace with
# only loopback (tests/isolated.sh)
test: $(STAMP) $(CHROMIUM)
	tests/isolated.sh $(PY) -m pytest

# docs/figures/console.png: the console's faceplate during the worked example (the tests check it is current)
screenshot: $(STAMP) $(CHROMIUM)
	tests/isolated.sh $(VENV)/bin/ddpc docs --screenshot

# the quick loop while working: everything but the tests marked slow
test-fast: $(STAMP)
	tests/isolated.sh $(PY) -m pytest -m "not slow"

# on the ROS 2 the user sourced (README, "Tests on ROS 2"): builds the overlay, then runs what needs a real ROS 2's
# tools (tests/ros2) and the nodes' tests on its rclpy
test-ros2:
	@test -n "$$ROS_DISTRO" || { echo "make test-ros2: source a ROS 2 first (e.g. . /opt/ros/jazzy/setup.sh)" >&2; exit 2; }
	cd ros2_ws && colcon build
	. ros2_ws/install/setup.sh && tests/isolated.sh python3 -m pytest -p no:cacheprovider -p no:launch_testing \
		-p no:launch_ros -rs tests/ros2 tests/nodes  # ROS's launch_testing plugins: not used here, nor for pytest >= 8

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
	rm -rf $(VENV) out .pytest_cache .hypothesis

bench: $(STAMP)
	$(VENV)/bin/ddpc bench --out out/bench.json
