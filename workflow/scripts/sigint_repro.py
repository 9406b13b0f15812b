"""Reproduce Snakemake 9 exiting 0 after SIGINT, and show that the targets are then missing.

Usage: ``python workflow/scripts/sigint_repro.py [--trials N] [--load N] [--snakemake EXE]``

Each trial runs a tiny workflow in a temporary directory (shell jobs that sleep, so
the interrupt lands while jobs run, as Ctrl-C would), with this project's profile
settings (``keep-going``, ``rerun-incomplete``), sends SIGINT to its whole process
group (what Ctrl-C does) after a random delay, and records Snakemake's exit status
and whether every target exists. With ``--load N``, N busy processes (niced)
compete for the CPU meanwhile, as in a loaded test-suite run. It prints one line per
trial and a tally; a trial with exit status 0 is the bug (the run was interrupted
before it could finish: with the sleeps below it needs about 4.5 s of jobs).

What it shows (Snakemake 9.27, this machine, 2 cores, 2026-12-16):

* started with SIGINT at its default disposition (as from an interactive shell),
  every interrupted trial failed: 10 of 10, with and without ``--load 2``
  (exit status 1, or -2 when the signal came before Snakemake installed its
  handler), and no trial claimed success;
* started with SIGINT *ignored* (``--inherit-sigint`` from a process started in the
  background by a non-interactive shell, which POSIX shells do for ``cmd &``):
  3 of 3 trials exited 0 with every target built. An ignored disposition survives
  ``exec`` and Python keeps it (it installs KeyboardInterrupt only where SIGINT is
  at its default), so Snakemake and all its jobs ignore the Ctrl-C and the run
  simply goes on.

So the exit 0 seen in full-suite runs came from the suite being started in the
background (a 30-minute run), never from a single test started in the foreground:
the inherited disposition, not the load. Not a Snakemake bug (no upstream issue
found; IDSIA/sacred#446 is the same POSIX behaviour in another tool). The test
harness now starts children with SIGINT at its default (tests/conftest.py
``spawn``), and the project's entry points decide themselves
(workflow/scripts/run_workflow.py): a run that saw a signal, or after which a dry
run still has work to do, is a failure whatever Snakemake returns.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SNAKEFILE = """
rule all:
    input: expand("done/{i}.txt", i=range(6))

rule step:
    output: "done/{i}.txt"
    shell: "sleep 1.5 && echo {wildcards.i} > {output}"
"""
PROFILE = "keep-going: true\nrerun-incomplete: true\nprintshellcmds: true\n"


def _burn() -> None:  # pragma: no cover - a load generator
    os.nice(19)
    while True:
        pass


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def trial(snakemake: str, delay: float, inherit: bool = False) -> tuple[int, bool]:
    """Run the workflow once, SIGINT its group after ``delay`` s; (exit status, finished).

    Snakemake starts with SIGINT at its default disposition (as under an interactive
    shell), or, with ``inherit``, with this process's (ignored when it was started in
    the background by a non-interactive shell).
    """
    with tempfile.TemporaryDirectory(prefix="sigint-") as tmp:
        root = Path(tmp)
        (root / "Snakefile").write_text(SNAKEFILE)
        (root / "profiles/default").mkdir(parents=True)
        (root / "profiles/default/config.yaml").write_text(PROFILE)
        proc = subprocess.Popen(
            [snakemake, "-j2"], cwd=root, start_new_session=True,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            preexec_fn=None if inherit else _default_sigint,
        )  # fmt: skip
        time.sleep(delay)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
        status = proc.wait(timeout=120)
        finished = all((root / f"done/{i}.txt").is_file() for i in range(6))
        return status, finished


def main(argv: list[str] | None = None) -> int:
    """Run the trials and print the tally; exit status 1 if the bug showed."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--trials", type=int, default=10)
    p.add_argument("--load", type=int, default=0, help="busy processes meanwhile")
    p.add_argument("--snakemake", default=str(Path(sys.executable).with_name("snakemake")))
    print(f"this process's SIGINT disposition: {signal.getsignal(signal.SIGINT)}", flush=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--inherit-sigint",
        action="store_true",
        help="start Snakemake with this process's SIGINT disposition, not the default",
    )
    args = p.parse_args(argv)
    rng = random.Random(args.seed)
    burners = []
    for _ in range(args.load):
        pid = os.fork()
        if pid == 0:  # pragma: no cover
            _burn()
        burners.append(pid)
    tally: dict[str, int] = {}
    try:
        for k in range(args.trials):
            delay = rng.uniform(1.0, 4.0)
            status, finished = trial(args.snakemake, delay, args.inherit_sigint)
            kind = f"exit {status}, " + ("all targets built" if finished else "targets missing")
            if status == 0:
                kind += " (the bug: success claimed after Ctrl-C)"
            tally[kind] = tally.get(kind, 0) + 1
            print(f"trial {k}: SIGINT after {delay:.2f} s -> {kind}", flush=True)
    finally:
        for pid in burners:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
    for kind, n in sorted(tally.items()):
        print(f"{n:3d} x {kind}")
    return 1 if any(kind.startswith("exit 0,") for kind in tally) else 0


if __name__ == "__main__":
    raise SystemExit(main())
