"""Experiments beside the reference, byte-stable committed outputs, and the docs (issue 12).

* An experiment (any configuration but the reference) writes its own tree under
  ``experiments/`` and leaves every reference artifact byte-identical; its check is a
  report unless ``strict=true``.
* Committed text artifacts carry their floats at :data:`coal.study.precision.DIGITS`,
  which absorbs the measured cross-machine differences; figures are drawn on a grid.
* A fresh clone's workflow run leaves ``git status`` clean, also with other BLAS
  kernels (``OPENBLAS_CORETYPE``).
* Config errors in one line with a "did you mean"; the docs say what the repository holds.

Workflow runs happen in temporary copies, with the helpers of ``test_workflow``.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from coal.study.experiment import (
    CONTROL_KEYS,
    config_hash,
    differences,
    experiment_name,
    reference_config,
)
from coal.study.notebook import (
    REFERENCE_PARAMETERS,
    ParameterError,
    configuration,
    reference_parameters,
)
from coal.study.precision import DIGITS, ZERO, rounded, stable_json
from conftest import PY, REPO, REPO_COPY_IGNORE, TIMEOUT, planned_jobs, run_snakemake, workflow_env

#: The largest relative cross-machine difference measured in a committed number
#: (OPENBLAS_CORETYPE Haswell/SkylakeX/Sandybridge/Prescott, the claims' evidence).
MEASURED_REL = 5.2e-10


# ---------------------------------------------------------------- the reference and experiments


def test_the_reference_is_the_packaged_defaults_and_the_workflow_settings() -> None:
    ref = reference_config()
    defaults = yaml.safe_load((REPO / "src/coal/config/defaults.yaml").read_text())
    workflow = yaml.safe_load((REPO / "config/workflow.yaml").read_text())
    assert ref == {k: v for k, v in {**defaults, **workflow}.items() if k not in CONTROL_KEYS}
    assert experiment_name(ref) is None
    assert differences(ref) == {}


def test_any_other_value_is_an_experiment_named_by_a_stable_hash() -> None:
    ref = reference_config()
    h12 = {**ref, "horizon": 12}
    name = experiment_name(h12)
    assert name is not None and re.fullmatch(r"[0-9a-f]{10}", name)
    assert name == config_hash(dict(reversed(list(h12.items()))))  # key order is irrelevant
    assert experiment_name({**ref, "horizon": 13}) != name
    assert differences(h12) == {"horizon": (12, 14)}
    # the same setting spelled differently, and keys that only say how to run
    assert experiment_name({**ref, "horizon": 14.0}) is None
    assert experiment_name({**ref, "strict": True, "sweep": "smoke", "experiment": None}) is None
    # a given name wins, also with the reference's values
    assert experiment_name(ref, "mine") == "mine"
    with pytest.raises(ValueError, match=r"'experiment' = '\.\./x' is not allowed"):
        experiment_name(ref, "../x")


def test_rendered_configuration_flags_every_value_that_differs() -> None:
    ref = reference_config()
    text = configuration({**ref, "horizon": 12, "pairing_seeds": [0, 1]}, "h12")
    assert "experiment h12" in text and "`experiments/h12/`" in text
    flagged = [line for line in text.splitlines() if "differs" in line and line.startswith("|")]
    assert [line.split("|")[1].strip() for line in flagged] == ["**horizon**", "**pairing_seeds**"]
    assert "| **horizon** | **`12`** | `14` |" in text
    plain = configuration(None)
    assert "the reference" in plain and "differs" not in plain
    assert len([line for line in plain.splitlines() if line.startswith("| ")]) == len(ref) + 1


def test_notebook_parameters_left_none_are_the_reference_paths_from_the_repo_root() -> None:
    p = reference_parameters("fig_coalitions", sim=None, out_png="elsewhere.png")
    assert p["sim"] == str(REPO / "results/sim/coo_b.json")
    assert p["out_png"] == "elsewhere.png"  # a given value is kept
    assert p["n_snapshots"] == reference_config()["n_snapshots"]
    assert p["config"] == reference_config() and p["experiment"] is None
    table = reference_parameters("table1")
    assert table["sims"]["cir_b"] == str(REPO / "results/sim/cir_b.json")
    assert Path(table["references"]).is_file()
    with pytest.raises(ParameterError, match="no parameter 'sims'"):
        reference_parameters("fig_coalitions", sims={})


def test_reference_parameters_are_what_the_workflow_passes_the_reference_notebooks() -> None:
    """The parameters papermill injected into the committed executed notebooks (the reference
    run's, workflow/scripts/run_notebook.py) are REFERENCE_PARAMETERS; ``None`` stands for
    the reference configuration's value."""
    ref = reference_config()
    for notebook, params in REFERENCE_PARAMETERS.items():
        executed = json.loads((REPO / f"results/notebooks/{notebook}.ipynb").read_text())
        injected = executed["metadata"]["papermill"]["parameters"]
        assert injected["config"] == ref and injected["experiment"] is None, notebook
        expected = {k: ref[k] if v is None else v for k, v in params.items()}
        assert {k: injected[k] for k in expected} == expected, notebook
        assert set(injected) == {*expected, "config", "experiment"}, notebook


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("horizn=12", "unknown config key 'horizn': did you mean 'horizon'?"),
        ("n_snapshot=4", "unknown config key 'n_snapshot': did you mean 'n_snapshots'?"),
        ("pairing_seed=[1]", "did you mean 'pairing_seeds' or 'pairing'?"),
        ("zzz=1", "unknown config key 'zzz': no key is close"),
        ("n_snapshots=0", "config key 'n_snapshots' = 0 is not allowed: 0 is less than"),
        ("horizon=-1", "config key 'horizon' = -1 is not allowed: must be >= 1"),
        ("experiment=../up", "config key 'experiment' = '../up' is not allowed"),
    ],
)
def test_a_config_error_is_one_line_naming_the_key(override: str, message: str) -> None:
    proc = run_snakemake(REPO, "-n", "--config", override)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0
    lines = [line for line in out.splitlines() if "invalid configuration" in line]
    assert len(lines) == 1 and message in lines[0], out[-3000:]
    assert "additionalProperties" not in out and "properties:" not in out
    # the one line is all: no WorkflowError header, no traceback lines
    assert "WorkflowError" not in out and 'File "' not in out, out[-3000:]


def test_an_experiment_dry_run_plans_only_its_own_directory() -> None:
    proc = run_snakemake(REPO, "-n", "--config", "horizon=12")
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-3000:]
    name = config_hash({**reference_config(), "horizon": 12})
    outputs = re.findall(r"^\s*output: (.*)$", out, re.M)
    paths = [p.strip() for line in outputs for p in line.split(",")]
    assert paths and all(p.startswith(f"experiments/{name}/") for p in paths), paths
    assert "rule readme" not in out
    assert f"experiment {name}: writing to experiments/{name}/" in out


# ---------------------------------------------------------------- precision


def test_rounding_keeps_the_stated_digits_and_zeroes_rounding_noise() -> None:
    assert rounded(14004.991211194936) == 14005.0
    assert rounded(-0.0008978440653607646) == -0.000897844
    assert rounded({"a": [1.0673588778978592e-16, -1e-13, -0.0], "b": (True, 3, None)}) == {
        "a": [0.0, 0.0, 0.0],
        "b": [True, 3, None],
    }
    assert rounded(1e-9) == 1e-9  # the smallest tolerance of the study survives
    assert stable_json({"x": -1e-20}) == '{\n "x": 0.0\n}\n'
    assert ZERO < 1e-9


def test_committed_numbers_absorb_the_measured_cross_machine_differences() -> None:
    """Every float of the committed text artifacts, moved by 2x the largest measured difference,
    is written with the same bytes: no committed number sits at a rounding boundary."""
    files = ["results/table1.json", "results/check.json", "results/claims.json"]
    for name in files:
        data = json.loads((REPO / name).read_text())
        text = stable_json(data)
        assert text == (REPO / name).read_text(), f"{name} is not written at the stated precision"
        for factor in (1 - 2 * MEASURED_REL, 1 + 2 * MEASURED_REL):
            moved = json.loads(text, parse_float=lambda s, f=factor: float(s) * f)
            assert stable_json(moved) == text, name
    assert DIGITS <= 8  # 9 digits flipped numbers across the measured core types


def test_figure_levels_on_the_grid_absorb_the_measured_differences() -> None:
    from coal.study.figures import PLOT_GRID

    levels = 0.25 + np.arange(2000) * 0.0986 / 16  # exact decimals, as in the runs
    noise = 4e-12 * np.sin(np.arange(2000))  # the measured size of a cross-CPU difference
    grid = np.round(levels / PLOT_GRID) * PLOT_GRID
    assert np.array_equal(grid, np.round((levels + noise) / PLOT_GRID) * PLOT_GRID)
    # a decimal grid would not do: these levels sit on its half-way points
    assert not np.array_equal(np.round(levels, 6), np.round(levels + noise, 6))


# ---------------------------------------------------------------- the docs


def test_table1_notebook_says_how_coo_was_computed() -> None:
    source = json.loads((REPO / "notebooks/table1.ipynb").read_text())
    prose = "".join(source["cells"][0]["source"])
    assert "The reproduced value of COO/CIR is the\nmean over those seeds." not in prose
    assert "deterministic one" in prose and "says which it is" in prose
    # and the executed reference notebook does say which (computed, under the table)
    executed = (REPO / "results/notebooks/table1.ipynb").read_text()
    pairing = reference_config()["pairing"]
    if pairing == "random":
        assert "mean ± sample std over the random-pairing seeds" in executed
    else:
        assert f"one run (pairing {pairing!r} is deterministic" in executed


def test_the_committed_notebooks_show_the_reference_configuration() -> None:
    for name in ("table1", "fig_states", "fig_coalitions"):
        executed = (REPO / f"results/notebooks/{name}.ipynb").read_text()
        assert "Configuration: the reference." in executed, name
        assert "differs" not in executed, name


def test_the_committed_figures_record_their_configuration() -> None:
    for name in ("states", "coalitions"):
        png = (REPO / f"figures/{name}.png").read_bytes()
        assert b"Description\x00coal reference configuration" in png, name
        assert b"(coal reference configuration)" in (REPO / f"figures/{name}.pdf").read_bytes()


def test_outputs_that_change_from_run_to_run_are_not_committed() -> None:
    tracked = subprocess.run(
        ["git", "ls-files", "results", "figures"], cwd=REPO, capture_output=True, text=True
    ).stdout.split()
    for prefix in ("results/sim/", "results/seeds/", "results/logs/", "results/benchmarks/"):
        assert not [p for p in tracked if p.startswith(prefix)], prefix
    for path in ("results/sim/cen.json", "results/logs/x.log", "experiments/e/results/x.json"):
        ignored = subprocess.run(["git", "check-ignore", "-q", path], cwd=REPO)
        assert ignored.returncode == 0, path
    assert (REPO / "benchmarks/results/benchmarks.md").is_file()


# ---------------------------------------------------------------- workflow runs (slow)


def _tree(root: Path) -> dict[str, str]:
    """sha256 of every file of the reference: results/, figures/ and the README."""
    files = [p for d in ("results", "figures") for p in (root / d).rglob("*") if p.is_file()]
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted([*files, root / "README.md"])
    }


@pytest.mark.slow
def test_an_experiment_leaves_the_reference_byte_identical(tmp_path: Path) -> None:
    root = tmp_path / "repo"
    shutil.copytree(REPO, root, ignore=REPO_COPY_IGNORE)
    for d in ("results", "figures"):  # the reference as committed (and built here)
        shutil.copytree(REPO / d, root / d, ignore=shutil.ignore_patterns("logs", "benchmarks"))
    before = _tree(root)
    small = ["--config", "steps=12", "pairing_seeds=[0, 1]", "experiment=small"]
    proc = run_snakemake(root, "-j2", *small, check=True)
    assert _tree(root) == before
    out = root / "experiments/small"
    for artifact in (
        "results/table1.json",
        "results/check.json",
        "results/check.md",
        "results/claims.json",
        "results/config.json",
        "figures/states.png",
        "figures/coalitions.pdf",
        "results/notebooks/table1.html",
        "results/notebooks/fig_coalitions.ipynb",
    ):
        assert (out / artifact).stat().st_size > 0, artifact
    # the check failed (steps=12 is far from the paper) and was only reported
    assert not json.loads((out / "results/check.json").read_text())["passed"]
    assert "report only" in proc.stdout + proc.stderr
    record = json.loads((out / "results/config.json").read_text())
    assert record["experiment"] == "small" and record["config"]["steps"] == 12
    assert set(record["differs"]) == {"steps", "pairing_seeds"}
    assert json.loads((out / "results/table1.json").read_text())["config"]["steps"] == 12
    png = (out / "figures/states.png").read_bytes()
    assert b"coal experiment small (experiments/small/): pairing_seeds=[0, 1], steps=12" in png
    executed = (out / "results/notebooks/fig_states.ipynb").read_text()
    assert "Configuration: experiment small" in executed and "| **steps** |" in executed
    # within the experiment a figure setting reruns no simulation; the notebooks show
    # the whole configuration, so they rerun with it
    jobs = planned_jobs(run_snakemake(root, "-n", *small, "n_snapshots=4"))
    assert {"fig_coalitions", "run_config", "all"} <= set(jobs)
    assert "sim" not in jobs and "seeds" not in jobs and "claims" not in jobs
    # strict: the same runs, and the check fails the run; the reference still untouched
    proc = run_snakemake(root, "-j2", *small, "strict=true")
    assert proc.returncode != 0
    assert "out of tolerance" in proc.stdout + proc.stderr
    assert "**FAIL**" in (out / "results/check.md").read_text()
    assert _tree(root) == before


def _git(root: Path, *args: str) -> str:
    return subprocess.run(
        ["git", *args], cwd=root, capture_output=True, text=True, check=True, timeout=120
    ).stdout


@pytest.mark.slow
@pytest.mark.parametrize("coretype", [None, "Haswell"], ids=["native", "Haswell"])
def test_a_fresh_clone_reproduces_the_committed_bytes(tmp_path: Path, coretype: str | None) -> None:
    """`make reproduce` (snakemake -j2, environment installed) in a fresh clone: git status clean.

    With OPENBLAS_CORETYPE=Haswell, OpenBLAS uses other kernels than on this CPU, as on
    another machine: the runs differ in their last digits, the committed bytes must not.
    """
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True, timeout=300)
    assert not (clone / "results/sim").exists()  # the runs are not committed: all rerun
    env = workflow_env(clone)
    if coretype is not None:
        env["OPENBLAS_CORETYPE"] = coretype
    proc = subprocess.run(
        [PY, "-m", "snakemake", "-j2"],
        cwd=clone,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert (clone / "results/sim/cen.json").is_file()
    status = _git(clone, "status", "--porcelain")
    assert status == "", status + _git(clone, "diff", "--stat")


# ---------------------------------------------------------------- the check's report


def test_the_check_prints_the_digits_that_tell_two_values_apart() -> None:
    from coal.study.check import Comparison, distinct

    assert distinct(14012.0, 14000.0) == ("1.401e+04", "1.4e+04")
    assert distinct(14012.0, 14000.0, digits=5) == ("14012", "14000")
    assert distinct(14000.4, 14000.0, digits=5) == ("14000.4", "14000")
    assert distinct(0.5, 0.5) == ("0.5", "0.5")
    c = Comparison("COO(b)", 14000.0, "Table I, ACC 2015", 0.01, 14000.4, 0.4 / 14000, True)
    assert "reproduced 14000.4 vs paper 14000" in c.message()
    # at the tolerance's edge the percentage shows the decisive digits
    edge = Comparison("CEN", 100.0, "Table I", 0.01, 101.00001, 1.00001e-2, False)
    assert "+1.000010 %" in edge.message()


@pytest.mark.parametrize("report_only", [True, False])
def test_an_experiments_failed_check_says_it_exits_0(report_only: bool) -> None:
    from coal.study.check import REPORT_ONLY_NOTE, Comparison, report_markdown

    failed = [Comparison("CEN", 100.0, "Table I", 0.01, 120.0, 0.2, False)]
    passed = [Comparison("CEN", 100.0, "Table I", 0.01, 100.5, 0.005, True)]
    md = report_markdown(failed, "t.json", "r.yaml", report_only=report_only)
    assert "**FAIL" in md and (REPORT_ONLY_NOTE in md) == report_only
    assert "exits 0" in REPORT_ONLY_NOTE and "strict=true" in REPORT_ONLY_NOTE
    assert REPORT_ONLY_NOTE not in report_markdown(passed, "t.json", "r.yaml", report_only=True)


def test_the_api_reference_documents_what_a_user_calls() -> None:
    """The drawing API, the scheme and network-file constants, the built-in criteria and
    the call signatures of a criterion and a pairing rule (the build itself, with -W, is
    tests/test_architecture.py's)."""
    api = (REPO / "docs/api.rst").read_text()
    for name in (
        "coal.scheme.SCHEMES", "coal.network.NETWORK_KEYS", "coal.bargaining.coo",
        "coal.bargaining.cir", "coal.bargaining.Criterion", "coal.bargaining.PairingRule",
        "coal.study.figures.plot_coalitions", "coal.study.figures.plot_states",
        "coal.study.figures.save_figure",
    ):  # fmt: skip
        assert f":: {name}\n" in api, name
    assert "criterion(step, p1, p2, link, sol1, sol2" in api
    assert "rule(structure,\ncandidates, context)" in api
    import coal.study.figures as figures

    documented = set(re.findall(r"autofunction:: coal\.study\.figures\.(\w+)", api))
    assert {"plot_states", "plot_coalitions", "save_figure"} <= documented <= set(figures.__all__)
    conf = (REPO / "docs/conf.py").read_text()
    assert re.search(r"^copyright = \S", conf, re.M), "the footer's copyright is empty"


def test_config_documents_every_field_and_points_at_real_files() -> None:
    import dataclasses

    from coal.config import DEFAULTS_PATH, SCHEMA_PATH, Config

    doc = Config.__doc__ or ""
    attributes = doc.split("Attributes\n    ----------\n", 1)[1]
    described = set(re.findall(r"^    (\w+)$", attributes, re.M))
    assert described == {f.name for f in dataclasses.fields(Config)}
    assert "coal/config/schema.yaml" in doc and SCHEMA_PATH.is_file() and DEFAULTS_PATH.is_file()
    assert "``config/schema.yaml``" not in doc  # the old path, which does not exist


@pytest.mark.parametrize("name", ["table1", "fig_states", "fig_coalitions", "custom_network"])
def test_rendered_notebooks_show_results_first_and_load_nothing(name: str) -> None:
    """The set-up cell (tag hide-input) and the parameter cells are out of the HTML, in the
    executed .ipynb; the HTML names no CDN (tests/workflow/test_browser.py opens one offline)."""
    html = (REPO / f"results/notebooks/{name}.html").read_text()
    executed = json.loads((REPO / f"results/notebooks/{name}.ipynb").read_text())
    setup = next(c for c in executed["cells"] if "hide-input" in c["metadata"].get("tags", []))
    params = next(c for c in executed["cells"] if "parameters" in c["metadata"].get("tags", []))
    assert "require_output(" in "".join(setup["source"]) and "require_output(" not in html
    comment = "".join(params["source"]).splitlines()[0]  # "# Parameters: ..."
    assert comment.startswith("# Parameters") and comment.split(":")[0] not in html
    assert setup["outputs"] or name == "custom_network"  # the configuration table stays
    assert "cdnjs" not in html and "<script src=" not in html


def test_project_root_is_found_from_notebooks_and_refused_outside(tmp_path: Path) -> None:
    from coal.study.experiment import project_root

    assert project_root(REPO / "notebooks") == REPO.resolve()  # JupyterLab's working directory
    assert project_root(REPO) == REPO.resolve()
    (tmp_path / "Snakefile").write_text("")  # half a checkout is not one
    wanted = r"no coal checkout at or above .*: none holds Snakefile and config/workflow.yaml"
    with pytest.raises(FileNotFoundError, match=wanted):
        project_root(tmp_path)
