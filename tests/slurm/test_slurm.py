"""The workflow on a real SLURM cluster, through Snakemake's executor plugin (issue 11).

Run by ``make test-slurm``: ``tests/slurm/cluster.sh`` first makes sure that a
controller answers (it starts a single-node SLURM on localhost when none does).
Plain ``make test`` does not collect this file (see ``tests/conftest.py``).

Every run happens in a temporary copy of the repository, with ``PYTHONPATH`` on
the copy's ``src``, as in ``tests/workflow/test_workflow.py``. A run with
``--profile profiles/slurm`` must give the same bytes as ``snakemake -j2`` in a
copy laid out the same way, for every output: JSON, CSV, Markdown, figures,
executed and rendered notebooks and the README the workflow rewrites. Only logs
and benchmark timings are exempt.

The faults are real SLURM faults: ``scancel`` of a running job, SIGKILL of
Snakemake itself with its jobs still on the cluster, and a job that overruns
its ``runtime``.

Measurements (SLURM job count, per-job run times, wall times) go to the JSON
file named by ``COAL_SLURM_REPORT`` (``make test-slurm`` prints it).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import pytest

from conftest import REPO_COPY_IGNORE, run_child, spawn

REPO = Path(__file__).resolve().parents[2]
PY = sys.executable
JUPYTER = Path(sys.prefix) / "share" / "jupyter"
TIMEOUT = 900

#: How the tests reach the local cluster, on top of the profile. The cluster
#: has no accounting database, so `sacct` has nothing to say: job states come
#: from `squeue` (cluster.sh sets MinJobAge to an hour, so finished jobs stay
#: listed). The first status check comes after 2 s instead of the plugin's
#: 40 s, which would otherwise dominate jobs that run for half a minute.
SLURM = [
    "--profile",
    "profiles/slurm",
    "--slurm-status-command",
    "squeue",
    "--slurm-init-seconds-before-status-checks",
    "2",
    "--seconds-between-status-checks",
    "2",
]

_ROBUSTNESS = bool(
    re.search(r'^include: "workflow/rules/robustness.smk"', (REPO / "Snakefile").read_text(), re.M)
)
#: The faults' workflow: Table I's runs and table (rule `table1`), over 12 steps
#: (an experiment: its outputs go to experiments/<hash>/). It keeps the grouping
#: of the full pipeline (two groups of runs, then one more job) at a fraction of
#: its time.
FAULTS = ["table1", "--config", "steps=12"]

#: name -> snakemake targets and config. Once the Snakefile includes the sweep
#: (issue 10), the byte comparison runs Table I and the smoke sweep together:
#: the sweep's analysis needs Table I's claims anyway. Chunks of 2 points make
#: the smoke preset's 8 points 4 chunks, grouped into one SLURM job as a big
#: preset's are.
PIPELINES = {
    "table1": [],
    "faults": FAULTS,
    "table1+robustness_smoke": [
        "all",
        "robustness",
        "--config",
        "sweep=smoke",
        "sweep_chunk_size=2",
    ],
}
COMPARED = ["table1+robustness_smoke"] if _ROBUSTNESS else ["table1"]


REPORT: dict[str, object] = {}
_REFERENCE: dict[str, dict[str, str]] = {}

T = TypeVar("T")


@dataclass(frozen=True)
class Overrun:
    """The background run whose job overruns its time limit."""

    root: Path
    log: Path
    proc: subprocess.Popen[bytes]
    start: float


# ---------------------------------------------------------------- helpers


def _copy_repo(dst: Path) -> Path:
    shutil.copytree(REPO, dst, ignore=REPO_COPY_IGNORE)
    return dst


def _env(root: Path) -> dict[str, str]:
    env = {
        k: v for k, v in os.environ.items() if not k.startswith(("SNAKEMAKE", "SLURM_", "SBATCH_"))
    }
    env["PYTHONPATH"] = str(root / "src")
    env["JUPYTER_PATH"] = str(JUPYTER)
    return env


def _snakemake(
    root: Path, *args: str, check: bool = False
) -> tuple[subprocess.CompletedProcess[str], float]:
    """Run snakemake in ``root``: the process (stderr folded into stdout) and its wall time."""
    start = time.monotonic()
    # run_child: its own process group, ended when it returns, on a timeout, or when this
    # session ends (SIGTERM included), so no Snakemake outlives the test polling the cluster
    proc = run_child(
        [PY, "-m", "snakemake", *args],
        cwd=root,
        env=_env(root),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=TIMEOUT,
    )
    wall = time.monotonic() - start
    if check and proc.returncode != 0:
        pytest.fail(f"snakemake {' '.join(args)} failed in {root}:\n{proc.stdout[-6000:]}")
    return proc, wall


def _popen(root: Path, log: Path, *args: str) -> subprocess.Popen[bytes]:
    with log.open("wb") as out:
        return spawn(  # its own process group, ended at the latest with the session
            [PY, "-m", "snakemake", *args],
            cwd=root,
            env=_env(root),
            stdout=out,
            stderr=subprocess.STDOUT,
        )


def _wait_for(
    what: str,
    probe: Callable[[], T | None],
    proc: subprocess.Popen[bytes] | None = None,
    seconds: float = 600,
) -> T:
    deadline = time.monotonic() + seconds
    while True:
        value = probe()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"snakemake ended (exit {proc.returncode}) before {what}")
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {seconds:.0f} s waiting for {what}")
        time.sleep(0.5)


def _is_timing_or_log(path: Path) -> bool:
    """Logs, Snakemake benchmarks and the sweep's wall times: they differ run to run."""
    return (
        bool({"logs", "benchmarks"} & set(path.parts))
        or path.suffix == ".log"
        or path.name.endswith(("benchmark.tsv", "timings.csv"))
    )


def _outputs(root: Path) -> list[Path]:
    """Every file the workflow writes, except logs and timings."""
    dirs = ("results", "figures", "experiments")
    files = [p for d in dirs for p in (root / d).rglob("*") if p.is_file()]
    files.append(root / "README.md")  # rule `readme` injects Table I into it
    return sorted(p for p in files if not _is_timing_or_log(p.relative_to(root)))


def _digests(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in _outputs(root)
    }


def _differences(expected: dict[str, str], got: dict[str, str]) -> list[str]:
    return sorted(
        [f"missing: {k}" for k in expected.keys() - got.keys()]
        + [f"extra: {k}" for k in got.keys() - expected.keys()]
        + [f"differs: {k}" for k in expected.keys() & got.keys() if expected[k] != got[k]]
    )


def _planned_jobs(out: str) -> dict[str, int]:
    """Rule -> job count from the 'Job stats' table Snakemake prints."""
    if "Nothing to be done" in out:
        return {}
    m = re.search(r"Job stats:\n.*?\n-+\s+-+\n(.*?)\ntotal", out, re.S)
    assert m, f"no job stats in:\n{out[-3000:]}"
    return {rule: int(n) for rule, n in (line.split() for line in m.group(1).splitlines())}


def _listed_outputs(out: str) -> set[str]:
    """Output files of the jobs a Snakemake log lists (``output: a, b``)."""
    return {
        f.strip() for line in re.findall(r"^\s*output: (.+)$", out, re.M) for f in line.split(",")
    }


def _listed_jobs(out: str) -> set[str]:
    """The ``output:`` lines of a Snakemake log: one per job (repeats collapse)."""
    return {line.strip() for line in re.findall(r"^\s*output: (.+)$", out, re.M)}


def _run_id(log: Path) -> str | None:
    m = re.search(r"SLURM run ID: (\S+)", log.read_text(errors="replace"))
    return m.group(1) if m else None


def _submitted(out: str) -> dict[str, str]:
    """SLURM job id -> its log file, for every job this Snakemake run submitted."""
    return dict(
        re.findall(r"has been submitted with SLURM jobid (\d+) \(log: (.+?)\)\.$", out, re.M)
    )


def _states(run_id: str) -> dict[str, str]:
    """SLURM job id -> state, for the jobs of one Snakemake run (its run ID is the job name)."""
    out = subprocess.run(
        ["squeue", "--states=all", "--noheader", "--format=%i|%T", "--name", run_id],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout
    return dict(line.split("|") for line in out.split())


def _job(jobid: str) -> dict[str, str]:
    """``scontrol show job`` as a dict (finished jobs stay listed for MinJobAge)."""
    out = subprocess.run(
        ["scontrol", "show", "job", "-o", jobid], capture_output=True, text=True, check=True
    ).stdout
    return dict(f.split("=", 1) for f in out.split() if "=" in f)


def _seconds(hms: str) -> int:
    days, _, rest = hms.rpartition("-")
    h, m, s = (int(x) for x in rest.split(":"))
    return int(days or 0) * 86400 + h * 3600 + m * 60 + s


def _record(key: str, value: object) -> None:
    REPORT[key] = value
    path = os.environ.get("COAL_SLURM_REPORT")
    if path:
        Path(path).write_text(json.dumps(REPORT, indent=2, sort_keys=True) + "\n")


def _reference(pipeline: str, base: Path) -> dict[str, str]:
    """Digests of a local ``snakemake -j2`` run of ``pipeline`` (computed once per session)."""
    if pipeline not in _REFERENCE:
        shutil.rmtree(base / pipeline, ignore_errors=True)  # a failed earlier attempt
        root = _copy_repo(base / pipeline / "repo")
        proc, wall = _snakemake(root, "-j2", *PIPELINES[pipeline], check=True)
        _REFERENCE[pipeline] = _digests(root)
        _record(
            f"{pipeline}.local_j2", {"wall_s": round(wall, 1), "jobs": _planned_jobs(proc.stdout)}
        )
    return _REFERENCE[pipeline]


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], dict[str, str]]:
    base = tmp_path_factory.mktemp("reference")
    return lambda pipeline: _reference(pipeline, base)


@pytest.fixture(scope="module", autouse=True)
def cluster() -> Iterator[None]:
    ping = subprocess.run(["scontrol", "ping"], capture_output=True, text=True)
    if " is UP" not in ping.stdout:
        pytest.fail(f"no SLURM controller answers (run tests/slurm/cluster.sh up):\n{ping.stdout}")
    info = subprocess.run(
        ["sinfo", "-h", "-N", "-o", "%N %c %m %T"], capture_output=True, text=True
    ).stdout.split()
    _record("cluster", {"node": info[0], "cpus": int(info[1]), "mem_mb": int(info[2])})
    yield


# ---------------------------------------------------------------- the pipelines


@pytest.mark.parametrize("pipeline", COMPARED)
def test_slurm_run_is_byte_identical_to_a_local_run(
    pipeline: str, reference: Callable[[str], dict[str, str]], tmp_path: Path
) -> None:
    expected = reference(pipeline)
    root = _copy_repo(tmp_path / "slurm" / "repo")
    proc, wall = _snakemake(root, *PIPELINES[pipeline], *SLURM, check=True)
    submitted = _submitted(proc.stdout)
    jobs = _planned_jobs(proc.stdout)
    n_jobs = sum(n for rule, n in jobs.items() if rule != "all")
    assert submitted, f"nothing was submitted to SLURM:\n{proc.stdout[-3000:]}"
    info = {jobid: _job(jobid) for jobid in submitted}
    assert {i["JobState"] for i in info.values()} == {"COMPLETED"}, info
    # Grouping: far fewer SLURM jobs than Snakemake jobs.
    assert 3 * len(submitted) <= n_jobs, (len(submitted), jobs)
    runtimes = sorted(_seconds(i["RunTime"]) for i in info.values())
    _record(
        f"{pipeline}.slurm",
        {
            "wall_s": round(wall, 1),
            "snakemake_jobs": n_jobs,
            "slurm_jobs": len(submitted),
            "slurm_job_runtime_s": runtimes,
            "median_slurm_job_runtime_s": statistics.median(runtimes),
        },
    )
    differences = _differences(expected, _digests(root))
    _record(f"{pipeline}.differences", differences)
    assert not differences, differences


# ---------------------------------------------------------------- faults


def test_scancel_of_a_running_job_is_reported_and_a_rerun_completes_identically(
    reference: Callable[[str], dict[str, str]], tmp_path: Path
) -> None:
    expected = reference("faults")
    root = _copy_repo(tmp_path / "scancel" / "repo")
    log = tmp_path / "scancel.log"
    # No automatic retry, so that the cancelled job surfaces as a failure
    # (the profile's `retries: 1` would resubmit it within the same run).
    proc = _popen(root, log, *FAULTS, *SLURM, "--retries", "0")
    run_id = _wait_for("the SLURM run ID", lambda: _run_id(log), proc)
    victim = _wait_for(
        "a running SLURM job",
        lambda: next((j for j, s in _states(run_id).items() if s == "RUNNING"), None),
        proc,
    )
    time.sleep(5)  # well into its first member job
    subprocess.run(["scancel", victim], check=True)
    proc.wait(timeout=TIMEOUT)
    out = log.read_text()
    assert proc.returncode != 0, "a run with a cancelled job claims success"
    assert _states(run_id)[victim] == "CANCELLED"
    # The victim is a group job. Snakemake 9 reports a failed group as "Error in
    # group NAME" with the job's SLURM log (it drops the plugin's message naming
    # the SLURM state); that log carries slurmstepd's CANCELLED line.
    slurm_log = _submitted(out)[victim]
    reported = rf"Error in group \w+\n(?:.*\n)*?\s+log: {re.escape(slurm_log)}"
    assert re.search(reported, out), out[-4000:]
    assert f"*** JOB {victim} ON" in Path(slurm_log).read_text()
    assert "CANCELLED" in Path(slurm_log).read_text()
    rerun, _ = _snakemake(root, *FAULTS, *SLURM, check=True)
    differences = _differences(expected, _digests(root))
    _record(
        "fault.scancel",
        {
            "cancelled_slurm_job": victim,
            "first_run_slurm_jobs": len(_submitted(out)),
            "rerun_slurm_jobs": len(_submitted(rerun.stdout)),
            "rerun_jobs": _planned_jobs(rerun.stdout),
            "differences": differences,
        },
    )
    assert _submitted(rerun.stdout), "the rerun submitted nothing"
    assert not differences, differences
    dry, _ = _snakemake(root, "-n", *FAULTS, *SLURM)
    assert _planned_jobs(dry.stdout) == {}


def test_sigkilled_snakemake_resumes_without_resubmitting_finished_jobs(
    reference: Callable[[str], dict[str, str]], tmp_path: Path
) -> None:
    expected = reference("faults")
    root = _copy_repo(tmp_path / "sigkill" / "repo")
    log = tmp_path / "sigkill.log"
    # Successful jobs keep their SLURM logs here: they say which jobs finished.
    proc = _popen(root, log, *FAULTS, *SLURM, "--slurm-keep-successful-logs")
    run_id = _wait_for("the SLURM run ID", lambda: _run_id(log), proc)

    def one_done_one_running() -> dict[str, str] | None:
        states = _states(run_id)
        values = set(states.values())
        return states if "COMPLETED" in values and "RUNNING" in values else None

    states = _wait_for("one finished and one running SLURM job", one_done_one_running, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    logs = _submitted(log.read_text())
    done = [j for j, s in states.items() if s == "COMPLETED"]
    # One `output:` line per Snakemake job (the job step's own Snakemake repeats it).
    finished_jobs = set().union(*(_listed_jobs(Path(logs[j]).read_text()) for j in done))
    finished = {f.strip() for line in finished_jobs for f in line.split(",")}
    assert finished, "the finished SLURM jobs list no outputs"
    # Its jobs outlive Snakemake; the documented recovery cancels them by run ID.
    orphans = [j for j, s in _states(run_id).items() if s in {"RUNNING", "PENDING"}]
    subprocess.run(["scancel", "--name", run_id], check=True)
    _wait_for(
        "the orphaned jobs to end",
        lambda: not {"RUNNING", "PENDING", "COMPLETING"} & set(_states(run_id).values()),
        seconds=120,
    )
    locked, _ = _snakemake(root, *FAULTS, *SLURM)
    assert locked.returncode != 0 and "locked" in locked.stdout.lower(), locked.stdout[-2000:]
    _snakemake(root, "--unlock", check=True)
    rerun, _ = _snakemake(root, *FAULTS, *SLURM, check=True)
    rebuilt = _listed_outputs(rerun.stdout)
    total = sum(n for rule, n in _planned_jobs(log.read_text()).items() if rule != "all")
    rerun_jobs = sum(n for rule, n in _planned_jobs(rerun.stdout).items() if rule != "all")
    differences = _differences(expected, _digests(root))
    _record(
        "fault.sigkill",
        {
            "snakemake_jobs": total,
            "slurm_jobs_completed_at_kill": len(done),
            "slurm_jobs_cancelled_after_kill": len(orphans),
            "jobs_finished_at_kill": len(finished_jobs),
            "jobs_not_resubmitted": total - rerun_jobs,
            "jobs_rerun": rerun_jobs,
            "rerun_slurm_jobs": len(_submitted(rerun.stdout)),
            "differences": differences,
        },
    )
    assert rebuilt, "the rerun rebuilt nothing"
    assert not rebuilt & finished, sorted(rebuilt & finished)
    assert total - rerun_jobs >= len(finished_jobs), (total, rerun_jobs, sorted(finished_jobs))
    assert not differences, differences


SLEEPER = """\
rule overrun:
    output: "slept.txt"
    resources: runtime=1
    shell: "sleep 600 && touch {output}"
"""


@pytest.fixture(scope="module", autouse=True)
def overrun(cluster: None, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Overrun]:
    """A test-only Snakefile whose one job asks for 1 minute and sleeps for 10.

    Started first, so that SLURM's time limit runs out while the local
    reference run (which does not use the cluster) is busy.
    """
    root = tmp_path_factory.mktemp("overrun")
    (root / "Snakefile").write_text(SLEEPER)
    shutil.copytree(REPO / "profiles" / "slurm", root / "profiles" / "slurm")
    log = root.parent / "overrun.log"
    start = time.monotonic()
    proc = _popen(root, log, *SLURM, "--retries", "0")
    yield Overrun(root, log, proc, start)
    if proc.poll() is None:
        proc.kill()


def test_job_exceeding_its_runtime_is_reported_as_a_timeout(overrun: Overrun) -> None:
    overrun.proc.wait(timeout=TIMEOUT)
    wall = time.monotonic() - overrun.start
    out = overrun.log.read_text()
    (jobid,) = _submitted(out)
    _record("fault.timeout", {"slurm_job": jobid, "wall_s": round(wall, 1)})
    assert overrun.proc.returncode != 0, "a job killed for its time limit counts as a success"
    assert _job(jobid)["JobState"] == "TIMEOUT"
    assert f"SLURM-job '{jobid}' failed, SLURM status is: 'TIMEOUT'" in out, out[-3000:]
    assert not (overrun.root / "slept.txt").exists()
