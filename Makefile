# teleograsp: every target does its own set-up on a fresh machine.
#   make run    the operator app on the MuJoCo twin (no hardware)
#   make test   lint, types and the whole headless test suite
SHELL := /bin/bash
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.teleograsp-installed
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: setup run test lint typecheck pytest browser-deps bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# The CPU build of torch lies on this disk; installing the pin first keeps pip off the CUDA build.
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[test,distributed]'
	touch $(STAMP)

setup: $(STAMP)

browser-deps:
	@if ! command -v chromium >/dev/null 2>&1; then \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq chromium >/dev/null; \
	  else echo "chromium missing: sudo apt-get install -y chromium"; fi; fi
	@if [ -f static/package.json ] && [ ! -d static/node_modules ]; then \
	  cd static && npm ci --no-audit --no-fund --loglevel=error; fi

run: setup browser-deps
	$(BIN)/webteleop

lint: setup
	$(BIN)/ruff check grasping robots scenes webteleop tests scripts examples

typecheck: setup
	$(BIN)/pyright

pytest: setup browser-deps
	$(BIN)/python -m pytest -q

test: lint typecheck pytest

bench: setup
	$(BIN)/python scripts/run_benchmarks.py --size smoke

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
