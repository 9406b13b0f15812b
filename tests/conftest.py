"""Shared fixtures: small, fast configurations and cached closed-loop runs.

Child processes (Snakemake, make, papermill) are started with :func:`spawn` or
:func:`run_child`: each in its own process group, with SIGINT, SIGTERM and SIGHUP at
their default dispositions (a test run started in the background by a
non-interactive shell inherits SIGINT *ignored*, and so would every child: an
interrupt test would then interrupt nothing, and Snakemake would finish and exit 0;
see workflow/scripts/sigint_repro.py), and every group still alive is ended when the
session ends, whether it ends normally, by an exception or by SIGTERM/SIGHUP.

Hypothesis profiles (select with ``HYPOTHESIS_PROFILE``):

* ``default``: no deadline (the first solve of a player compiles its QP, so
  timings vary widely on a busy machine), random examples;
* ``ci``: no deadline, derandomized, so a CI failure replays on any machine.
"""

from __future__ import annotations

import atexit
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from coal import Config, SimulationResult, load_config, simulate
from coal.network import FlowNetwork, grid_network

# The SLURM tests (tests/slurm/) need a SLURM controller, which tests/slurm/cluster.sh
# brings up, and take minutes: only `make test-slurm` (COAL_SLURM_TESTS=1) collects them.
# (A second conftest.py in tests/slurm/ would shadow this one's `from conftest import`.)
if os.environ.get("COAL_SLURM_TESTS") != "1":
    collect_ignore = ["slurm"]

settings.register_profile(
    "default",
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "ci",
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

#: A 3x3 grid, short horizon and few steps: every scheme runs in about a second.
#: The pump is unbounded; q = 30 makes the cooperation costs matter, so coalitions
#: form, are refused and dissolve within 12 steps, and indices (a) and (b) differ.
#: What a test's copy of the repository leaves out: git, every venv (the copy runs this
#: checkout's .venv), Snakemake's state, the outputs and the caches.
REPO_COPY_IGNORE = shutil.ignore_patterns(
    ".git",
    ".venv*",
    ".snakemake",
    "results",
    "figures",
    "__pycache__",
    ".*_cache",
    ".hypothesis",
    "*.egg-info",
)

SMALL = {
    "grid_size": 3,
    "state_weight": 30.0,
    "horizon": 5,
    "steps": 12,
    "coalition_lifetime": 4,
    "bargaining_period": 1,
    "source_max": None,
    "pairing": "random",
    "seed": 3,
}


def small_config(**changes: object) -> Config:
    """The :data:`SMALL` configuration with ``changes`` applied (validated)."""
    return load_config(overrides={**SMALL, **changes})


@pytest.fixture(scope="session")
def small() -> Config:
    """A 3x3, horizon-5, 12-step configuration."""
    return small_config()


@pytest.fixture(scope="session")
def paper_config() -> Config:
    """The packaged defaults: the paper's 4x4 grid over 50 steps."""
    return load_config()


@cache
def _cached_run(config: Config, scheme: str, cost: str | None) -> SimulationResult:
    return simulate(config, scheme, cost)


@pytest.fixture(scope="session")
def run() -> Callable[[Config, str, str | None], SimulationResult]:
    """``run(config, scheme, cost)``: a closed-loop run, cached for the whole session.

    Results are shared between tests, so tests must not modify their arrays.
    """
    return _cached_run


@pytest.fixture(scope="session")
def grid3() -> FlowNetwork:
    """The 3x3 grid with Ts = 1 and no bounds."""
    return grid_network(3)


@pytest.fixture
def rng() -> np.random.Generator:
    """A fixed-seed generator for test data."""
    return np.random.default_rng(20150701)


# ---------------------------------------------------------------- child processes

#: Process groups started by :func:`spawn` and not yet ended, by their leaders' pids.
_GROUPS: dict[int, subprocess.Popen[Any]] = {}
_CHILD_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_handlers_installed = False


def _child_setup() -> None:  # runs in the child, before exec
    for sig in _CHILD_SIGNALS:
        signal.signal(sig, signal.SIG_DFL)


def group_alive(pgid: int) -> bool:
    """Whether any process of group ``pgid`` still exists (zombies of ours reaped first)."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - a process of another user reused the id
        return True
    return True


def _wait_empty(pgid: int, seconds: float) -> bool:
    """Wait until group ``pgid`` is empty, reaping its leader if it is our child."""
    deadline = time.monotonic() + seconds
    while True:
        try:
            os.waitpid(pgid, os.WNOHANG)
        except ChildProcessError:
            pass
        if not group_alive(pgid):
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)


def end_group(pgid: int, grace: float = 5.0) -> None:
    """End process group ``pgid``: SIGTERM, then SIGKILL if it outlives ``grace`` seconds."""
    for sig, wait in ((signal.SIGTERM, grace), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(pgid, sig)
        except ProcessLookupError:
            break
        if _wait_empty(pgid, wait):
            break
    _GROUPS.pop(pgid, None)


def _end_all() -> None:
    # Only groups whose leader we have not reaped: an unreaped leader (running or a
    # zombie) holds its pid, so the group id cannot have been reused by another
    # session's processes; a reaped one's id may have been, and is left alone.
    for pgid, proc in sorted(_GROUPS.items()):
        if proc.returncode is None:
            end_group(pgid)
    _GROUPS.clear()


def _on_fatal_signal(signum: int, _frame: FrameType | None) -> None:
    """End every child group, then die of the same signal, as without this handler."""
    _end_all()
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)


def _install_handlers() -> None:
    global _handlers_installed
    if _handlers_installed:
        return
    _handlers_installed = True
    atexit.register(_end_all)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(sig) in (signal.SIG_DFL, None):
            signal.signal(sig, _on_fatal_signal)


def spawn(argv: Sequence[str], **kwargs: Any) -> subprocess.Popen[Any]:
    """Start ``argv`` in its own process group, ended at the latest when the session ends.

    ``kwargs`` go to :class:`subprocess.Popen`. The child's SIGINT, SIGTERM and SIGHUP
    are at their defaults, so ``os.killpg(proc.pid, signal.SIGINT)`` is a Ctrl-C.
    """
    _install_handlers()
    proc = subprocess.Popen(list(argv), start_new_session=True, preexec_fn=_child_setup, **kwargs)
    _GROUPS[proc.pid] = proc
    return proc


def run_child(
    argv: Sequence[str], *, timeout: float | None = None, **kwargs: Any
) -> subprocess.CompletedProcess[Any]:
    """:func:`subprocess.run` through :func:`spawn`: the whole group is ended when it returns.

    ``input`` is written to its stdin (give ``stdin=subprocess.PIPE``). On a timeout (or
    any exception) the group is ended first, then the exception is
    raised; after a normal exit, whatever the child left running in its group is ended.
    """
    data = kwargs.pop("input", None)
    proc = spawn(argv, **kwargs)
    try:
        out, err = proc.communicate(data, timeout=timeout)
    except BaseException:
        end_group(proc.pid)
        proc.wait()
        raise
    end_group(proc.pid)
    return subprocess.CompletedProcess(list(argv), proc.returncode, out, err)


# ---------------------------------------------------------------- the workflow in a copy
# Shared by the workflow and sweep tests: every run happens in a copy of the repository,
# with PYTHONPATH at the copy's src, so the copy's code is what runs.

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable
JUPYTER = Path(sys.prefix) / "share" / "jupyter"
TIMEOUT = 1200

#: A short experiment: enough to exercise every rule, far from the paper's numbers,
#: so these runs target everything except the reference check and the claims. It is
#: not the reference, so it writes under SMALL_OUT (coal.study.experiment).
SMALL_RUN = ["--config", "steps=12", "pairing_seeds=[0, 1]", "experiment=small"]
SMALL_OUT = "experiments/small"


def copy_repo(dst: Path) -> Path:
    shutil.copytree(REPO, dst, ignore=REPO_COPY_IGNORE)
    return dst


def workflow_env(root: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("SNAKEMAKE")}
    env["PYTHONPATH"] = str(root / "src")
    env["JUPYTER_PATH"] = str(JUPYTER)
    return env


def run_snakemake(root: Path, *args: str, check: bool = False) -> subprocess.CompletedProcess[str]:
    proc = run_child(
        [PY, "-m", "snakemake", *args],
        cwd=root,
        env=workflow_env(root),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        timeout=TIMEOUT,
    )
    if check and proc.returncode != 0:
        pytest.fail(
            f"snakemake {' '.join(args)} failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
        )
    return proc


def planned_jobs(proc: subprocess.CompletedProcess[str]) -> dict[str, int]:
    """Rule -> job count from the 'Job stats' table of a dry run."""
    out = proc.stdout + proc.stderr
    if "Nothing to be done" in out:
        return {}
    m = re.search(r"Job stats:\n.*?\n-+\s+-+\n(.*?)\ntotal", out, re.S)
    assert m, f"no job stats in:\n{out[-3000:]}"
    return {rule: int(n) for rule, n in (line.split() for line in m.group(1).splitlines())}
