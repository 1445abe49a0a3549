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

# PyTorch's own CPU wheel index (a GPU user sets TORCH_INDEX to a CUDA one, see README).
TORCH_VERSION ?= 2.13.0
TORCH_INDEX ?= https://download.pytorch.org/whl/cpu

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV) || { \
	  echo "python3 -m venv failed: on Debian/Ubuntu install python3-venv (apt-get install -y python3-venv)"; \
	  exit 1; }
	$(BIN)/pip install -q --upgrade pip
	# torch first, so the project's plain torch requirement is already met: a wheel this machine
	# already holds (pip's --find-links), else the pin from TORCH_INDEX (the CPU build by default).
	$(BIN)/pip install -q --no-index torch==$(TORCH_VERSION) 2>/dev/null \
	  || $(BIN)/pip install -q torch==$(TORCH_VERSION) --index-url $(TORCH_INDEX)
	$(BIN)/pip install -q -e '.[test,distributed]'
	touch $(STAMP)

# The headset page's packages (static/node_modules), when npm is there; without npm the app
# runs and the page says what is missing.
setup: $(STAMP)
	@if [ -f static/package.json ] && [ ! -d static/node_modules ]; then \
	  if command -v npm >/dev/null 2>&1; then \
	    cd static && npm ci --no-audit --no-fund --loglevel=error; \
	  else echo "npm not found: the headset page needs it (apt-get install -y npm)"; fi; fi

# Only the tests need these (the app itself runs without a browser on the server): chromium for
# the browser tests, libusb for the RealSense wheel (pyrealsense2) the driver tests load.
TEST_APT := chromium libusb-1.0-0
browser-deps:
	@missing=""; command -v chromium >/dev/null 2>&1 || missing="chromium"; \
	  ldconfig -p 2>/dev/null | grep -q libusb-1.0.so.0 || missing="$$missing libusb-1.0-0"; \
	  if [ -n "$$missing" ]; then \
	    if [ "$$(id -u)" = 0 ]; then apt-get update -qq && \
	      apt-get install -y -qq --no-install-recommends $$missing >/dev/null; \
	    else echo "missing:$$missing: sudo apt-get install -y --no-install-recommends $(TEST_APT)"; fi; fi

run: setup
	$(BIN)/webteleop

lint: setup
	$(BIN)/ruff check teleograsp grasping robots scenes webteleop tests scripts examples
	$(BIN)/lint-imports

typecheck: setup
	$(BIN)/pyright

pytest: setup browser-deps
	$(BIN)/python -m pytest -q

test: lint typecheck pytest

bench: setup
	$(BIN)/python scripts/run_benchmarks.py --size smoke

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
