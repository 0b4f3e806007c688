# ddpmi-console: two commands do all the set-up on a fresh Debian 12 machine (as root):
#   make console   installs what the console needs, then opens it on the simulated robot
#   make test      installs what is missing, then runs the checks (ruff, mypy) and the whole test suite
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.ddpmi-installed
CONSOLE_STAMP := $(VENV)/.ddpmi-console-installed
CONSOLE_ARGS ?=
PYTEST_ARGS ?=

.PHONY: console test check lint typecheck format bench system system-console venv venv-console clean-venv

# --- set-up -------------------------------------------------------------------------------------
system:            ## every Debian package (rendering, browser, ROS 1)
	scripts/setup-system.sh rendering browser ros

system-console:    ## what the simulated console needs (rendering)
	scripts/setup-system.sh rendering

$(PY):
	$(PYTHON) -m venv $(VENV) || { scripts/setup-system.sh python && $(PYTHON) -m venv $(VENV); }
	$(PY) -m pip install -q --upgrade pip

# the console alone: the package without extras (no browser driver, figures or test tools)
$(CONSOLE_STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -q -e .
	touch $(CONSOLE_STAMP)

# everything the checks and the tests need (the console's packages included)
$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP) $(CONSOLE_STAMP)

venv-console: $(CONSOLE_STAMP)

venv: $(STAMP)

# --- the two commands ---------------------------------------------------------------------------
console: system-console venv-console
	$(VENV)/bin/ddpmi console $(CONSOLE_ARGS)

test: system venv check
	$(VENV)/bin/python -m pytest $(PYTEST_ARGS)

# --- development --------------------------------------------------------------------------------
check: lint typecheck  ## what CI checks before the tests

lint: venv
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

typecheck: venv    ## mypy, configured in pyproject.toml (strict on app/control)
	$(VENV)/bin/mypy

format: venv
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

bench: system venv
	$(VENV)/bin/ddpmi bench perf --json

clean-venv:
	rm -rf $(VENV)
