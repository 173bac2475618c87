# Every target bootstraps .venv on a fresh machine; the stamp makes it a no-op when nothing changed.
# pip keeps no cache outside .venv (--no-cache-dir): the rerun wheel alone is hundreds of MB.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PACKAGES := booster fsw plant groundstation experiments
SOURCES := $(shell find $(PACKAGES) -name '*.py')
# The packages' bytecode, compiled once per change of a source. An editable install leaves it to the first
# import, and with PYTHONDONTWRITEBYTECODE set (as on the CI machine) every process compiled all of it again:
# 0.1 s of each start of the plant and of the FSW, and of each process the tests start.
BYTECODE := $(VENV)/.bytecode
MISSION ?= missions/f9_downrange.yaml
OUT ?= runs/$(notdir $(basename $(MISSION)))

.PHONY: fly simulate test lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --no-cache-dir --upgrade pip
	$(BIN)/python -m pip install --quiet --no-cache-dir -e '.[dev]'
	touch $(STAMP)

$(BYTECODE): $(STAMP) $(SOURCES)
	$(BIN)/python -m compileall -q $(PACKAGES)
	touch $(BYTECODE)

# The whole closed loop, headless: plant, flight software and ground station; prints the run directory.
# The exit status is booster's: 0 landed, 1 any other ending.
fly: $(BYTECODE)
	$(BIN)/booster fly $(MISSION) --out $(OUT)

# Open-loop physics only (the mission's actuator schedule, no FSW).
simulate: $(BYTECODE)
	$(BIN)/booster simulate $(MISSION) --out $(OUT)-openloop

lint: $(BYTECODE)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

test: lint
	$(BIN)/python -m pytest

bench: $(BYTECODE)
	$(BIN)/python benchmarks/bench_plant.py
	$(BIN)/python benchmarks/bench_fsw.py
	$(BIN)/python benchmarks/bench_gcs.py

clean:
	rm -rf runs .pytest_cache .mypy_cache .ruff_cache .numba_cache
