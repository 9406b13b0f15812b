# The front door. On a fresh machine with Python 3.11 (venv + pip) these two
# commands are all that is needed:
#
#   make reproduce   # .venv from environment.lock, then `snakemake -j2`
#   make test        # same setup if needed, then the test suite
#
# Other targets: bench (performance benchmarks), lint (ruff, mypy, snakemake
# --lint), lock (regenerate environment.lock from pyproject.toml).

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
READY  := $(VENV)/.coal-ready
JOBS   ?= 2
UV_VERSION := 0.13.15

LOCK_CMD = uv pip compile pyproject.toml --extra pipeline --extra study --extra dev --generate-hashes \
	--python-version 3.11 --python-platform x86_64-manylinux_2_28 -o environment.lock

.PHONY: reproduce test bench lint lock setup

reproduce: $(READY)
	$(BIN)/snakemake -j$(JOBS)

test: $(READY)
	$(BIN)/python -m pytest

bench: $(READY)
	$(BIN)/python benchmarks/run.py

lint: $(READY)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/mypy
	$(BIN)/snakemake --lint

setup: $(READY)

# The venv: every package pinned and hash-checked by environment.lock (pip
# refuses any file whose hash is not listed); coal itself installed editable
# without touching the network (hatchling comes from the lock); the Jupyter
# kernel registered inside the venv, so papermill's `-k coal` needs no per-user
# Jupyter state.
$(READY): environment.lock pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else \
		"environment.lock is for Python 3.11; run: make PYTHON=/path/to/python3.11 ...")'
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --disable-pip-version-check --require-hashes --no-deps \
		-r environment.lock
	$(BIN)/python -m pip install --disable-pip-version-check --no-deps --no-build-isolation \
		-e .
	$(BIN)/python -m ipykernel install --sys-prefix --name coal --display-name "Python (coal)"
	touch $@

# Regenerating the lock needs the package index; uv is pinned here, not in the lock.
lock: $(READY)
	$(BIN)/python -m pip install --disable-pip-version-check --quiet uv==$(UV_VERSION)
	$(BIN)/$(LOCK_CMD)
