# Quick start: `make paper` (main job) and `make test`; `make faults` is the fault study.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: paper faults test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

paper: $(STAMP)
	$(BIN)/planetfmu paper --out results

faults: $(STAMP)
	$(BIN)/planetfmu faults --out results/faults/

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/engine.py
	$(BIN)/python benchmarks/cosim.py
	$(BIN)/python benchmarks/startup.py
	$(BIN)/python benchmarks/record_files.py
	$(BIN)/python benchmarks/speed_change.py
	$(BIN)/python benchmarks/excitations.py
	$(BIN)/python benchmarks/sweep.py
	$(BIN)/python benchmarks/drivetrain.py

clean:
	rm -rf results build .pytest_cache
