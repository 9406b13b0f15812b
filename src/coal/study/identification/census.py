"""The census: every cell of the lattice evaluated, staged so that no run is wasted.

* **Stage 0** (:func:`anchor_plant`): per plant (the keys CEN and DEC read), q and the
  pump bound solved so that CEN and DEC equal Table I (:mod:`.anchors`), and claim 1
  measured on the DEC run. Every cell of the plant shares that anchor and one
  :class:`~coal.bank.ControllerBank`.
* **Stage 1** (:func:`evaluate_cell`): COO(a) first; a cell whose COO(a) misses Table I
  by more than ``reject_above`` under both ``table_cost`` readings is rejected and skips
  COO(b). Random pairing starts with ``seeds[0]`` seeds and goes on to the next count
  only while the cell stays within ``extend_within``.
* **Stage 2**: the cells within ``refine_within`` are refined over ``input_weight x
  input_max`` (new plants, new anchors), random pairing at the largest seed count.

A chunk is a run of whole plants (:func:`plant_chunks`), so an anchor is solved once
and a chunk's rows do not depend on the other chunks: merged, they are the same bytes
whatever the chunk size.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from coal.bank import ControllerBank
from coal.config import Config
from coal.results import SimulationResult
from coal.scheme import Scheme
from coal.simulate import network_from_config, simulate
from coal.study.calibration import PAPER_TABLE1
from coal.study.claims import claim_margins
from coal.study.claims.base import SeedView
from coal.study.claims.trajectory import CLAIM_1
from coal.study.identification.anchors import anchor, printed
from coal.study.identification.lattice import Cell, Preset

__all__ = [
    "READINGS",
    "SOLUTION_CACHE",
    "PlantRuns",
    "anchor_plant",
    "evaluate_cell",
    "evaluate_plants",
    "near_cells",
    "plant_chunks",
]

READINGS: tuple[str, ...] = ("stage", "stage_plus_chi")
#: Solutions a bank keeps across runs (same player, bit-identical state: no re-solve):
#: runs that differ only in lifetime, chi or seed share their prefix.
SOLUTION_CACHE = 20_000
_CEN, _DEC = Scheme("cen"), Scheme("dec")
_COO = {c: Scheme("coo", c) for c in ("a", "b")}
_ENTRIES = ("CEN", "DEC", "COO(a)", "COO(b)")


@dataclass
class PlantRuns:
    """One plant's anchor, bank and memo of runs (the batch engine of a chunk).

    Identical runs (same config and scheme) are run once: a random cell that goes from
    3 to 10 seeds reuses its first 3.
    """

    plant: tuple[Any, ...]
    row: dict[str, Any]
    config: Config | None
    bank: ControllerBank | None
    memo: dict[tuple[Any, ...], SimulationResult] = field(default_factory=dict)
    runs: int = 0

    def run(self, overrides: Mapping[str, Any], scheme: Scheme) -> SimulationResult:
        """Run (or recall) the closed loop of ``scheme`` at this plant with ``overrides``."""
        assert self.config is not None and self.bank is not None
        config = self.config.replace(**dict(overrides))
        key = (tuple(sorted(config.to_dict().items())), scheme)
        if key not in self.memo:
            self.memo[key] = simulate(config, scheme, bank=self.bank)
            self.runs += 1
        return self.memo[key]


def _plant_overrides(plant: tuple[Any, ...]) -> dict[str, Any]:
    steps, horizon, r, umax = plant
    return {"steps": steps, "horizon": horizon, "input_weight": r, "input_max": umax}


def anchor_plant(base: Config, plant: tuple[Any, ...]) -> PlantRuns:
    """Stage 0 for one plant: the anchor, claim 1 on its DEC run, and a shared bank."""
    keys = _plant_overrides(plant)
    row: dict[str, Any] = dict(keys)
    try:
        a = anchor(base, keys)
        config = base.replace(**a.overrides())
        bank = ControllerBank(network_from_config(config), config, solution_cache=SOLUTION_CACHE)
        dec = simulate(config, _DEC, bank=bank)
        m1, _ = CLAIM_1.margin(SeedView(runs={_DEC: dec}, stage={}, table={}))
    except Exception as exc:  # a failed anchor keeps its row, with the reason
        row.update(status=f"failed: {type(exc).__name__}: {exc}".replace("\n", " "))
        return PlantRuns(plant, row, None, None)
    row.update(
        status="ok",
        state_weight=a.state_weight,
        source_max=a.source_max,
        CEN=a.cen,
        DEC=a.dec,
        claim_1=m1,
        runs=a.runs + 1,
    )
    return PlantRuns(plant, row, config, bank)


def _table_costs(runs: Sequence[SimulationResult], reading: str) -> np.ndarray:
    return np.asarray(
        [
            r.accumulated_cost_with_chi if reading == "stage_plus_chi" else r.accumulated_cost
            for r in runs
        ]
    )


def _err(v: float, label: str) -> float:
    return v / PAPER_TABLE1[label] - 1.0


def evaluate_cell(pr: PlantRuns, cell: Cell, preset: Preset, stage: int) -> list[dict[str, Any]]:
    """Evaluate one cell under both readings: one row each (see :mod:`.cells`)."""
    base_row: dict[str, Any] = {"stage": stage, **cell.overrides()}
    rows = [dict(base_row, table_cost=reading) for reading in READINGS]
    if pr.config is None:
        for r in rows:
            r["status"] = "failed: " + str(pr.row["status"]).removeprefix("failed: ")
        return rows
    anchor_row = pr.row
    bargaining = {
        "pairing": cell.pairing,
        "standing_chi": cell.standing_chi,
        "bargaining_period": cell.bargaining_period,
        "coalition_lifetime": cell.coalition_lifetime,
    }
    random = cell.pairing == "random"
    counts = preset.seeds if random else (1,)
    if random and stage == 2:
        counts = (preset.seeds[-1],)
    status = "ok"
    runs: dict[str, list[SimulationResult]] = {"a": [], "b": []}
    try:
        for step, n in enumerate(counts):
            seeds = range(n) if random else (pr.config.seed,)
            runs["a"] = [pr.run({**bargaining, "seed": s}, _COO["a"]) for s in seeds]
            err_a = [abs(_err(_table_costs(runs["a"], rd).mean(), "COO(a)")) for rd in READINGS]
            if min(err_a) > preset.reject_above:
                status = "rejected"
                runs["b"] = []
                break
            runs["b"] = [pr.run({**bargaining, "seed": s}, _COO["b"]) for s in seeds]
            worst = min(
                max(abs(_err(_table_costs(runs[c], rd).mean(), f"COO({c})")) for c in ("a", "b"))
                for rd in READINGS
            )
            if step + 1 < len(counts) and not worst <= preset.extend_within[step]:
                break
    except Exception as exc:  # a failed QP keeps the row, with the reason
        msg = f"failed: {type(exc).__name__}: {exc}".replace("\n", " ")
        for r in rows:
            r["status"] = msg
        return rows
    for r in rows:
        reading = r["table_cost"]
        r.update(
            status=status,
            state_weight=anchor_row["state_weight"],
            source_max=anchor_row["source_max"],
            seeds=len(runs["a"]),
            CEN=anchor_row["CEN"],
            DEC=anchor_row["DEC"],
            claim_1=anchor_row["claim_1"],
        )
        table = {"CEN": anchor_row["CEN"], "DEC": anchor_row["DEC"]}
        for c in ("a", "b"):
            if runs[c]:
                v = _table_costs(runs[c], reading)
                table[f"COO({c})"] = float(v.mean())
                r[f"COO({c})"] = float(v.mean())
                r[f"COO({c}) std"] = float(v.std(ddof=1)) if len(v) > 1 else 0.0
                r[f"stage COO({c})"] = float(np.mean([x.accumulated_cost for x in runs[c]]))
        errs = {k: _err(v, k) for k, v in table.items()}
        for k, e in errs.items():
            r[f"err_{k}"] = e
        if status == "ok":
            r["max_abs_err"] = max(abs(e) for e in errs.values())
            r["printed"] = all(printed(table[k]) == printed(PAPER_TABLE1[k]) for k in _ENTRIES)
            r.update(_claims(runs, table, reading))
        else:
            r["max_abs_err"] = max(abs(e) for e in errs.values())
            r["printed"] = False
    return rows


def _claims(
    runs: Mapping[str, list[SimulationResult]], table: Mapping[str, float], reading: str
) -> dict[str, float]:
    summaries: dict[Any, dict[str, Any]] = {
        _CEN: {"accumulated_cost": [table["CEN"]]},
        _DEC: {"accumulated_cost": [table["DEC"]]},
    }
    for c in ("a", "b"):
        summaries[_COO[c]] = {
            "table_cost": reading,
            "accumulated_cost": [x.accumulated_cost for x in runs[c]],
            "accumulated_cost_with_chi": [x.accumulated_cost_with_chi for x in runs[c]],
        }
    m = claim_margins({_COO[c]: runs[c] for c in ("a", "b")}, summaries, ids=(2, 3, 5, 6, 7))
    return {f"claim_{i}": v for i, v in m.items()}


def plant_chunks(plants: Sequence[tuple[Any, ...]], size: int) -> list[tuple[int, int]]:
    """Consecutive ranges of ``size`` plants."""
    return [(s, min(s + size, len(plants))) for s in range(0, len(plants), size)]


def evaluate_plants(
    base: Config,
    preset: Preset,
    cells: Sequence[Cell],
    plants: Sequence[tuple[Any, ...]],
    stage: int,
    progress: Callable[[str], None] | None = None,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]], list[dict[str, Any]]]:
    """Stage 0 and the given stage for ``plants``: cell rows, anchor rows and timings."""
    wanted = set(plants)
    rows: list[dict[str, Any]] = []
    anchors: list[dict[str, Any]] = []
    timings: list[dict[str, Any]] = []
    by_plant: dict[tuple[Any, ...], list[Cell]] = {}
    for c in cells:
        if c.plant in wanted:
            by_plant.setdefault(c.plant, []).append(c)
    for plant in plants:
        t0, c0 = time.perf_counter(), time.process_time()
        pr = anchor_plant(base, plant)
        anchors.append(pr.row)
        for cell in by_plant.get(plant, []):
            rows.extend(evaluate_cell(pr, cell, preset, stage))
        # every closed loop the plant took: the anchor's solves, claim 1's DEC run, the cells'
        pr.row["runs"] = int(pr.row.get("runs") or 0) + pr.runs
        timings.append(
            {
                "plant": ";".join(str(x) for x in plant),
                "cells": len(by_plant.get(plant, [])),
                "runs": int(pr.row.get("runs") or 0),
                "wall_s": time.perf_counter() - t0,
                "cpu_s": time.process_time() - c0,
            }
        )
        if progress is not None:
            progress(f"plant {plant}: {len(by_plant.get(plant, []))} cells, {pr.runs} runs")
    return rows, anchors, timings


def near_cells(rows: Sequence[Mapping[str, Any]], within: float) -> list[Cell]:
    """Return the stage-1 cells within ``within`` of Table I under some reading."""
    out = set()
    for r in rows:
        e = r.get("max_abs_err")
        if r.get("status") == "ok" and isinstance(e, float) and not math.isnan(e) and e <= within:
            out.add(Cell(**{k: r[k] for k in Cell.__dataclass_fields__}))
    return sorted(out, key=lambda c: c.key())
