"""Run one closed-loop simulation in this process and print its cost as one JSON line.

Usage: ``python benchmarks/one_run.py SCHEME COST|- OVERRIDES_JSON``. It reports the
wall time of ``simulate`` (imports excluded), the process's peak resident memory
(``getrusage``, imports included) and, from a second run under ``tracemalloc``, the
peak of Python allocations during a simulation.
"""

from __future__ import annotations

import json
import resource
import sys
import time
import tracemalloc

import cvxpy  # noqa: F401  (coal imports it on first use; keep its import out of the timing)

from coal.config import load_config
from coal.simulate import simulate


def main() -> None:
    scheme, cost_arg, overrides = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
    cost = None if cost_arg == "-" else cost_arg
    config = load_config(overrides=overrides)
    t0 = time.perf_counter()
    r = simulate(config, scheme, cost)
    wall = time.perf_counter() - t0
    rss_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tracemalloc.start()
    simulate(config, scheme, cost)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(
        json.dumps(
            {
                "simulate_wall_s": wall,
                "peak_rss_mib": rss_kib / 1024,
                "tracemalloc_peak_mib": peak / 2**20,
                "accumulated_cost": r.accumulated_cost,
            }
        )
    )


if __name__ == "__main__":
    main()
