# lapsim: the two set-up commands are `make demo` and `make test`.
#
# Every target installs from requirements.lock, so that a fresh clone gets the same packages
# on any day: pip, setuptools and wheel first (pinned there), then the pinned dependencies,
# then lapsim itself with --no-build-isolation (built with those pinned tools). The venv is
# made anew whenever the lock changes, so nothing that the lock dropped stays installed.
# `make lock` re-resolves the lock after a change of the ranges in pyproject.toml (keeping
# the pinned versions that still fit); `make lock-upgrade` moves every pin to the newest.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
PIP := $(BIN)/python -m pip
LOCK := requirements.lock
DEMO_TRACK ?= Monza
DEMO_CAR ?= subaru-wrx-sti-2010
# The locking tool, pinned, in a throwaway venv of its own.
UV_VERSION := 0.13.15
LOCK_VENV := .venv-lock
LOCK_ARGS := pyproject.toml requirements-build.in --extra dev --universal \
	--python-version 3.11 --custom-compile-command "make lock" -o $(LOCK)

.PHONY: demo test test-slow bench lint install dev lock lock-upgrade clean

# A new venv with the lock's pip, setuptools and wheel; made anew when the lock changes.
$(VENV)/.lock-installed: $(LOCK)
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet -c $(LOCK) pip setuptools wheel
	touch $@

$(VENV)/.installed: pyproject.toml $(VENV)/.lock-installed
	$(PIP) install --quiet -c $(LOCK) --no-build-isolation -e .
	$(PIP) check
	touch $@

$(VENV)/.dev-installed: pyproject.toml $(VENV)/.lock-installed
	$(PIP) install --quiet -r $(LOCK)
	$(PIP) install --quiet --no-deps --no-build-isolation -e .
	$(PIP) check
	touch $(VENV)/.installed $@

# numba compiles each method's kernels on their first call; compile them all now, once, in one
# process per core (about 2 minutes on 2 free cores; a quick check when the cache is warm
# already), so that the first run of any method is quick.
install: $(VENV)/.installed
	$(BIN)/lapsim warmup

dev: $(VENV)/.dev-installed

# the lap on the track's centre line, then on the car's minimum-curvature racing line: the
# two lap times, each with its line, on the two headlines
demo: install
	$(BIN)/lapsim simulate --track $(DEMO_TRACK) --car $(DEMO_CAR) --out results/demo
	$(BIN)/lapsim optimize --track $(DEMO_TRACK) --car $(DEMO_CAR) --method mincurv --out results/demo-mincurv
	@echo "results written to results/demo/ (the centre line: lap.csv, corners.csv, drivability.csv, summary.json, track_speed.png, speed.png, travel.png)"
	@echo "and to results/demo-mincurv/ (the minimum-curvature line: line.csv, lap.csv, corners.csv, drivability.csv, summary.json, track_line.png, speed.png, convergence.png)"

test: dev
	$(BIN)/python -m pytest -m "not slow" -q

test-slow: dev
	$(BIN)/python -m pytest -m slow -q

bench: install
	$(BIN)/python benchmarks/bench_simulate.py
	$(BIN)/python benchmarks/bench_startup.py

# ruff (lint and format check), then mypy even when ruff found something; fails if any did
lint: dev
	@status=0; \
	$(BIN)/ruff check src tests benchmarks || status=1; \
	$(BIN)/ruff format --check src tests benchmarks || status=1; \
	$(BIN)/mypy || status=1; \
	exit $$status

$(LOCK_VENV)/.uv-$(UV_VERSION):
	rm -rf $(LOCK_VENV)
	$(PYTHON) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/python -m pip install --quiet uv==$(UV_VERSION)
	touch $@

lock: $(LOCK_VENV)/.uv-$(UV_VERSION)
	$(LOCK_VENV)/bin/uv pip compile --quiet $(LOCK_ARGS)

lock-upgrade: $(LOCK_VENV)/.uv-$(UV_VERSION)
	$(LOCK_VENV)/bin/uv pip compile --quiet --upgrade $(LOCK_ARGS)

clean:
	rm -rf $(VENV) $(LOCK_VENV) results .pytest_cache .hypothesis .mypy_cache .ruff_cache build \
		src/*.egg-info
