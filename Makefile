# Two-command quick start: `make demo` and `make test`. Both bootstrap .venv from nothing.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
DATA   ?= ../shared/data
PIP_FLAGS ?= -q --disable-pip-version-check

.PHONY: all venv demo test lint fmt clean help sitl-test

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed 's/:.*## /\t/'

venv: $(STAMP)  ## create .venv and install pinned dependencies (idempotent)

$(STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@echo "installing pinned dependencies into $(VENV) (first run takes a few minutes)"
	$(PY) -m pip install $(PIP_FLAGS) -c constraints.txt -e '.[dev]'
	@touch $(STAMP)

demo: $(STAMP)  ## run the main job end to end (MONITOR=1: the live monitor; DEMO_ARGS="--serial-drone 2 --autopilot px4")
	$(PY) -m tools.demo --data $(DATA)$(if $(MONITOR), --monitor)$(if $(DEMO_ARGS), $(DEMO_ARGS))

test: $(STAMP)  ## run the whole test suite and the docstring examples of the packages
	$(PY) -m pytest

sitl-test:  ## fly 1 and 3 companions on real ArduCopter SITL (ARDUCOPTER=/path [SITL_DEFAULTS=copter.parm] [SITL_TAP=1])
ifeq ($(strip $(ARDUCOPTER)),)
	@echo "sitl-test: skipped: set ARDUCOPTER=/path/to/arducopter (and SITL_DEFAULTS=/path/copter.parm)"
else
	@$(MAKE) --no-print-directory $(STAMP)
	$(PY) -m tools.sitl_test --arducopter "$(ARDUCOPTER)" $(if $(SITL_DEFAULTS),--defaults "$(SITL_DEFAULTS)") $(if $(SITL_TAP),--tap) --drones 1 --drones 3
endif

lint: $(STAMP)  ## ruff and mypy --strict
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m mypy

fmt: $(STAMP)  ## format the code
	$(PY) -m ruff format .
	$(PY) -m ruff check --fix .

clean:  ## remove the virtual environment and caches
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache build *.egg-info
