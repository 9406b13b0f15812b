"""Closed-loop figures: compilations and solves against the minimum, runs, scaling."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from coal.config import Config
from coal.simulate import ControllerBank, network_from_config, simulate

HERE = Path(__file__).resolve().parent

#: (scheme, cost) of every run the paper's Table I reports.
RUNS: list[tuple[str, str | None]] = [
    ("cen", None),
    ("dec", None),
    ("coo", "a"),
    ("coo", "b"),
    ("cir", "a"),
    ("cir", "b"),
]


def label(scheme: str, cost: str | None) -> str:
    """Table label, e.g. ``COO(b)``."""
    return scheme.upper() + (f"({cost})" if cost else "")


class CountingBank(ControllerBank):
    """A bank that also records how many QPs each step solved."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.per_step: list[int] = []
        self._solves_at_begin = 0

    def begin_step(self, step: int) -> None:
        """Close the previous step's count, then start the step."""
        if self._step is not None:
            self.per_step.append(self.n_solves - self._solves_at_begin)
        self._solves_at_begin = self.n_solves
        super().begin_step(step)

    def close(self) -> None:
        """Close the last step's count."""
        self.per_step.append(self.n_solves - self._solves_at_begin)


def minimum_solves(result: Any) -> list[int]:
    """Per step: players after dissolution (each solves once) + one merger per bargaining pair."""
    T = result.stage_cost.shape[0]
    pairs = np.zeros(T, dtype=int)
    merged = np.zeros(T, dtype=int)
    for e in result.events:
        pairs[e.step] += 1
        merged[e.step] += int(e.merged)
    out = []
    for k in range(T):
        players_after = len(np.unique(result.players[k]))
        out.append(int(players_after + merged[k] + pairs[k]))
    return out


def counts(config: Config) -> list[dict[str, Any]]:
    """Compilations and QP solves of every scheme's run against the minimum needed."""
    rows = []
    for scheme, cost in RUNS:
        bank = CountingBank(network_from_config(config), config)
        r = simulate(config, scheme, cost, bank=bank)
        bank.close()
        need = minimum_solves(r)
        rows.append(
            {
                "run": label(scheme, cost),
                "compilations": r.solver["compilations"],
                "distinct_players": r.solver["players"],
                "qp_solves": r.solver["qp_solves"],
                "min_qp_solves": int(sum(need)),
                "steps_above_minimum": int(
                    sum(a > b for a, b in zip(bank.per_step, need, strict=True))
                ),
                "max_qp_solves_per_step": r.solver["max_qp_solves_per_step"],
                "polish_rejected": r.solver["polish_rejected"],
            }
        )
    return rows


def run_in_subprocess(scheme: str, cost: str | None, overrides: dict[str, Any]) -> dict[str, Any]:
    """Wall time and peak memory of one run in a fresh interpreter (see ``one_run.py``)."""
    cmd = [sys.executable, str(HERE / "one_run.py"), scheme, cost or "-", json.dumps(overrides)]
    t0 = time.perf_counter()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    rec: dict[str, Any] = json.loads(out.strip().splitlines()[-1])
    rec["process_wall_s"] = time.perf_counter() - t0
    return rec


def runs(overrides: dict[str, Any], repeats: int) -> list[dict[str, Any]]:
    """Each scheme's run: median simulate() wall time and peak RSS over ``repeats`` processes."""
    rows = []
    for scheme, cost in RUNS:
        recs = [run_in_subprocess(scheme, cost, overrides) for _ in range(repeats)]
        rows.append(
            {
                "run": label(scheme, cost),
                "simulate_wall_s": float(np.median([r["simulate_wall_s"] for r in recs])),
                "process_wall_s": float(np.median([r["process_wall_s"] for r in recs])),
                "peak_rss_mib": float(np.median([r["peak_rss_mib"] for r in recs])),
                "tracemalloc_peak_mib": float(np.median([r["tracemalloc_peak_mib"] for r in recs])),
                "repeats": repeats,
                "accumulated_cost": recs[0]["accumulated_cost"],
            }
        )
    return rows


def scaling(
    config: Config, grids: list[int], steps: dict[int, int], schemes: list[tuple[str, str | None]]
) -> list[dict[str, Any]]:
    """Time per step and QPs per step of each scheme on each grid (one run each, fresh bank)."""
    rows = []
    for G in grids:
        c = config.replace(grid_size=G, steps=steps[G])
        for scheme, cost in schemes:
            t0 = time.perf_counter()
            r = simulate(c, scheme, cost)
            wall = time.perf_counter() - t0
            rows.append(
                {
                    "run": label(scheme, cost),
                    "grid": G,
                    "nodes": G * G,
                    "steps": c.steps,
                    "wall_s": wall,
                    "time_per_step_s": wall / c.steps,
                    "qps_per_step": r.solver["qp_solves"] / c.steps,
                    "compilations": r.solver["compilations"],
                    "distinct_players": r.solver["players"],
                }
            )
    return rows


def growth_exponents(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Least-squares slope of log(time per step) and log(QPs per step) against log(nodes)."""
    out = {}
    for run in dict.fromkeys(r["run"] for r in rows):
        sel = [r for r in rows if r["run"] == run]
        if len(sel) < 2:
            continue
        logn = np.log([r["nodes"] for r in sel])
        out[run] = {
            "time": float(np.polyfit(logn, np.log([r["time_per_step_s"] for r in sel]), 1)[0]),
            "qps": float(np.polyfit(logn, np.log([r["qps_per_step"] for r in sel]), 1)[0]),
        }
    return out
