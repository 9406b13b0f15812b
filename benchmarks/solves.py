"""Per-solve cost of coal's player MPC against Clarabel called directly on the same QP.

For each player size the same states are solved four ways, interleaved so that
all four see the same machine load:

* ``coal``: ``PlayerMPC.solve`` (persistent Clarabel solver, ``update(b)``, polish);
* ``coal_nopolish``: the same without the polish;
* ``direct``: a fresh ``clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()``
  on the identical QP data (the floor a replication can hope for);
* ``cvxpy``: ``Problem.solve`` on the DPP problem (reference only, fewer repeats).

The states are taken from a CEN closed-loop run, so the active sets are the ones
the experiment meets.
"""

from __future__ import annotations

import time
from typing import Any

import clarabel
import numpy as np

from coal.config import Config
from coal.mpc import PlayerMPC, clarabel_settings
from coal.simulate import network_from_config, simulate


def player_nodes(grid: int, size: int) -> tuple[int, ...]:
    """A connected player of ``size`` nodes containing the source node (row-major blocks)."""
    if size == 1:
        return (0,)
    if size == 2:
        return (0, 1)
    if size == 4:
        return (0, 1, grid, grid + 1)
    return tuple(range(size))  # whole rows of a 4x4 grid for 8 and 16


def _median_us(samples: list[float]) -> float:
    return float(np.median(samples) * 1e6)


def per_solve(
    config: Config, sizes: list[int], n_states: int, repeats: int, cvxpy_repeats: int
) -> list[dict[str, Any]]:
    """Median per-solve times and agreement figures for each player size."""
    network = network_from_config(config)
    cen = simulate(config, "cen")
    picks = np.linspace(0, config.steps - 1, n_states).round().astype(int)
    settings = clarabel_settings()
    rows = []
    for size in sizes:
        nodes = player_nodes(config.grid_size, size)
        kw = dict(
            horizon=config.horizon,
            state_weight=config.state_weight,
            input_weight=config.input_weight,
            setpoint=config.setpoint,
        )
        mpc = PlayerMPC(network, nodes, **kw)  # type: ignore[arg-type]
        raw = PlayerMPC(network, nodes, polish=False, **kw)  # type: ignore[arg-type]
        qp = mpc.qp
        t: dict[str, list[float]] = {"coal": [], "coal_nopolish": [], "direct": [], "cvxpy": []}
        agree_raw = agree_cost = agree_polished = agree_cvxpy = 0.0
        for k in picks:
            x0 = cen.states[k, list(nodes)]
            b = qp.b(x0)
            for r in range(repeats):
                t0 = time.perf_counter()
                sol = mpc.solve(x0)
                t1 = time.perf_counter()
                sol_raw = raw.solve(x0)
                t2 = time.perf_counter()
                direct = clarabel.DefaultSolver(qp.P, qp.c, qp.A, b, qp.cones, settings).solve()
                t3 = time.perf_counter()
                t["coal"].append(t1 - t0)
                t["coal_nopolish"].append(t2 - t1)
                t["direct"].append(t3 - t2)
                if r < cvxpy_repeats:
                    t4 = time.perf_counter()
                    ref = mpc.solve_cvxpy(x0)
                    t["cvxpy"].append(time.perf_counter() - t4)
            if str(direct.status) != "Solved":
                raise RuntimeError(f"direct Clarabel call: {direct.status}")
            z_direct = np.asarray(direct.x)
            plan_direct = raw._unpack(z_direct, int(direct.iterations), False)
            # same algorithm, same data: the interior-point answers
            agree_raw = max(agree_raw, _max_diff(sol_raw, plan_direct))
            # polished vs the direct interior-point answer: the optimal costs differ by the
            # leak the polish removes (absolute where the cost is ~0, at the set-point)
            agree_cost = max(
                agree_cost, abs(sol.cost - plan_direct.cost) / max(1.0, abs(plan_direct.cost))
            )
            # the direct answer, polished by the same polisher: the plans
            polisher = mpc._compiled.polisher
            assert polisher is not None
            zp = polisher.polish(b, np.asarray(direct.s), np.asarray(direct.z))
            if zp is None:
                raise RuntimeError("polish of the direct answer was rejected")
            plan_dp = mpc._unpack(zp, 0, True)
            agree_polished = max(agree_polished, _max_diff(sol, plan_dp))
            agree_cvxpy = max(agree_cvxpy, abs(ref.cost - sol.cost) / max(1.0, abs(sol.cost)))
        med = {k: _median_us(v) for k, v in t.items()}
        rows.append(
            {
                "size": size,
                "nodes": list(nodes),
                "variables": int(qp.c.size),
                "constraints": int(qp.b0.size),
                "states": len(picks),
                "samples": len(t["coal"]),
                "median_us": med,
                "ratio_polish": med["coal"] / med["direct"],
                "ratio_nopolish": med["coal_nopolish"] / med["direct"],
                "ratio_cvxpy": med["cvxpy"] / med["direct"],
                "agree_nopolish_vs_direct_max_abs": agree_raw,
                "agree_polish_vs_direct_cost_rel": agree_cost,
                "agree_polish_vs_direct_polished_max_abs": agree_polished,
                "agree_polish_vs_cvxpy_cost_rel": agree_cvxpy,
            }
        )
    return rows


def _max_diff(a: Any, b: Any) -> float:
    return float(max(np.abs(a.x - b.x).max(), np.abs(a.u - b.u).max(initial=0.0)))
