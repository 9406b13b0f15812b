# Configuration, validation and helpers shared by every rule.
#
# The experiment's parameters come from the package defaults (the same file that
# `coal run` reads), the workflow-only keys from config/workflow.yaml, and both
# can be overridden with `--config KEY=VALUE`. Everything is validated here, at
# parse time, so a bad value fails before any job runs.

import ast
import difflib
import json
import shlex
import sys
from pathlib import Path

import jsonschema
import yaml
from snakemake.exceptions import WorkflowError
from snakemake.utils import min_version

min_version("9.0")

PKG = Path("src/coal")
EXPERIMENT_SCHEMA = PKG / "config" / "schema.yaml"
WORKFLOW_SCHEMA = Path("config/workflow.schema.yaml")
REFERENCES = "references.yaml"

# Every job runs the Python that runs Snakemake (the venv's), never whatever
# `python` happens to be first on PATH.
PY = shlex.quote(sys.executable)

_WORKFLOW_SCHEMA = yaml.safe_load(WORKFLOW_SCHEMA.read_text())
_EXPERIMENT_KEYS = list(yaml.safe_load(EXPERIMENT_SCHEMA.read_text())["properties"])
_WORKFLOW_KEYS = list(_WORKFLOW_SCHEMA["properties"])


def _config_error(message):
    """Print a bad configuration in one line and stop (exit status 1).

    A raised WorkflowError would be printed with its file, line and two traceback
    lines; the user needs only the key, the value and what is allowed.
    """
    print(f"invalid configuration: {message}", file=sys.stderr)
    raise SystemExit(1)


def _validate_config(cfg):
    """Validate the merged config; raise a one-line WorkflowError naming the first bad key.

    An unknown key is named with the nearest valid ones (a typo: `horizn` -> `horizon`);
    a bad value with the key, the value and what is allowed. The schemas are not printed.
    """
    allowed = sorted([*_EXPERIMENT_KEYS, *_WORKFLOW_KEYS])
    for key in sorted(set(cfg) - set(allowed), key=str):
        near = difflib.get_close_matches(str(key), allowed, n=3, cutoff=0.6)
        hint = f"did you mean {' or '.join(map(repr, near))}?" if near else "no key is close"
        raise _config_error(
            f"unknown config key {key!r}: {hint} (keys: src/coal/config/schema.yaml, "
            f"{WORKFLOW_SCHEMA}; `coal keys` lists the experiment's)"
        )
    workflow_part = {k: v for k, v in cfg.items() if k in _WORKFLOW_KEYS}
    experiment_part = {k: v for k, v in cfg.items() if k in _EXPERIMENT_KEYS}
    errors = jsonschema.Draft202012Validator(_WORKFLOW_SCHEMA).iter_errors(workflow_part)
    error = min(errors, key=lambda e: [str(p) for p in e.absolute_path], default=None)
    if error is not None:
        key = error.absolute_path[0] if error.absolute_path else None
        if key is None:  # a required key is missing
            raise _config_error(f"{error.message} ({WORKFLOW_SCHEMA})")
        desc = _WORKFLOW_SCHEMA["properties"][key].get("description", "")
        raise _config_error(
            f"config key {key!r} = {workflow_part[key]!r} is not allowed: {error.message} ({desc})"
        )
    # The package's own check: the same one-line wording as `coal run`, and what JSON
    # Schema cannot say (NaN, inf).
    sys.path.insert(0, str(Path("src").resolve()))
    try:
        from coal.config import ConfigError, validate_mapping

        validate_mapping(experiment_part)
    except ConfigError as exc:
        raise _config_error(str(exc)) from None
    finally:
        sys.path.pop(0)
    return experiment_part


def _typed(value):
    """Read text from `--config` as YAML, as `coal run --set` does.

    Snakemake parses `--config` values as int, float or bool, and otherwise keeps
    text, also inside lists (`pairing_seeds=[0,1]` gives ['0', '1']) and for
    `null`. Text that YAML reads as something else takes that type; text stays
    text (`pairing=random`).
    """
    if isinstance(value, list):
        return [_typed(v) for v in value]
    if isinstance(value, dict):
        return {k: _typed(v) for k, v in value.items()}
    if isinstance(value, str):
        try:
            return yaml.safe_load(value) if value.strip() else value
        except yaml.YAMLError:
            return value
    return value


for _key in list(config):
    config[_key] = _typed(config[_key])

EXPERIMENT = _validate_config(config)

# ---- the reference, or an experiment beside it ------------------------------------
# The reference configuration (packaged defaults + config/workflow.yaml) writes the
# committed results/ and figures/ and updates the README. Any other configuration, or
# one named with `--config experiment=NAME`, is an experiment: the same layout under
# experiments/<NAME or a hash of the configuration>/, and neither the README nor the
# reference is touched. coal.study.experiment decides, as the notebooks do.
sys.path.insert(0, str(Path("src").resolve()))
try:
    from coal.study.experiment import EXPERIMENTS_DIR, differences, experiment_name, output_config
finally:
    sys.path.pop(0)

#: What shapes the outputs: passed to the notebooks, recorded in results/config.json.
RUN_CONFIG = output_config(config)
try:
    EXPERIMENT_NAME = experiment_name(config, config.get("experiment"))
except ValueError as exc:
    raise _config_error(str(exc)) from None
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

# `--set KEY=VALUE` for every experiment key: the jobs see exactly the validated
# config. JSON is valid YAML, which is how `coal` parses each value.
SET_ARGS = " ".join(
    f"--set {shlex.quote(f'{k}={json.dumps(EXPERIMENT[k])}')}" for k in _EXPERIMENT_KEYS
)
# Only a random pairing makes a run depend on its seed; with a deterministic one
# (sequential, imbalance) every seed gives the same run, so only the configured
# seed is run and Table I says so.
SEEDS = (
    [int(s) for s in config["pairing_seeds"]]
    if EXPERIMENT["pairing"] == "random"
    else [int(EXPERIMENT["seed"])]
)

# Table I's runs, and the coalitional ones that are also run once per pairing seed.
RUNS = ["cen", "dec", "coo_a", "coo_b", "cir_a", "cir_b"]
COALITIONAL = [r for r in RUNS if "_" in r]


def scheme_args(run):
    """`--scheme coo --cost b` for run id `coo_b`."""
    scheme, _, cost = run.partition("_")
    return f"--scheme {scheme} --cost {cost}" if cost else f"--scheme {scheme}"


# ---- package sources as inputs ----------------------------------------------
# A rule depends on the modules its entry point imports, transitively, plus the
# packaged config files. Touching src/coal/figures.py reruns the figures only;
# touching src/coal/mpc.py reruns everything.


def _module_file(name):
    parts = name.split(".")
    if parts[0] != "coal":
        return None
    base = PKG.joinpath(*parts[1:])
    for cand in (base.with_suffix(".py"), base / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def _runtime_nodes(tree):
    """Every AST node except those under ``if TYPE_CHECKING:`` (imports for types only)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            test = getattr(child, "test", None)
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(test):
                todo += child.orelse
                continue
            todo.append(child)


def _imports(tree):
    """Names of the coal modules imported anywhere in an AST (lazy imports included)."""
    names = []
    for node in _runtime_nodes(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
            names += [f"{node.module}.{a.name}" for a in node.names]
    return [n for n in names if n == "coal" or n.startswith("coal.")]


def _closure(names):
    seen, todo = set(), list(names)
    while todo:
        name = todo.pop()
        parts = name.split(".")
        # importing coal.x runs coal/__init__.py first
        for i in range(1, len(parts) + 1):
            f = _module_file(".".join(parts[:i]))
            if f is not None and f not in seen:
                seen.add(f)
                todo += _imports(ast.parse(f.read_text(), str(f)))
    files = {str(f) for f in seen}
    if str(PKG / "config.py") in files:
        files |= {str(p) for p in sorted((PKG / "config").glob("*.yaml"))}
    return sorted(files)


def sources(*modules):
    """Package files that the given modules need (e.g. ``sources("coal.cli")``)."""
    missing = [m for m in modules if _module_file(m) is None]
    # A missing entry module stays an input, so Snakemake reports it by name.
    return [*_closure(modules), *(f"{PKG.joinpath(*m.split('.')[1:])}.py" for m in missing)]


def notebook_sources(path):
    """Package files imported by the code cells of a notebook."""
    p = Path(path)
    if not p.is_file():
        return sources("coal")
    cells = json.loads(p.read_text())["cells"]
    code = "\n".join(
        "\n".join(
            line
            for line in "".join(c["source"]).splitlines()
            if not line.lstrip().startswith(("%", "!"))
        )
        for c in cells
        if c["cell_type"] == "code"
    )
    return _closure(["coal", *_imports(ast.parse(code, str(p)))])


# ---- notebooks ----------------------------------------------------------------
# papermill runs each notebook in the venv's kernel `coal`, registered inside the
# venv (`python -m ipykernel install --sys-prefix --name coal`, done by `make`).
# JUPYTER_PATH puts the venv's kernels first, so no per-user Jupyter state can
# shadow it.
KERNEL = "coal"
_JUPYTER = Path(sys.prefix) / "share" / "jupyter"
_KERNEL_JSON = _JUPYTER / "kernels" / KERNEL / "kernel.json"


def _literal(text):
    """Escape braces so that Snakemake's shell formatting leaves ``text`` as it is."""
    return text.replace("{", "{{").replace("}", "}}")


_NB_ENV = (
    f"JUPYTER_PATH={shlex.quote(str(_JUPYTER))} JUPYTER_PLATFORM_DIRS=1 MPLBACKEND=Agg "
    "PYDEVD_DISABLE_FILE_VALIDATION=1"
)
_NB_KERNEL_CHECK = (
    f"test -f {shlex.quote(str(_KERNEL_JSON))} || {{ echo 'Jupyter kernel {KERNEL} is not "
    f"registered in {sys.prefix}: run make reproduce, or {sys.executable} -m ipykernel "
    f"install --sys-prefix --name {KERNEL}' >&2; exit 1; }}"
)


#: Strips papermill's stamps and renders HTML; an input of every notebook rule.
RENDERER = "workflow/scripts/render_notebook.py"


def papermill_args(**params):
    """papermill `-r` (text) / `-y` (YAML) arguments; every value is quoted for the shell."""
    out = []
    for name, value in params.items():
        if isinstance(value, str):
            out.append(f"-r {name} {shlex.quote(value)}")
        else:
            dumped = yaml.safe_dump({name: value}, default_flow_style=True).strip()
            out.append(f"-y {shlex.quote(dumped)}")
    return " ".join(out)


# A failing notebook: papermill writes the executed copy, with the traceback in
# the failing cell, to the rule's `log.notebook` (logs are kept when a job
# fails) and exits non-zero; Snakemake then deletes the job's outputs. Every
# artifact a notebook writes goes through coal's atomic writers (temporary file
# + rename), so an interrupted or failed job never leaves a plausible
# half-written file, and Snakemake's incomplete-output tracking (rerun-incomplete
# in profiles/default) reruns the job next time.
NOTEBOOK_SHELL = "\n".join(
    [
        _literal(_NB_KERNEL_CHECK),
        f"{_literal(_NB_ENV)} {PY} -m papermill {{input.notebook:q}} {{log.notebook:q}} "
        f"-k {KERNEL} --cwd . --no-progress-bar --log-output {{params.parameters}} "
        "> {log.stderr:q} 2>&1",
        f"{PY} {RENDERER} {{log.notebook:q}} {{output.html:q}} "
        ">> {log.stderr:q} 2>&1",
    ]
)


# ---- the robustness sweep's chunks (rules in robustness.smk) -----------------------
# The chunk list is computed by an input function, so a space file is read (and fully
# validated, naming the bad key) only when its points.csv is requested: the default target
# does not pay for it.

SWEEP_DIR = "results/robustness/{preset}"
SWEEP_SPACE = "config/sweep/{preset}.yaml"

if not Path(SWEEP_SPACE.format(preset=config["sweep"])).is_file():
    raise WorkflowError(
        f"invalid configuration: sweep = {config['sweep']!r} is not allowed: no space file "
        f"{SWEEP_SPACE.format(preset=config['sweep'])}; presets: "
        + ", ".join(sorted(p.stem for p in Path("config/sweep").glob("*.yaml")))
    )

_SWEEP_SIZES = {}


def sweep_n_points(preset):
    """Number of points of a preset's design (the space is validated in full, once)."""
    if preset not in _SWEEP_SIZES:
        sys.path.insert(0, str(Path("src").resolve()))
        try:
            from coal.study.robustness.space import SpaceError, load_space

            _SWEEP_SIZES[preset] = len(load_space(SWEEP_SPACE.format(preset=preset)).points())
        except SpaceError as exc:
            raise WorkflowError(f"invalid space file: {exc}") from None
        finally:
            sys.path.pop(0)
    return _SWEEP_SIZES[preset]


def sweep_ranges(preset):
    """``(start, stop)`` of every chunk: consecutive points, ``sweep_chunk_size`` each."""
    n, size = sweep_n_points(preset), int(config["sweep_chunk_size"])
    return [(a, min(a + size, n)) for a in range(0, n, size)]


def sweep_chunk_files(kind):
    def files(wildcards):
        suffix = {"rows": ".csv", "timings": ".timings.csv"}[kind]
        return [
            f"{SWEEP_DIR.format(preset=wildcards.preset)}/chunks/{a}-{b}{suffix}"
            for a, b in sweep_ranges(wildcards.preset)
        ]

    return files
