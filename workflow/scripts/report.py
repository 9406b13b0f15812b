"""``make report``: run ``snakemake --report ...`` and sum up its per-file metadata warnings.

Usage: ``python workflow/scripts/report.py SNAKEMAKE [ARGS ...]``

Snakemake warns "Missing metadata for file X" once for every output of the
targets' DAG that it holds no run record of: on a fresh clone that is every file,
including intermediates that do not exist (the simulations, a sweep's chunks). The
page is still complete (it embeds the files themselves); only the run times are
missing. So the warnings for absent files are dropped (they are not on the page),
the others are counted in one line, and every other line of Snakemake's output is
passed through. The exit status is Snakemake's (130 when interrupted).
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
from pathlib import Path

MISSING = re.compile(r"^Missing metadata for file (.+?)\. Maybe metadata was deleted")


def main(argv: list[str]) -> int:
    """Run ``argv`` and filter its stderr; return its exit status."""
    proc = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    unrecorded = 0
    try:
        for line in proc.stderr:
            m = MISSING.match(line)
            if m is None:
                sys.stderr.write(line)
            elif Path(m.group(1)).exists():
                unrecorded += 1
        status = proc.wait()
    except KeyboardInterrupt:  # Ctrl-C reaches Snakemake too (same process group)
        proc.send_signal(signal.SIGINT)
        proc.wait()
        return 130
    if unrecorded:
        print(
            f"make report: {unrecorded} outputs were not built by a run that Snakemake "
            "recorded here (e.g. the committed results of a fresh clone): no run times for them",
            file=sys.stderr,
        )
    return status


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
