# Two entry points for a fresh machine (see README): `make train` and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip
	$(BIN)/pip install --no-compile -e ".[dev]"  # no byte-compiling of every module: Python does it on import
	touch $@

.PHONY: install train test lint fidelity records opensim
install: $(BIN)/.installed

# The main job: the default training run (AT_SD3 on the leg, about 30 min on 2 CPU cores),
# written to runs/default-<time>/.
train: install
	$(BIN)/atsd3 train

fidelity: install
	$(BIN)/atsd3 fidelity

# The recorded benchmark figures against their targets (a report, not a test; benchmarks/RESULTS.md).
records: install
	$(BIN)/python benchmarks/check_records.py

test: install
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# OpenSim 4.6 and osim-rl 3.0.11's L2M2019Env in a venv of their own (`atsd3 opensim` drives it in a
# subprocess): osim-rl needs scipy < 1.14 (interp2d) beside this project's pinned scipy, and installs a
# top-level `envs` package that would shadow ours. The one change for OpenSim 4.6: the prescribed
# controller takes the actuator's name.
OPENSIM_VENV ?= .venv-opensim
opensim: $(OPENSIM_VENV)/.installed
$(OPENSIM_VENV)/.installed:
	$(PYTHON) -m venv $(OPENSIM_VENV)
	$(OPENSIM_VENV)/bin/pip install "opensim==4.6" "scipy==1.13.1" "gym==0.26.2" "numpy==2.2.6"
	$(OPENSIM_VENV)/bin/pip install --no-deps "osim-rl==3.0.11"
	$(OPENSIM_VENV)/bin/python -I atsd3_jax/analysis/opensim_worker.py --patch-osim-rl
	touch $@
