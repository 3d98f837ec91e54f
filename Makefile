# teachapp: two commands on a fresh machine.
#   make run    set up .venv and start the teaching app on the simulated robot
#   make test   set up .venv and run the whole suite (lint, types, tests)

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
NODE_STAMP := node_modules/.installed

.PHONY: run test test-lowest lint typecheck layers pytest bench browser-deps node-deps clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

# Foxglove's decoder for the node test (tests/node/): package.json + package-lock.json, `npm ci`.
# Without npm the node test skips locally (and fails under CI=true).
$(NODE_STAMP): package.json package-lock.json
	@if command -v npm >/dev/null 2>&1; then \
	  npm ci --no-audit --no-fund --loglevel=error && touch $(NODE_STAMP); \
	else \
	  echo "npm missing: the Foxglove decoder test will skip. Install node >= 20 and npm."; \
	fi

node-deps: $(NODE_STAMP)

run: $(STAMP)
	$(BIN)/teachapp serve

# Chromium for the browser tests: installed from Debian when missing and we are root;
# otherwise the browser tests say how to get it (and fail under CI=true).
browser-deps:
	@if ! command -v chromium >/dev/null 2>&1; then \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then \
	    echo "installing chromium from Debian for the browser tests"; \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	      || echo "could not install chromium; browser tests will skip (or fail under CI=true)"; \
	  else \
	    echo "chromium missing: browser tests will skip. Install it with: sudo apt-get install chromium"; \
	  fi; \
	fi

lint: $(STAMP)
	$(BIN)/ruff check teachapp tests
	$(BIN)/ruff format --check teachapp tests

typecheck: $(STAMP)
	$(BIN)/mypy teachapp

# The layer contract of pyproject.toml ([tool.importlinter]): a module imports only from below.
layers: $(STAMP)
	$(BIN)/lint-imports

# Four phases: the suite on two workers (pytest-xdist; a module's tests stay on one worker:
# tests/conftest.py); the robot-emulator tests on three workers (`--dist load`: they keep
# real-time deadlines but mostly wait on the emulated robots' clocks, under one core of CPU in
# all); the three that hold the UR's 40 ms watchdog to its own rule, alone (`strict_timing`);
# the browser tests alone (Chromium draws in software). `pytest tests/test_x.py` runs any part
# on its own, serially.
pytest: $(STAMP) browser-deps $(NODE_STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup -m "not realtime and not browser"
	$(BIN)/python -m pytest -q -n 3 --dist load -m "realtime and not strict_timing"
	$(BIN)/python -m pytest -q -m strict_timing
	$(BIN)/python -m pytest -q -m browser

test: lint typecheck layers pytest

# The same checks with every direct dependency at its lower bound in pyproject.toml (uv's
# lowest-direct resolution, in .venv-lowest): a lower bound is a version the suite passed with.
LOWEST := .venv-lowest
test-lowest:
	@test -x $(LOWEST)/bin/python || $(PYTHON) -m venv $(LOWEST)
	$(LOWEST)/bin/python -m pip install --quiet --upgrade pip uv
	$(LOWEST)/bin/uv pip install --quiet --python $(LOWEST)/bin/python --resolution lowest-direct -e '.[dev]'
	@touch $(LOWEST)/.installed
	$(MAKE) VENV=$(LOWEST) lint typecheck layers pytest

bench: $(STAMP)
	$(BIN)/teachapp bench all

clean:
	rm -rf $(VENV) .venv-lowest build *.egg-info .pytest_cache .mypy_cache .ruff_cache node_modules
