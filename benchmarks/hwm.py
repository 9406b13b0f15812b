"""Run a module as ``__main__`` and write its peak resident memory (VmHWM, KiB) at exit.

``python benchmarks/hwm.py OUT MODULE ARGS...``. The peak is read from
``/proc/self/status`` because ``getrusage``'s ``ru_maxrss`` keeps the high-water mark
of the process that forked it across ``exec`` (a benchmark that has grown would
report its own size for every child).
"""

from __future__ import annotations

import atexit
import runpy
import sys
from pathlib import Path


def _report(out: Path) -> None:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            out.write_text(line.split()[1] + "\n")


if __name__ == "__main__":
    target, module = Path(sys.argv[1]), sys.argv[2]
    sys.argv = [module, *sys.argv[3:]]
    atexit.register(_report, target)
    runpy.run_module(module, run_name="__main__", alter_sys=True)
