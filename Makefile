# Every target bootstraps .venv on a fresh machine; the stamp makes it a no-op when nothing changed.
# pip keeps no cache outside .venv (--no-cache-dir): the rerun wheel alone is hundreds of MB.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
MISSION ?= missions/f9_downrange.yaml
OUT ?= runs/$(notdir $(basename $(MISSION)))

.PHONY: fly simulate test lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --no-cache-dir --upgrade pip
	$(BIN)/python -m pip install --quiet --no-cache-dir -e '.[dev]'
	touch $(STAMP)

# The whole closed loop, headless: plant, flight software and ground station; prints the run directory.
# The exit status is booster's: 0 landed, 1 any other ending.
fly: $(STAMP)
	$(BIN)/booster fly $(MISSION) --out $(OUT)

# Open-loop physics only (the mission's actuator schedule, no FSW).
simulate: $(STAMP)
	$(BIN)/booster simulate $(MISSION) --out $(OUT)-openloop

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

test: lint
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_plant.py
	$(BIN)/python benchmarks/bench_fsw.py
	$(BIN)/python benchmarks/bench_gcs.py

clean:
	rm -rf runs .pytest_cache .mypy_cache .ruff_cache .numba_cache
