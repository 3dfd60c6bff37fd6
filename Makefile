# Quick start:  make demo   (set up and run the main job)
#               make test   (set up and run the whole test suite)
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
# -e installs write no bytecode; this does (as pip does for a regular install), so that each
# ntheo command starts without compiling the package (PYTHONDONTWRITEBYTECODE=1 or not)
BYTECODE := $(BIN)/python -m compileall -q ntheo_pin

.PHONY: demo test lint clean-cache setup setup-test sysdeps bench docs clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip >/dev/null

$(VENV)/.stamp-run: pyproject.toml constraints.txt | $(BIN)/python
	$(BIN)/python -m pip install -c constraints.txt -e .
	$(BYTECODE)
	touch $@

$(VENV)/.stamp-docs: pyproject.toml constraints.txt | $(BIN)/python
	$(BIN)/python -m pip install -c constraints.txt -e '.[docs]'
	$(BYTECODE)
	touch $(VENV)/.stamp-run $@

$(VENV)/.stamp-test: pyproject.toml constraints.txt | $(BIN)/python
	$(BIN)/python -m pip install -c constraints.txt -e '.[test]'
	$(BYTECODE)
	touch $(VENV)/.stamp-run $@

setup: $(VENV)/.stamp-run
setup-test: $(VENV)/.stamp-test

# System tools used by some tests (check_urdf, headless chromium). Installed
# when we are root and they are missing; the tests skip without them unless CI=true.
sysdeps:
	@bash scripts/install_sysdeps.sh

# the aiming kernels are compiled for this machine once (cached, see ntheo_pin/numba_setup.py):
# `ntheo warmup` compiles all of them ahead (about a minute), so that the first command is fast
demo: setup
	$(BIN)/ntheo warmup
	$(BIN)/ntheo demo

lint: setup-test
	$(BIN)/ruff check ntheo_pin scripts tests
	$(BIN)/ruff format --check ntheo_pin scripts tests
	$(BIN)/mypy

test: setup-test sysdeps lint
	$(BIN)/ntheo warmup
	$(BIN)/python -m pytest -q

# API reference from the docstrings (pdoc) in build/api/; fails on any warning
docs: $(VENV)/.stamp-docs
	$(BIN)/python scripts/build_api_docs.py -o build/api

bench: setup
	$(BIN)/python -m pip install -c constraints.txt -e '.[bench]'
	$(BIN)/python scripts/bench.py

# numba's caches: beside the sources (older versions), the package's kernels-* folders
# and the per-user folder of read-only installs
clean-cache:
	find ntheo_pin -name "*.nbi" -delete -o -name "*.nbc" -delete
	rm -rf ntheo_pin/__pycache__/kernels-* "$${XDG_CACHE_HOME:-$$HOME/.cache}/ntheo_pin"

clean: clean-cache
	rm -rf $(VENV) build *.egg-info
