"""Where the active-set path stops paying: CPU per player size, active set against Clarabel.

Runs the paper's six schemes twice per route, interleaved, once with every eligible
player on the hot-started active set (DAQP) and once with every player on Clarabel +
polish (both on QP data built directly), and sums the CPU spent per player size
(flows x Np): building the player (QP data, condensation, solver setup) and all its
solves. ``coal.mpc.ACTIVE_SET_MAX_FLOWS`` holds the crossovers this measured for
Np = 8, 14 and 20 (``python benchmarks/threshold.py 8``, ``14``, ``20``).

Usage: ``python benchmarks/threshold.py [HORIZON]``; prints one line per size.
"""

from __future__ import annotations

import sys
import time
from collections import defaultdict
from typing import Any

import coal
import coal.mpc as mpc
from coal.config import load_config
from coal.scheme import SCHEMES


def measure(horizon: int | None, repeats: int = 2) -> dict[int, dict[str, float]]:
    """CPU per flow-variable count, ``{'as': s, 'ip': s, 'solves': n}``, medians of repeats."""
    totals: dict[str, dict[int, float]] = {"as": defaultdict(float), "ip": defaultdict(float)}
    solves: dict[int, int] = defaultdict(int)
    route = ["as"]
    init, solve = mpc.PlayerMPC.__init__, mpc.PlayerMPC.solve
    threshold = mpc.active_set_max_flows

    def timed_init(self: mpc.PlayerMPC, *a: Any, **k: Any) -> None:
        t0 = time.process_time()
        init(self, *a, **k)
        self._nu = len(self.flows) * self.horizon  # type: ignore[attr-defined]
        totals[route[0]][self._nu] += time.process_time() - t0  # type: ignore[attr-defined]

    def timed_solve(self: mpc.PlayerMPC, x0: Any) -> Any:
        t0 = time.process_time()
        out = solve(self, x0)
        totals[route[0]][self._nu] += time.process_time() - t0  # type: ignore[attr-defined]
        if route[0] == "as":
            solves[self._nu] += 1  # type: ignore[attr-defined]
        return out

    config = load_config(overrides={"horizon": horizon} if horizon else None)
    mpc.PlayerMPC.__init__ = timed_init  # type: ignore[method-assign]
    mpc.PlayerMPC.solve = timed_solve  # type: ignore[method-assign]
    try:
        for _ in range(repeats):
            for name, limit in (("as", 10**9), ("ip", -1)):
                route[0] = name
                mpc.active_set_max_flows = lambda h, limit=limit: limit  # type: ignore[misc]
                for scheme in SCHEMES:
                    coal.simulate(config, scheme)
    finally:
        mpc.PlayerMPC.__init__ = init  # type: ignore[method-assign]
        mpc.PlayerMPC.solve = solve  # type: ignore[method-assign]
        mpc.active_set_max_flows = threshold
    return {
        nu: {
            "as": totals["as"][nu] / repeats,
            "ip": totals["ip"][nu] / repeats,
            "solves": solves[nu] / repeats,
        }
        for nu in sorted(solves)
    }


if __name__ == "__main__":
    h = int(sys.argv[1]) if len(sys.argv) > 1 else None
    for nu, row in measure(h).items():
        print(
            f"flow variables {nu:5d}  solves {row['solves']:6.0f}  active set {row['as']:.3f} s  "
            f"Clarabel {row['ip']:.3f} s  ratio {row['as'] / row['ip']:.2f}"
        )
