"""The project's workflow entry point (``make reproduce``): Snakemake, then a check of the targets.

Usage: ``python workflow/scripts/run_workflow.py SNAKEMAKE [ARGS ...]``

Snakemake 9 can exit 0 after SIGINT (Ctrl-C) with its targets unbuilt
(workflow/scripts/sigint_repro.py says how). A user who sees exit status 0 takes
the run as finished, so this wrapper decides instead. A run fails when

* this process received SIGINT, SIGTERM or SIGHUP while Snakemake ran (Ctrl-C reaches
  the whole foreground process group, this process included; SIGTERM and SIGHUP are
  passed on to Snakemake), exit status 130 / 143 / 129; or
* Snakemake exits non-zero (its status); or
* Snakemake exits 0 but a dry run of the same command still has jobs to run
  (exit status 1, naming how many).

Otherwise it exits 0. The dry run costs a DAG build (a few seconds).
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
from types import FrameType

_FORWARDED = (signal.SIGTERM, signal.SIGHUP)


def _pending_jobs(argv: list[str]) -> int | None:
    """Jobs a dry run of ``argv`` would still run (0: nothing to do; None: it failed)."""
    proc = subprocess.run([*argv, "--dry-run"], capture_output=True, text=True)
    out = proc.stdout + proc.stderr
    if proc.returncode != 0:
        return None
    if "Nothing to be done" in out:
        return 0
    m = re.search(r"^total\s+(\d+)\s*$", out, re.M)
    return int(m.group(1)) if m else None


def main(argv: list[str]) -> int:
    """Run ``argv`` (a Snakemake command line) and return the run's exit status."""
    received: list[int] = []
    proc = subprocess.Popen(argv)

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        received.append(signum)
        if signum in _FORWARDED and proc.poll() is None:
            proc.send_signal(signum)  # Ctrl-C's SIGINT reached Snakemake by itself

    for sig in (signal.SIGINT, *_FORWARDED):
        signal.signal(sig, on_signal)
    status = proc.wait()
    if received:
        name = signal.Signals(received[0]).name
        print(
            f"run_workflow: interrupted ({name}); Snakemake exited {status}: the run is "
            "NOT complete. Rerun the same command to finish it (incomplete jobs rerun).",
            file=sys.stderr,
        )
        return 128 + received[0]
    if status != 0:
        return status
    pending = _pending_jobs(argv)
    if pending:
        print(
            f"run_workflow: Snakemake exited 0 but {pending} jobs are still to run: the run is "
            "NOT complete. Rerun the same command.",
            file=sys.stderr,
        )
        return 1
    if pending is None:
        print(
            "run_workflow: the dry run after the run failed; the run is NOT verified",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
