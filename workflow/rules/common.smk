# Configuration, paths and code inputs shared by every rule: wiring only. The logic is in
# the package (coal.study.workflow, .experiment, .robustness.space) and in
# workflow/scripts/run_notebook.py. The experiment's parameters come from the package
# defaults (the file `coal run` reads), the workflow's from config/workflow.yaml, both
# overridable with `--config KEY=VALUE`, and all validated at parse time, before any job.

import shlex
import sys
from functools import cache
from glob import glob
from pathlib import Path

from snakemake.exceptions import WorkflowError
from snakemake.utils import min_version

from coal import SCHEMES
from coal.study.experiment import EXPERIMENTS_DIR, differences, experiment_name, output_config
from coal.study.workflow import check_config, job_config

min_version("9.0")

WORKFLOW_SCHEMA = "workflow/schemas/workflow.schema.yaml"
REFERENCES = "references.yaml"
# Every job runs the Python that runs Snakemake (the venv's), never whatever `python`
# happens to be first on PATH.
PY = shlex.quote(sys.executable)


def _config_error(message):
    """Print a bad configuration in one line and stop (a WorkflowError would add a traceback)."""
    print(f"invalid configuration: {message}", file=sys.stderr)
    raise SystemExit(1)


# ---- the reference, or an experiment beside it ------------------------------------
# The reference configuration (packaged defaults + config/workflow.yaml) writes the
# committed results/ and figures/ and updates the README. Any other configuration, or one
# named with `--config experiment=NAME`, is an experiment: the same layout under
# experiments/<NAME or a hash of the configuration>/, and neither the README nor the
# reference is touched. coal.study.experiment decides, as the notebooks do.
try:
    config.update(check_config(config, WORKFLOW_SCHEMA))
    EXPERIMENT_NAME = experiment_name(config, config.get("experiment"))
except ValueError as exc:  # WorkflowConfigError, or a bad experiment name
    _config_error(str(exc))

#: What the simulations read (their one configuration file, rule job_config).
JOB_CONFIG = job_config(config)
#: What shapes the outputs: passed to the notebooks, recorded in results/config.json.
RUN_CONFIG = output_config(config)
IS_REFERENCE = EXPERIMENT_NAME is None
#: Every output of this run lives under OUT: `.` for the reference.
OUT = Path(".") if IS_REFERENCE else EXPERIMENTS_DIR / EXPERIMENT_NAME
#: The reference check fails the run; an experiment's is a report unless strict=true.
STRICT = IS_REFERENCE or bool(config["strict"])
CONFIG_DIFF = {k: {"value": v, "reference": r} for k, (v, r) in differences(config).items()}


def out(path):
    """An output path under OUT (the one place an output path gets its root)."""
    return str(OUT / path)


if not IS_REFERENCE:
    print(
        f"experiment {EXPERIMENT_NAME}: writing to {OUT}/ (differs from the reference in "
        f"{', '.join(CONFIG_DIFF) or 'nothing'}); check "
        f"{'fails the run' if STRICT else 'is a report (strict=true to fail)'}",
        file=sys.stderr,
    )

# Only a random pairing makes a run depend on its seed; with a deterministic one
# (sequential, imbalance) every seed gives the same run, so only the configured seed is
# run and Table I says so.
SEEDS = (
    [int(s) for s in config["pairing_seeds"]]
    if JOB_CONFIG["pairing"] == "random"
    else [int(JOB_CONFIG["seed"])]
)

# Table I's runs, and the coalitional ones that are also run once per pairing seed.
RUNS = [scheme.run_id for scheme in SCHEMES]
COALITIONAL = [scheme.run_id for scheme in SCHEMES if scheme.coalitional]


def scheme_args(run):
    """`--scheme coo --cost b` for run id `coo_b`."""
    scheme, _, cost = run.partition("_")
    return f"--scheme {scheme} --cost {cost}" if cost else f"--scheme {scheme}"


# ---- code as inputs, by layer ---------------------------------------------------------
# A simulation depends on the core; a study rule on the core plus the study's modules it
# runs (its top-level modules, "*.py", and a subpackage by name, e.g. "claims"). So
# editing a claim (src/coal/study/claims/) reruns the claims, never a simulation.


def code(*study):
    """The core's files, plus the study files (patterns) or subpackages (names) given."""
    files = glob("src/coal/*.py") + glob("src/coal/config/*.yaml")
    for name in study:
        where = f"src/coal/study/{name}"
        files += glob(where) if "." in name else glob(f"{where}/*.py") + glob(f"{where}/*.yaml")
    return sorted(set(files))


# ---- notebooks: the rule `notebook` (notebooks.smk) is every notebook rule's shape --------
NOTEBOOK_RUNNER = "workflow/scripts/run_notebook.py"


def notebook_log(name):
    """The executed copy (kept when the notebook fails) and papermill's messages."""
    log = {"notebook": f"results/notebooks/{name}.ipynb", "stderr": f"results/logs/{name}.log"}
    return {k: out(v) for k, v in log.items()}


# ---- the robustness sweep's chunks (rules in robustness.smk) ---------------------------
# An input function: a space file is read (and fully validated) only when its points.csv
# is requested, so the default target does not pay for it.
SWEEP_DIR = "results/robustness/{preset}"
SWEEP_SPACE = "config/sweep/{preset}.yaml"

if not Path(SWEEP_SPACE.format(preset=config["sweep"])).is_file():
    raise WorkflowError(
        f"invalid configuration: sweep = {config['sweep']!r} is not allowed: no space file "
        f"{SWEEP_SPACE.format(preset=config['sweep'])}; presets: "
        + ", ".join(sorted(p.stem for p in Path("config/sweep").glob("*.yaml")))
    )


@cache
def sweep_ranges(preset):
    """``(start, stop)`` of every chunk of a preset (coal.study.robustness.space)."""
    from coal.study.robustness.space import SpaceError, chunk_ranges

    try:
        return chunk_ranges(SWEEP_SPACE.format(preset=preset), int(config["sweep_chunk_size"]))
    except SpaceError as exc:
        raise WorkflowError(f"invalid space file: {exc}") from None


def sweep_chunk_files(suffix):
    """The chunk files of a preset's sweep: `.csv` (rows) or `.timings.csv`."""
    return lambda wc: [
        f"{SWEEP_DIR.format(preset=wc.preset)}/chunks/{a}-{b}{suffix}"
        for a, b in sweep_ranges(wc.preset)
    ]
