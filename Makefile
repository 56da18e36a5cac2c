# Two entry points for a fresh machine (see README): `make train` and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip
	$(BIN)/pip install -e ".[dev]"
	touch $@

.PHONY: install train test lint fidelity records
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
