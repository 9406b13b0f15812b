# The front door. On a fresh machine with Python 3.11 (venv + pip) these two
# commands are all that is needed:
#
#   make reproduce   # .venv from environment.lock, then `snakemake -j2`
#   make test        # same setup if needed, then the test suite
#
# Other targets: bench (performance benchmarks), lint (ruff, mypy, snakemake
# --lint, the GitHub workflow and CITATION.cff against their schemas, zizmor),
# lock (regenerate environment.lock from pyproject.toml), lab (JupyterLab on
# notebooks/, from environment-lab.lock; lock-lab regenerates it), report
# (results/report.html, after a run).

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
READY  := $(VENV)/.coal-ready
JOBS   ?= 2
UV_VERSION := 0.13.15

LOCK_CMD = uv pip compile pyproject.toml --extra pipeline --extra study --extra dev --generate-hashes \
	--python-version 3.11 --python-platform x86_64-manylinux_2_28 -o environment.lock

# JupyterLab lives in its own venv: its server stack brings rfc3987-syntax, which
# jsonschema then imports (about 1 s per nbformat import), and no workflow job in
# .venv should pay that. environment-lab.lock is coal's runtime dependencies plus
# jupyterlab, constrained by environment.lock, so every package the two share
# (numpy, scipy, cvxpy, clarabel, ipykernel, ...) has the same version and hash,
# and a notebook computes in the lab what it computes in the workflow.
LAB_VENV  := .venv-lab
LAB_BIN   := $(LAB_VENV)/bin
LAB_READY := $(LAB_VENV)/.coal-ready
LAB_LOCK_CMD = uv pip compile pyproject.toml --extra lab --constraint environment.lock \
	--generate-hashes --python-version 3.11 --python-platform x86_64-manylinux_2_28 \
	-o environment-lab.lock
# Extra `jupyter lab` options, e.g. LAB_ARGS="--no-browser --port=8899".
LAB_ARGS ?=

.PHONY: reproduce test bench lint lock setup lab lock-lab report test-slurm docs

# Snakemake can exit 0 after Ctrl-C with its targets unbuilt (workflow/scripts/
# sigint_repro.py); run_workflow.py reports an interrupted or unfinished run as a failure.
# WORKFLOW_ARGS: targets and options, e.g. WORKFLOW_ARGS="robustness --config sweep=smoke".
WORKFLOW_ARGS ?=
reproduce: $(READY)
	$(BIN)/python workflow/scripts/run_workflow.py $(BIN)/snakemake -j$(JOBS) $(WORKFLOW_ARGS)

test: $(READY)
	$(BIN)/python -m pytest --durations=25

# The workflow on a real SLURM cluster with --profile profiles/slurm (tests/slurm/).
# Uses the controller `scontrol ping` finds; otherwise (as root) installs Debian's
# slurm-wlm and munge and runs a single-node SLURM on localhost for the duration,
# stopping only the daemons it started. Measurements: $(SLURM_REPORT).
SLURM_REPORT ?= .snakemake/slurm-test-report.json
test-slurm: $(READY)
	mkdir -p $(dir $(SLURM_REPORT))
	COAL_SLURM_TESTS=1 COAL_SLURM_REPORT=$(abspath $(SLURM_REPORT)) \
		tests/slurm/cluster.sh run $(BIN)/python -m pytest tests/slurm
	cat $(SLURM_REPORT)

# Reports go to benchmarks/results/latest/ and benchmarks/results/speed/ (git-ignored:
# timings differ on every run, so the tree stays clean); the committed files beside them
# are measurement snapshots (benchmarks/results/README.md).
bench: $(READY)
	$(BIN)/python benchmarks/run.py --out benchmarks/results/latest --figures benchmarks/results/latest
	$(BIN)/python benchmarks/speed.py --out benchmarks/results/speed

# One page with every figure, table, check and rendered notebook of the last run,
# each with its caption (workflow/report/); run the workflow first. It is built
# even when the check fails: the check's report is a log and is kept. The
# robustness study is on it once its committed preset has been run here, i.e. once
# Snakemake holds a run record of its summary (.snakemake/metadata/, keyed by the
# path's urlsafe base64). Snakemake's per-file "Missing metadata" warnings are summed
# up in one line (workflow/scripts/report.py).
# The page lists the configuration it is given: pass the run's, e.g.
# REPORT_CONFIG="steps=30 experiment=short" REPORT=experiments/short/report.html, after
# `snakemake --config steps=30 experiment=short` (an experiment's page stays in its tree).
ROBUSTNESS_RECORD = .snakemake/metadata/$(shell printf %s results/robustness/laptop/summary.md \
	| base64 -w0 | tr '+/' '-_')
REPORT_TARGETS ?= all $(if $(wildcard $(ROBUSTNESS_RECORD)),robustness)
REPORT_CONFIG ?=
REPORT ?= results/report.html
report: $(READY)
	$(BIN)/python workflow/scripts/report.py $(BIN)/snakemake --report $(REPORT) \
		$(if $(REPORT_CONFIG),--config $(REPORT_CONFIG)) -- $(REPORT_TARGETS)

# The user guide (MyST pages in docs/guide/, the tutorial from its committed outputs)
# and the API reference from the numpydoc docstrings; any Sphinx warning fails the build.
docs: $(READY)
	$(BIN)/sphinx-build -W --keep-going -q -b html docs docs/_build/html
	@echo "User guide and API reference: docs/_build/html/index.html"

lint: $(READY)
	$(BIN)/ruff check src tests benchmarks workflow/scripts
	$(BIN)/ruff format --check src tests benchmarks workflow/scripts
	$(BIN)/mypy
	$(BIN)/python workflow/scripts/lint_workflow.py
	$(BIN)/check-jsonschema --builtin-schema vendor.github-workflows .github/workflows/ci.yml
	$(BIN)/zizmor --offline .github/workflows/
	$(BIN)/check-jsonschema --builtin-schema vendor.citation-file-format CITATION.cff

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

# JupyterLab on notebooks/, from environment-lab.lock, with the kernel `coal`
# registered inside .venv-lab (JUPYTER_PATH puts it first, so no per-user
# Jupyter state can shadow it). As root (containers, CI) jupyter refuses to start
# without --allow-root, so it is passed, and said, when the effective uid is 0.
LAB_UID ?= $(shell id -u)
LAB_ROOT := $(if $(filter 0,$(LAB_UID)),--allow-root)
lab: $(LAB_READY)
	$(if $(LAB_ROOT),@echo "make lab: running as root (uid 0, e.g. a container): passing --allow-root to jupyter lab")
	JUPYTER_PATH=$(abspath $(LAB_VENV))/share/jupyter JUPYTER_PLATFORM_DIRS=1 \
		$(LAB_BIN)/jupyter lab --ServerApp.root_dir=notebooks $(LAB_ROOT) $(LAB_ARGS)

$(LAB_READY): environment-lab.lock pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else \
		"environment-lab.lock is for Python 3.11; run: make PYTHON=/path/to/python3.11 ...")'
	test -x $(LAB_BIN)/python || $(PYTHON) -m venv $(LAB_VENV)
	$(LAB_BIN)/python -m pip install --disable-pip-version-check --require-hashes --no-deps \
		-r environment-lab.lock
	$(LAB_BIN)/python -m pip install --disable-pip-version-check --no-deps --no-build-isolation \
		-e .
	$(LAB_BIN)/python -m ipykernel install --sys-prefix --name coal --display-name "Python (coal)"
	touch $@

lock-lab: $(READY)
	$(BIN)/python -m pip install --disable-pip-version-check --quiet uv==$(UV_VERSION)
	$(BIN)/$(LAB_LOCK_CMD)
