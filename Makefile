# ddpc: `make test` and `make demo` set everything up on a fresh machine.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PACKAGES := src/ddpc_common src/ddpc_plant src/ddpc_estimator src/ddpc_controller src/ddpc_experiment
STAMP := $(VENV)/.ddpc-installed

.PHONY: venv test demo table2 bench clean

venv: $(STAMP)

$(STAMP): requirements.txt $(addsuffix /setup.py,$(PACKAGES))
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps $(addprefix -e ,$(PACKAGES))
	touch $@

test: $(STAMP)
	$(PY) -m pytest

demo: $(STAMP)
	$(PY) scripts/ddpc.py demo --out out

table2: demo

clean:
	rm -rf $(VENV) out .pytest_cache .hypothesis

bench: $(STAMP)
	$(PY) scripts/ddpc.py bench --out out/bench.json
