"""The Snakemake workflow, end to end, in temporary copies of the repository.

The committed ``results/`` and ``figures/`` are never touched: every run happens
in a copy, with ``PYTHONPATH`` pointing at the copy's ``src`` so that the copy's
code is what runs. The whole workflow runs once with the default configuration
(the reference check must pass); interruption, determinism and failure tests use
a small configuration and a subset of the targets, to keep the suite to a few
minutes.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from coal.study.check import compare
from coal.study.figures import snapshot_steps
from coal.study.notebook import ParameterError, require_file, require_files, require_int
from coal.study.tables import MAX_TOLERANCE, inject_markdown, load_references
from conftest import (
    PY,
    REPO,
    SMALL_OUT,
    SMALL_RUN,
    copy_repo,
    group_alive,
    planned_jobs,
    run_snakemake,
    spawn,
    workflow_env,
)

SMALL_TARGETS = ["table1", "fig_states", "fig_coalitions"]


# ---------------------------------------------------------------- helpers


def _digests(root: Path) -> dict[str, str]:
    """sha256 of every result JSON, table and figure (not logs, benchmarks or notebooks)."""
    files = [
        *root.glob("results/**/*.json"),
        *root.glob("results/table1.*"),
        *root.glob("figures/*.png"),
        *root.glob("figures/*.pdf"),
    ]
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(set(files))
        if "benchmarks" not in p.parts
    }


#: The default target's rules that run the study (src/coal/study/*.py), not a simulation.
STUDY_RULES = (
    "table1", "fig_states", "fig_coalitions", "custom_network", "check", "claims", "readme",
    "run_config",
)  # fmt: skip


def _up_to_date_copy(dst: Path, *targets: str) -> Path:
    """A copy of the repository whose every output of ``targets`` exists and is up to date.

    The outputs are empty files, made up to date by ``snakemake --touch`` (in the DAG's
    order), so that a dry run after an edit plans exactly what the edit reruns, without
    running anything.
    """
    root = copy_repo(dst)
    dry = run_snakemake(root, "-n", "-F", "--", *targets, check=True)
    outputs = re.findall(r"^\s*output: (.*)$", dry.stdout + dry.stderr, re.M)
    for path in (p.strip() for line in outputs for p in line.split(",")):
        (root / path).parent.mkdir(parents=True, exist_ok=True)
        (root / path).touch()
    run_snakemake(root, "--touch", "-j1", "--", *targets, check=True)
    assert planned_jobs(run_snakemake(root, "-n", "--", *targets)) == {}
    return root


def test_editing_a_claim_reruns_no_simulation(tmp_path: Path) -> None:
    """The rules' code inputs go by layer (common.smk's code()): an edited claim
    (src/coal/study/claims/) reruns the claims and what reads them, never a simulation."""
    root = _up_to_date_copy(tmp_path / "repo", "all")
    with (root / "src/coal/study/claims/costs.py").open("a") as fh:
        fh.write("# an edit\n")
    assert planned_jobs(run_snakemake(root, "-n")) == {"claims": 1, "all": 1}
    # a core module reruns every simulation; a study module every study rule, no simulation
    run_snakemake(root, "--touch", "-j1", check=True)
    (root / "src/coal/study/tables.py").touch()
    assert planned_jobs(run_snakemake(root, "-n")) == {rule: 1 for rule in (*STUDY_RULES, "all")}
    run_snakemake(root, "--touch", "-j1", check=True)
    (root / "src/coal/config/defaults.yaml").touch()
    jobs = planned_jobs(run_snakemake(root, "-n"))
    assert jobs["sim"] == 6 and jobs["seeds"] == 4


def _interrupt(root: Path, sig: signal.Signals) -> None:
    """Start the small workflow, kill its whole process group with ``sig`` mid-run."""
    # spawn(): its own group, with SIGINT at its default even when this test run inherited
    # it ignored (started in the background), so that the signal is a real Ctrl-C.
    proc = spawn(
        [PY, "-m", "snakemake", "-j2", *SMALL_RUN, "--", *SMALL_TARGETS],
        cwd=root,
        env=workflow_env(root),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 600
    while not list(root.glob(f"{SMALL_OUT}/results/sim/*.json")):  # one job done, others running
        assert proc.poll() is None, "the workflow ended before it could be interrupted"
        assert time.monotonic() < deadline, "no simulation finished within 600 s"
        time.sleep(0.2)
    time.sleep(1.0)
    os.killpg(proc.pid, sig)
    proc.wait(timeout=300)
    if sig == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
    # Snakemake's exit 0 after SIGINT, seen in full-suite runs, was the test run's inherited
    # SIGINT disposition (ignored: the suite ran in the background), which every child
    # inherited, so nothing was interrupted (workflow/scripts/sigint_repro.py shows both
    # cases). With the default disposition an interrupted run must fail.
    assert proc.returncode != 0, "the interrupted run claims success"
    assert not (root / SMALL_OUT / "results/table1.json").exists(), "the interrupted run finished"


# ---------------------------------------------------------------- fast unit tests


_CHILD_TEST = """
import os, sys, time
from pathlib import Path
from conftest import spawn

def test_leaves_children_running():
    sleeper = [sys.executable, "-c", "import os, time; os.fork(); time.sleep(300)"]
    groups = [spawn(sleeper).pid, spawn(sleeper).pid]  # each leader has a child of its own
    Path(os.environ["PGIDS"]).write_text(" ".join(map(str, groups)))
    if os.environ["HOW"] != "exit":
        time.sleep(300)
"""


@pytest.mark.parametrize("how", ["SIGTERM", "SIGHUP", "exit"])
def test_the_harness_ends_every_child_group_however_the_session_ends(
    tmp_path: Path, how: str
) -> None:
    """A pytest session stopped by SIGTERM (``make test-slurm`` under an outer timeout),
    SIGHUP, or ending normally, leaves none of the process groups it started."""
    test = tmp_path / "test_child.py"
    test.write_text(_CHILD_TEST)
    pgids = tmp_path / "pgids"
    env = {**os.environ, "PYTHONPATH": str(REPO / "tests"), "PGIDS": str(pgids), "HOW": how}
    session = spawn(
        [PY, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(test)],
        cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not (pgids.is_file() and pgids.read_text()):
        assert session.poll() is None or how == "exit", "the inner session ended early"
        assert time.monotonic() < deadline, "the inner test never started its children"
        time.sleep(0.1)
    groups = [int(v) for v in pgids.read_text().split()]
    assert len(groups) == 2 and all(group_alive(g) for g in groups)
    if how != "exit":
        os.kill(session.pid, getattr(signal, how))  # the session only, not its group
    session.wait(timeout=120)
    if how != "exit":
        assert session.returncode == -getattr(signal, how)  # it still dies of the signal
    deadline = time.monotonic() + 30
    while any(group_alive(g) for g in groups) and time.monotonic() < deadline:
        time.sleep(0.1)
    alive = [g for g in groups if group_alive(g)]
    assert not alive, f"process groups {alive} outlived the session ({how})"


def test_references_file_is_well_formed() -> None:
    refs = load_references(REPO / "references.yaml")
    assert set(refs) == {"CEN", "DEC", "COO(a)", "COO(b)"}
    assert {r.source for r in refs.values()} == {"Table I, ACC 2015"}
    assert [r.value for r in refs.values()] == [1.40e4, 4.68e4, 1.51e4, 1.46e4]
    assert all(0 < r.tolerance <= MAX_TOLERANCE for r in refs.values())


def test_references_refuse_a_loose_tolerance(tmp_path: Path) -> None:
    data = yaml.safe_load((REPO / "references.yaml").read_text())
    data["table1"]["DEC"]["tolerance"] = 0.03
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=r"'DEC'.*tolerance = 0.03 is not allowed"):
        load_references(tmp_path / "r.yaml")


@pytest.mark.parametrize("label", ["CEN", "DEC", "COO(a)", "COO(b)"])
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_check_fails_on_a_two_percent_error(label: str, direction: float) -> None:
    refs = load_references(REPO / "references.yaml")
    rows = [{"label": k, "reproduced": r.value} for k, r in refs.items()]
    assert all(c.passed for c in compare(rows, refs))
    for row in rows:
        if row["label"] == label:
            row["reproduced"] *= 1 + direction * (0.02 + 1e-9)
    failed = [c for c in compare(rows, refs) if not c.passed]
    assert [c.label for c in failed] == [label]
    assert label in failed[0].message() and "out of tolerance" in failed[0].message()


def test_check_fails_on_a_missing_entry() -> None:
    refs = load_references(REPO / "references.yaml")
    rows = [{"label": "CEN", "reproduced": refs["CEN"].value}]
    assert [c.label for c in compare(rows, refs) if not c.passed] == ["DEC", "COO(a)", "COO(b)"]


def test_inject_markdown_replaces_only_between_markers() -> None:
    doc = "a\n<!-- table1:start -->\nold\n<!-- table1:end -->\nb\n"
    new = inject_markdown(doc, "| x |\n")
    assert new == "a\n<!-- table1:start -->\n| x |\n<!-- table1:end -->\nb\n"
    assert inject_markdown(new, "| x |\n") == new
    with pytest.raises(ValueError, match="exactly once"):
        inject_markdown("no markers", "x")


def test_notebook_parameter_checks_name_parameter_value_and_rule(tmp_path: Path) -> None:
    with pytest.raises(
        ParameterError, match=r"'n_snapshots' = 'many' is not allowed: must be an integer >= 1"
    ):
        require_int("n_snapshots", "many", minimum=1)
    with pytest.raises(ParameterError, match=r"'n_snapshots' = True"):
        require_int("n_snapshots", True, minimum=1)
    with pytest.raises(ParameterError, match=r"'sim' = 5 is not allowed: must be a path"):
        require_file("sim", 5, suffix=".json")
    with pytest.raises(ParameterError, match="must be an existing file"):
        require_file("sim", str(tmp_path / "nope.json"), suffix=".json")
    with pytest.raises(ParameterError, match="exactly the keys cen, dec"):
        require_files("sims", {"cen": "x.json"}, ["cen", "dec"])


def test_snapshot_steps_are_sorted_unique_and_in_range() -> None:
    assert snapshot_steps(50, 8) == [0, 7, 14, 21, 28, 35, 42, 49]
    assert snapshot_steps(3, 8) == [0, 1, 2]
    with pytest.raises(ValueError):
        snapshot_steps(0, 3)


def test_workflow_lint_is_clean_of_unaddressed_issues() -> None:
    proc = run_snakemake(REPO, "--lint")
    out = proc.stdout + proc.stderr
    # Addressed, not fixed: the environment is pinned by environment.lock for the
    # whole workflow, so no rule declares a conda/container environment.
    issues = [
        line
        for line in re.findall(r"^\s*\* (.*)$", out, re.M)
        if "conda" not in line.lower() and "container" not in line.lower()
    ]
    assert not issues, out


# ---------------------------------------------------------------- the full workflow


@pytest.fixture(scope="module")
def full_run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    root = copy_repo(tmp_path_factory.mktemp("full") / "repo")
    run_snakemake(root, "-j2", check=True)
    yield root


@pytest.mark.slow
def test_default_workflow_passes_the_reference_check(full_run: Path) -> None:
    verdict = json.loads((full_run / "results/check.json").read_text())
    assert verdict["passed"], (full_run / "results/check.md").read_text()
    assert (full_run / "results/check.md").read_text().count("| pass |") == 4
    for artifact in (
        "results/table1.csv",
        "results/table1.md",
        "results/claims.json",
        "figures/states.pdf",
        "figures/coalitions.pdf",
        "results/notebooks/table1.ipynb",
        "results/notebooks/fig_states.html",
    ):
        assert (full_run / artifact).stat().st_size > 0, artifact
    readme = (full_run / "README.md").read_text()
    block = readme.split("<!-- table1:start -->")[1].split("<!-- table1:end -->")[0]
    assert block.strip() == (full_run / "results/table1.md").read_text().strip()


@pytest.mark.slow
def test_results_record_no_timestamps(full_run: Path) -> None:
    stamp = re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d")
    for p in full_run.glob("results/**/*.json"):
        assert not stamp.search(p.read_text()), p
    for p in full_run.glob("results/notebooks/*.ipynb"):
        assert not stamp.search(p.read_text()), p


@pytest.mark.slow
def test_second_dry_run_has_nothing_to_do(full_run: Path) -> None:
    assert planned_jobs(run_snakemake(full_run, "-n")) == {}


@pytest.mark.slow
def test_touching_a_module_reruns_exactly_its_dependants(full_run: Path) -> None:
    # the code inputs go by layer (common.smk's code()): a study module reruns the study's
    # rules and no simulation
    (full_run / "src/coal/study/figures.py").touch()
    assert planned_jobs(run_snakemake(full_run, "-n")) == {
        rule: 1 for rule in (*STUDY_RULES, "all")
    }
    # a claim reruns the claims only
    (full_run / "src/coal/study/claims/costs.py").touch()
    assert planned_jobs(run_snakemake(full_run, "-n", "--", "claims")) == {"claims": 1}
    (full_run / "src/coal/mpc.py").touch()
    jobs = planned_jobs(run_snakemake(full_run, "-n"))
    assert jobs["sim"] == 6 and jobs["seeds"] == 4
    assert {"table1", "check", "claims", "readme", "fig_states", "fig_coalitions"} <= set(jobs)
    # a changed parameter reruns the runs that use it, and what depends on them
    run_snakemake(full_run, "--touch", "-j1", check=True)  # mark everything up to date again
    assert planned_jobs(run_snakemake(full_run, "-n")) == {}
    # another value is an experiment: its own tree, built from scratch (and no readme)
    jobs = planned_jobs(run_snakemake(full_run, "-n", "--config", "n_snapshots=4"))
    assert jobs["sim"] == 6 and jobs["seeds"] == 4 and "readme" not in jobs
    jobs = planned_jobs(run_snakemake(full_run, "-n", "--config", "horizon=12"))
    assert jobs["sim"] == 6 and jobs["seeds"] == 4


@pytest.mark.slow
@pytest.mark.parametrize("label", ["CEN", "DEC", "COO(a)", "COO(b)"])
def test_perturbed_result_fails_the_check_naming_the_entry(
    full_run: Path, tmp_path: Path, label: str
) -> None:
    table = json.loads((full_run / "results/table1.json").read_text())
    refs = load_references(full_run / "references.yaml")
    for row in table["rows"]:
        if row["label"] == label:
            away = 1.0 if row["reproduced"] >= refs[label].value else -1.0
            row["reproduced"] *= 1 + 0.02 * away  # a 2 % error, away from the paper
    (tmp_path / "table1.json").write_text(json.dumps(table))
    proc = subprocess.run(
        [
            PY,
            "-m",
            "coal.cli",
            "check",
            "--table",
            str(tmp_path / "table1.json"),
            "--references",
            str(full_run / "references.yaml"),
            "--md",
            str(tmp_path / "check.md"),
            "--json",
            str(tmp_path / "check.json"),
        ],
        capture_output=True,
        text=True,
        env=workflow_env(full_run),
        timeout=120,
    )
    assert proc.returncode == 1
    assert f"out of tolerance: {label}" in proc.stderr
    assert json.loads((tmp_path / "check.json").read_text())["failed"] == [label]
    assert "**FAIL**" in (tmp_path / "check.md").read_text()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("override", "named"),
    [
        ("horizon=-1", "horizon"),
        ("horizon=2.5", "horizon"),
        ("grid_size=1", "grid_size"),
        ("pairing=round_robin", "pairing"),
        ("setpoint=.nan", "setpoint"),
        ("horizn=12", "horizn"),
        ("pairing_seeds=[-1]", "pairing_seeds"),
        ("n_snapshots=0", "n_snapshots"),
    ],
)
def test_invalid_config_fails_before_any_job(full_run: Path, override: str, named: str) -> None:
    before = _digests(full_run)
    mtimes = {p: p.stat().st_mtime_ns for p in full_run.glob("results/sim/*.json")}
    proc = run_snakemake(full_run, "-j2", "--forcerun", "sim", "--config", override)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0
    assert "invalid configuration" in out and named in out, out[-3000:]
    # one line, no schema dump
    assert len([line for line in out.splitlines() if "invalid configuration" in line]) == 1
    assert "additionalProperties" not in out and "$schema" not in out, out
    assert "rule sim" not in out and "Building DAG" not in out
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes
    assert _digests(full_run) == before


# ---------------------------------------------------------------- determinism and faults


@pytest.fixture(scope="module")
def small_clean(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """A clean small run with one job at a time: the reference for the others."""
    root = copy_repo(tmp_path_factory.mktemp("j1") / "repo")
    run_snakemake(root, "-j1", *SMALL_RUN, "--", *SMALL_TARGETS, check=True)
    digests = _digests(root / SMALL_OUT)
    assert "results/table1.json" in digests and "figures/coalitions.png" in digests
    return digests


@pytest.mark.slow
def test_j1_and_j2_give_byte_identical_results(small_clean: dict[str, str], tmp_path: Path) -> None:
    root = copy_repo(tmp_path / "repo")
    run_snakemake(root, "-j2", *SMALL_RUN, "--", *SMALL_TARGETS, check=True)
    assert _digests(root / SMALL_OUT) == small_clean


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_interrupted_run_then_rerun_equals_a_clean_run(
    small_clean: dict[str, str], tmp_path: Path, sig: signal.Signals
) -> None:
    root = copy_repo(tmp_path / "repo")
    _interrupt(root, sig)
    if sig == signal.SIGKILL:
        # A hard kill leaves Snakemake's lock behind; the documented recovery.
        run_snakemake(root, "--unlock", check=True)
    run_snakemake(root, "-j2", *SMALL_RUN, "--", *SMALL_TARGETS, check=True)
    assert _digests(root / SMALL_OUT) == small_clean
    assert planned_jobs(run_snakemake(root, "-n", *SMALL_RUN, "--", *SMALL_TARGETS)) == {}


@pytest.mark.slow
def test_failing_notebook_keeps_its_executed_copy_and_no_artifact(
    small_clean: dict[str, str], tmp_path: Path
) -> None:
    root = copy_repo(tmp_path / "repo")
    nb_path = root / "notebooks/fig_coalitions.ipynb"
    nb = json.loads(nb_path.read_text())
    nb["cells"].append(
        {
            "cell_type": "code",
            "execution_count": None,
            "id": "deliberate-failure",
            "metadata": {},
            "outputs": [],
            "source": ["raise RuntimeError('deliberate failure after the figure was saved')"],
        }
    )
    nb_path.write_text(json.dumps(nb))
    proc = run_snakemake(root, "-j2", *SMALL_RUN, "--", "fig_coalitions")
    assert proc.returncode != 0
    executed = root / SMALL_OUT / "results/notebooks/fig_coalitions.ipynb"
    assert "deliberate failure after the figure was saved" in executed.read_text()
    for artifact in (
        "figures/coalitions.png",
        "figures/coalitions.pdf",
        "results/notebooks/fig_coalitions.html",
    ):
        assert not (root / SMALL_OUT / artifact).exists(), artifact
    assert not list((root / SMALL_OUT / "figures").glob(".*.tmp"))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["-p", "n_snapshots", "many"],
            "'n_snapshots' = 'many' is not allowed: must be an integer",
        ),
        (["-p", "n_snapshots", "2.5"], "'n_snapshots' = 2.5 is not allowed: must be an integer"),
        (["-p", "sim", "5"], "'sim' = 5 is not allowed: must be a path"),
    ],
)
def test_notebook_parameter_of_the_wrong_type_fails_clearly(
    full_run: Path, tmp_path: Path, args: list[str], message: str
) -> None:
    good = {
        "sim": "results/sim/coo_b.json",
        "n_snapshots": "4",
        "out_png": str(tmp_path / "c.png"),
        "out_pdf": str(tmp_path / "c.pdf"),
    }
    cmd = [
        PY,
        "-m",
        "papermill",
        "notebooks/fig_coalitions.ipynb",
        str(tmp_path / "out.ipynb"),
        "-k",
        "coal",
        "--no-progress-bar",
    ]
    for name, value in good.items():
        cmd += ["-p", name, value]
    cmd += args  # the later value wins
    proc = subprocess.run(
        cmd, cwd=full_run, env=workflow_env(full_run), capture_output=True, text=True, timeout=300
    )
    assert proc.returncode != 0
    assert "ParameterError" in proc.stderr and message in proc.stderr, proc.stderr[-3000:]
    assert not (tmp_path / "c.png").exists()


@pytest.mark.slow
@pytest.mark.parametrize("notebook", ["table1", "fig_coalitions"])
def test_notebook_run_all_without_parameters_uses_the_reference(
    full_run: Path, tmp_path: Path, notebook: str
) -> None:
    """JupyterLab's "Run All": no parameters, the kernel in notebooks/. The notebook reads
    the reference runs and rewrites the reference artifacts with the same bytes."""
    outputs = {
        "table1": ["results/table1.json", "results/table1.csv", "results/table1.md"],
        "fig_coalitions": ["figures/coalitions.png", "figures/coalitions.pdf"],
    }[notebook]
    before = {p: (full_run / p).read_bytes() for p in outputs}
    mtimes = {p: (full_run / p).stat().st_mtime_ns for p in outputs}
    executed = tmp_path / f"{notebook}.ipynb"
    proc = subprocess.run(
        [PY, "-m", "papermill", f"{notebook}.ipynb", str(executed), "-k", "coal"],
        cwd=full_run / "notebooks",
        env=workflow_env(full_run),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert {p: (full_run / p).stat().st_mtime_ns for p in outputs} != mtimes  # rewritten
    assert {p: (full_run / p).read_bytes() for p in outputs} == before
    assert "Configuration: the reference." in executed.read_text()


# ---------------------------------------------------------------- the entry point's verdict

#: A stand-in for Snakemake that ignores SIGINT and exits 0, as Snakemake 9 can: its dry
#: run reports PENDING jobs (0: "Nothing to be done").
_FAKE_SNAKEMAKE = """
import os, signal, sys, time
if "--dry-run" in sys.argv:
    n = int(os.environ["PENDING"])
    stats = f"Job stats:\\njob count\\n--- ---\\nsim {n}\\ntotal {n}"
    print("Nothing to be done." if n == 0 else stats)
    sys.exit(0)
signal.signal(signal.SIGINT, lambda *_: sys.exit(0))  # claims success on Ctrl-C
open(os.environ["STARTED"], "w").close()
time.sleep(float(os.environ["SECONDS"]))
"""


@pytest.mark.parametrize(
    ("pending", "interrupt", "status", "message"),
    [
        (0, False, 0, None),
        (3, False, 1, "Snakemake exited 0 but 3 jobs are still to run"),
        (0, True, 130, "interrupted (SIGINT); Snakemake exited 0: the run is NOT complete"),
    ],
)
def test_run_workflow_reports_an_interrupted_or_unfinished_run_as_a_failure(
    tmp_path: Path, pending: int, interrupt: bool, status: int, message: str | None
) -> None:
    fake = tmp_path / "snakemake.py"
    fake.write_text(_FAKE_SNAKEMAKE)
    started = tmp_path / "started"
    env = {
        **os.environ, "PENDING": str(pending), "STARTED": str(started),
        "SECONDS": "60" if interrupt else "0",
    }  # fmt: skip
    proc = spawn(
        [PY, str(REPO / "workflow/scripts/run_workflow.py"), PY, str(fake), "-j2"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    if interrupt:
        deadline = time.monotonic() + 60
        while not started.exists():
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the whole foreground group
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    assert (message is None and not err) or (message is not None and message in err), err


def test_make_reproduce_goes_through_the_verdict() -> None:
    dry = subprocess.run(
        ["make", "--no-print-directory", "-n", "-o", ".venv/.coal-ready", "reproduce"],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert "workflow/scripts/run_workflow.py" in dry.stdout and "snakemake -j" in dry.stdout
