# lapsim: the two set-up commands are `make demo` and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
DEMO_TRACK ?= Monza
DEMO_CAR ?= subaru-wrx-sti-2010

.PHONY: demo test test-slow bench install dev clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.dev-installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(VENV)/.installed $@

install: $(VENV)/.installed

dev: $(VENV)/.dev-installed

demo: install
	$(BIN)/lapsim simulate --track $(DEMO_TRACK) --car $(DEMO_CAR) --out results/demo
	@echo "results written to results/demo/ (lap.csv, summary.json, track_speed.png, speed.png)"

test: dev
	$(BIN)/python -m pytest -m "not slow" -q

test-slow: dev
	$(BIN)/python -m pytest -m slow -q

bench: install
	$(BIN)/python benchmarks/bench_simulate.py

clean:
	rm -rf $(VENV) results .pytest_cache .hypothesis build src/*.egg-info
