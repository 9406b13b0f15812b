"""Calibration of the parameters the paper leaves unstated, against Table I.

Table I of the paper (ACC 2015) gives four accumulated costs, CEN, DEC,
COO(a) and COO(b), but not the parameters that produced them. This module
searches for **one** parameter set, shared by every scheme, that reproduces
them. The search is staged because the dependencies are:

* CEN and DEC depend only on the plant and the MPC (:data:`PLANT_KEYS`);
* COO additionally depends on the bargaining (:data:`COO_KEYS`).

A first stage therefore fits CEN and DEC on a cheap grid, a second stage
searches the bargaining keys around the best plant points, and a last stage
refines one variable at a time. With random pairing a COO entry is the mean
over a fixed list of pairing seeds (never the best seed); with a
deterministic pairing it is the single run.

Two closed forms from the model give the starting point:

* under DEC only the top-left node fills, so
  ``DEC ~ (G^2 - 1) q (x-bar - x0)^2 T`` (:func:`dec_estimate`);
* CEN can spread water instantly, so its cost is that of a deficit
  ``D(k) = max(G^2 (x-bar - x0) - s k, 0)`` shared evenly by the nodes, with
  ``s = source_max * Ts`` the water the pump adds per step
  (:func:`cen_estimate`).
"""

from __future__ import annotations

import functools
import itertools
import math
import multiprocessing as mp
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from coal.config import Config
from coal.network import network_from_config
from coal.results import SimulationResult
from coal.scheme import SCHEMES, Scheme
from coal.simulate import ControllerBank, simulate
from coal.study.batch import RunCache, table1_at
from coal.study.tables import REFERENCES_PATH, load_references

__all__ = [
    "COO_KEYS",
    "LABELS",
    "MIN_GAIN",
    "PLANT_KEYS",
    "SCREENED_CLAIMS",
    "VARIABLES",
    "PointEvaluation",
    "SearchResult",
    "cen_estimate",
    "dec_estimate",
    "evaluate_point",
    "evaluate_points",
    "grid",
    "objective",
    "one_at_a_time",
    "physical_start",
    "rank_key",
    "refine",
    "relative_errors",
    "staged_search",
]

#: The labels of Table I's published entries, in the paper's order: every scheme but CIR (the paper
#: prints no CIR numbers; its footnote says CIR coincides with COO).
LABELS: tuple[str, ...] = tuple(s.label for s in SCHEMES if s.rule != "cir")
#: The calibration variables: the keys whose values the paper leaves unstated and that
#: Table I's fit decides (the seed is not one: random pairing averages over seeds).
VARIABLES: tuple[str, ...] = (
    "sampling_time",
    "horizon",
    "state_weight",
    "input_weight",
    "source_max",
    "input_max",
    "steps",
    "bargaining_period",
    "coalition_lifetime",
    "standing_chi",
    "table_cost",
    "pairing",
)
#: Variables that change CEN and DEC (the plant, every player's QP, the loop).
PLANT_KEYS: tuple[str, ...] = tuple(
    k for k in VARIABLES if Config.part_of(k) in ("grid", "plant", "mpc", "loop")
)
#: Variables that change only the coalitional schemes (the bargaining, the report).
COO_KEYS: tuple[str, ...] = tuple(
    k for k in VARIABLES if Config.part_of(k) in ("bargaining", "report")
)
#: Claims checked on every candidate: all but claim 4, which needs CIR runs
#: (CIR's trajectories equal COO's, which claim 4 itself checks on the final runs).
SCREENED_CLAIMS: tuple[int, ...] = (1, 2, 3, 5, 6, 7)
#: Smallest objective gain that refinement accepts: 0.1 percentage point, a
#: fraction of the +-0.36% rounding of Table I's 3 significant digits.
MIN_GAIN = 1e-3
Kind = Literal["max", "rms"]


def paper_table1(path: str | Path) -> dict[str, float]:
    """Table I (Fele, Maestre & Camacho, ACC 2015) from a references file: label -> value.

    Raises
    ------
    ValueError
        If the file is not a valid references file (:func:`coal.study.tables.load_references`)
        or its entries are not :data:`LABELS`.

    """
    table = {label: ref.value for label, ref in load_references(path).items()}
    if tuple(table) != LABELS:
        raise ValueError(
            f"references {str(path)!r}: entries {list(table)} are not allowed: "
            f"Table I has {list(LABELS)}, in that order"
        )
    return table


@functools.cache
def _packaged_table1() -> Mapping[str, float]:
    return MappingProxyType(paper_table1(REFERENCES_PATH))


def __getattr__(name: str) -> Mapping[str, float]:
    # PAPER_TABLE1 is read on first use, not at import: importing the module reads no file.
    if name == "PAPER_TABLE1":
        return _packaged_table1()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _reference(reference: Mapping[str, float] | None) -> Mapping[str, float]:
    """Return ``reference``, or the packaged Table I (``tables.REFERENCES_PATH``)."""
    return _packaged_table1() if reference is None else reference


def relative_errors(
    table: Mapping[str, float], reference: Mapping[str, float] | None = None
) -> dict[str, float]:
    """Signed relative error ``(table - reference) / reference`` of every entry in ``table``.

    ``reference`` defaults to the packaged Table I (``PAPER_TABLE1``).

    Raises
    ------
    KeyError
        If ``table`` has an entry that ``reference`` lacks.

    """
    ref = _reference(reference)
    return {k: (float(v) - ref[k]) / ref[k] for k, v in table.items()}


def objective(errors: Mapping[str, float], kind: Kind = "max") -> float:
    """Scalar misfit: the largest ``|error|`` (``'max'``) or the root mean square (``'rms'``)."""
    e = np.abs(np.asarray(list(errors.values()), dtype=float))
    if e.size == 0:
        raise ValueError("objective of an empty set of errors")
    if kind == "max":
        return float(e.max())
    if kind == "rms":
        return float(np.sqrt(np.mean(e**2)))
    raise ValueError(f"unknown objective kind {kind!r}; allowed: 'max', 'rms'")


def dec_estimate(q: float, steps: int, grid_size: int = 4, gap: float = 0.25) -> float:
    """DEC's accumulated cost if only the top-left node ever moves.

    ``(G^2 - 1) q gap^2 T``: the other nodes stay at ``x0 = x-bar - gap`` for all
    ``T`` steps (they never open their outflows below the set-point); the
    top-left node's short transient is neglected.
    """
    return float((grid_size**2 - 1) * q * gap**2 * steps)


def cen_estimate(
    q: float, water_per_step: float, steps: int, grid_size: int = 4, gap: float = 0.25
) -> float:
    """CEN's accumulated cost if the water the pump adds is spread evenly at once.

    With ``M = G^2`` nodes the deficit is ``D(k) = max(M gap - s k, 0)`` and its
    cheapest spread gives ``sum_k q D(k)^2 / M`` (input costs neglected), with
    ``s = source_max * Ts`` the water added per step.
    """
    M = grid_size**2
    k = np.arange(steps)
    deficit = np.maximum(M * gap - water_per_step * k, 0.0)
    return float(q * np.sum(deficit**2) / M)


def physical_start(
    steps: int,
    reference: Mapping[str, float] | None = None,
    grid_size: int = 4,
    gap: float = 0.25,
) -> dict[str, float]:
    """``q`` and ``s`` that make the two closed forms hit Table I's DEC and CEN/DEC.

    ``reference`` is Table I (default: the packaged one, ``PAPER_TABLE1``).

    Returns
    -------
    dict
        ``state_weight`` (q), ``water_per_step`` (s, to be split into
        ``source_max * sampling_time``), ``fill_steps`` (``M gap / s``, the
        steps CEN needs to bring in the missing water) and ``cen_over_dec``.

    """
    reference = _reference(reference)
    q = reference["DEC"] / ((grid_size**2 - 1) * gap**2 * steps)
    target = reference["CEN"]
    lo, hi = 1e-6, 1e3  # cen_estimate falls monotonically in s
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        if cen_estimate(q, mid, steps, grid_size, gap) > target:
            lo = mid
        else:
            hi = mid
    s = math.sqrt(lo * hi)
    return {
        "state_weight": q,
        "water_per_step": s,
        "fill_steps": grid_size**2 * gap / s,
        "cen_over_dec": reference["CEN"] / reference["DEC"],
    }


@dataclass(frozen=True)
class PointEvaluation:
    """Table I as simulated at one parameter point.

    Attributes
    ----------
    overrides
        The calibration variables at this point (applied to the base config).
    table
        Each entry's value: the single run for CEN, DEC and deterministic
        pairing, the mean over ``seeds`` for random pairing.
    spread
        Standard deviation (ddof=1) over the seeds; 0 for single runs.
    per_seed
        Each entry's value for every seed (one value for single runs).
    seeds
        Pairing seeds used for the COO entries.
    errors
        Signed relative error of each entry against Table I.
    extras
        Diagnostics: mean enabled links per step of each COO entry, and the
        stage-only and chi-inclusive costs.
    claims
        Pass/fail of the claims of Section V that need no CIR run (1, 2, 3, 5,
        6, 7; see :mod:`coal.study.claims`), keyed by id as a string; the
        trajectory claims read the first seed's runs. Empty unless all four
        entries were simulated.

    """

    overrides: dict[str, Any]
    table: dict[str, float]
    spread: dict[str, float]
    per_seed: dict[str, list[float]]
    seeds: tuple[int, ...]
    errors: dict[str, float]
    extras: dict[str, float] = field(default_factory=dict)
    claims: dict[str, bool] = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        """Whether every screened claim holds (``False`` if none was screened)."""
        return bool(self.claims) and all(self.claims.values())

    def score(self, kind: Kind = "max") -> float:
        """:func:`objective` of this point's errors."""
        return objective(self.errors, kind)

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON-serialisable dict."""
        d = asdict(self)
        d["seeds"] = list(self.seeds)
        return d


def evaluate_point(
    base: Config,
    overrides: Mapping[str, Any],
    seeds: Sequence[int] = tuple(range(10)),
    entries: Sequence[str] = LABELS,
    reference: Mapping[str, float] | None = None,
) -> PointEvaluation:
    """Simulate the requested Table I ``entries`` at ``base`` with ``overrides``.

    One :class:`~coal.simulate.ControllerBank` serves every scheme and seed, so
    each distinct player's QP is compiled once. COO entries use every seed in
    ``seeds`` when ``pairing == 'random'`` and the config's own seed otherwise.
    ``reference`` is Table I (default: the packaged one, ``PAPER_TABLE1``).
    """
    from coal.study.claims import evaluate_claims  # derives its tolerances from Table I

    config = base.replace(**dict(overrides))
    run_seeds = tuple(seeds) if config.pairing == "random" else (config.seed,)
    if not run_seeds:
        raise ValueError("random pairing needs at least one seed")
    # a fresh cache per point: each point's runs share one bank, as they always have
    schemes = [Scheme.parse(e) for e in entries]
    at = table1_at(config, schemes, RunCache(), run_seeds, trajectory_seed=run_seeds[0])
    table: dict[str, float] = {}
    spread: dict[str, float] = {}
    per_seed: dict[str, list[float]] = {}
    extras: dict[str, float] = {}
    figure_runs: dict[str, SimulationResult] = {}
    for entry, scheme in zip(entries, schemes, strict=True):
        e = at[scheme]
        figure_runs[entry] = e.run
        values = e.table(config)
        if scheme.coalitional:
            extras[f"{entry} links"] = float(np.mean([c.mean_links for c in e.costs]))
            extras[f"{entry} stage"] = float(np.mean([c.accumulated_cost for c in e.costs]))
            extras[f"{entry} with_chi"] = float(
                np.mean([c.accumulated_cost_with_chi for c in e.costs])
            )
        per_seed[entry] = [float(v) for v in values]
        table[entry] = float(np.mean(values))
        spread[entry] = float(np.std(values, ddof=1)) if len(values) > 1 else 0.0
    screened: dict[str, bool] = {}
    if set(LABELS) <= set(figure_runs):
        summaries = {
            e: {"table_cost": "stage", "accumulated_cost": per_seed[e]}
            for e in ("COO(a)", "COO(b)")
        }
        for claim in evaluate_claims(figure_runs, summaries, ids=SCREENED_CLAIMS):
            screened[str(claim.id)] = claim.passed
    return PointEvaluation(
        overrides=dict(overrides),
        table=table,
        spread=spread,
        per_seed=per_seed,
        seeds=run_seeds,
        errors=relative_errors(table, reference),
        extras=extras,
        claims=screened,
    )


_Task = tuple[
    dict[str, Any], dict[str, Any], tuple[int, ...], tuple[str, ...], dict[str, float] | None
]


def _evaluate_task(args: _Task) -> PointEvaluation:
    base, overrides, seeds, entries, reference = args
    return evaluate_point(Config(**base), overrides, seeds, entries, reference)


def evaluate_points(
    base: Config,
    points: Sequence[Mapping[str, Any]],
    seeds: Sequence[int] = tuple(range(10)),
    entries: Sequence[str] = LABELS,
    processes: int = 2,
    progress: Callable[[int, int], None] | None = None,
    reference: Mapping[str, float] | None = None,
) -> list[PointEvaluation]:
    """:func:`evaluate_point` at every point, in order, on up to ``processes`` workers.

    Workers are spawned (not forked: the parent may hold solver threads) and
    each evaluates whole points, so a point's compiled controllers are shared by
    its schemes and seeds. ``processes`` is capped at 2, the cores available.
    """
    ref = None if reference is None else dict(reference)
    tasks: list[_Task] = [
        (base.to_dict(), dict(p), tuple(seeds), tuple(entries), ref) for p in points
    ]
    n = min(max(int(processes), 1), 2, len(tasks))
    if n <= 1:
        out = []
        for i, t in enumerate(tasks):
            out.append(_evaluate_task(t))
            if progress is not None:
                progress(i + 1, len(tasks))
        return out
    with mp.get_context("spawn").Pool(n) as pool:
        out = []
        for i, res in enumerate(pool.imap(_evaluate_task, tasks)):
            out.append(res)
            if progress is not None:
                progress(i + 1, len(tasks))
    return out


def rank_key(point: PointEvaluation, kind: Kind = "max") -> tuple[int, float]:
    """Sort key of a candidate: points where the screened claims hold first, then by misfit.

    A parameter set that fits Table I but breaks a claim of Section V does not
    replicate the paper, so feasibility outranks the objective.
    """
    return (0 if point.feasible else 1, point.score(kind))


def grid(**axes: Iterable[Any]) -> list[dict[str, Any]]:
    """Return the Cartesian product of ``axes`` as a list of override dicts."""
    keys = list(axes)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*axes.values())]


@dataclass(frozen=True)
class SearchResult:
    """The record of a staged search.

    Attributes
    ----------
    best
        The chosen point: by :func:`rank_key`, the lowest objective among the
        points where the screened claims hold.
    plant_stage
        Stage 1: CEN and DEC over the plant grid.
    coo_stage
        Stage 2: all four entries over the bargaining grid.
    refine_stage
        Stage 3: one-variable-at-a-time refinement.
    kind
        The objective used.

    """

    best: PointEvaluation
    plant_stage: list[PointEvaluation]
    coo_stage: list[PointEvaluation]
    refine_stage: list[PointEvaluation]
    kind: Kind

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON-serialisable dict."""
        return {
            "kind": self.kind,
            "best": self.best.to_dict(),
            "plant_stage": [p.to_dict() for p in self.plant_stage],
            "coo_stage": [p.to_dict() for p in self.coo_stage],
            "refine_stage": [p.to_dict() for p in self.refine_stage],
        }


def staged_search(
    base: Config,
    plant_axes: Mapping[str, Sequence[Any]],
    coo_axes: Mapping[str, Sequence[Any]],
    seeds: Sequence[int] = tuple(range(10)),
    top_k: int = 2,
    refine_axes: Mapping[str, Sequence[Any]] | None = None,
    kind: Kind = "max",
    processes: int = 2,
    progress: Callable[[str, int, int], None] | None = None,
    reference: Mapping[str, float] | None = None,
) -> SearchResult:
    """Three-stage search for one parameter set that fits all four entries.

    1. CEN and DEC over ``grid(**plant_axes)`` (they ignore the bargaining).
    2. All four entries over ``grid(**coo_axes)`` for each of the ``top_k``
       best plant points.
    3. :func:`refine` around the stage-2 winner along ``refine_axes``.

    Returns
    -------
    SearchResult
        Every evaluated point and the best one.

    """

    def report(stage: str) -> Callable[[int, int], None] | None:
        if progress is None:
            return None
        return lambda i, n: progress(stage, i, n)

    plant_points = grid(**plant_axes)
    stage1 = evaluate_points(
        base, plant_points, seeds, ("CEN", "DEC"), processes, report("plant"), reference
    )
    ranked = sorted(stage1, key=lambda p: p.score(kind))[: max(top_k, 1)]
    coo_points = [{**p.overrides, **c} for p in ranked for c in grid(**coo_axes)]
    stage2 = evaluate_points(base, coo_points, seeds, LABELS, processes, report("coo"), reference)
    best = min(stage2, key=lambda p: rank_key(p, kind))
    stage3: list[PointEvaluation] = []
    if refine_axes:
        best, stage3 = refine(
            base, best, refine_axes, seeds, kind, processes, report("refine"), reference=reference
        )
    return SearchResult(best, stage1, stage2, stage3, kind)


def refine(
    base: Config,
    start: PointEvaluation,
    axes: Mapping[str, Sequence[Any]],
    seeds: Sequence[int] = tuple(range(10)),
    kind: Kind = "max",
    processes: int = 2,
    progress: Callable[[int, int], None] | None = None,
    min_gain: float = MIN_GAIN,
    reference: Mapping[str, float] | None = None,
) -> tuple[PointEvaluation, list[PointEvaluation]]:
    """Coordinate search: try each axis's values in turn, keep any improvement.

    Improvement is judged by :func:`rank_key`: a move is kept if it makes the
    screened claims hold, or keeps them and lowers the objective by more than
    ``min_gain`` (a smaller gain is below what Table I's three printed digits
    can tell apart, and would only fit noise).

    Returns
    -------
    tuple
        The best point found and every point evaluated.

    """
    best, evaluated = start, []
    for key, values in axes.items():
        cands = [{**best.overrides, key: v} for v in values if best.overrides.get(key) != v]
        if not cands:
            continue
        trial = evaluate_points(base, cands, seeds, LABELS, processes, progress, reference)
        evaluated.extend(trial)
        winner = min(trial, key=lambda p: rank_key(p, kind))
        (f_w, s_w), (f_b, s_b) = rank_key(winner, kind), rank_key(best, kind)
        if f_w < f_b or (f_w == f_b and s_w < s_b - min_gain):
            best = winner
    return best, evaluated


def one_at_a_time(
    base: Config,
    point: Mapping[str, Any],
    axes: Mapping[str, Sequence[Any]],
    seeds: Sequence[int] = tuple(range(10)),
    processes: int = 2,
    entries: Sequence[str] = LABELS,
    reference: Mapping[str, float] | None = None,
) -> dict[str, list[PointEvaluation]]:
    """One-at-a-time sweeps: for each key, vary it over ``axes[key]`` holding ``point`` fixed.

    Keys in :data:`PLANT_KEYS` alone would only need CEN and DEC, but COO also
    depends on them, so every entry is evaluated.
    """
    flat = [(key, {**dict(point), key: v}) for key, values in axes.items() for v in values]
    evals = evaluate_points(base, [p for _, p in flat], seeds, entries, processes, None, reference)
    out: dict[str, list[PointEvaluation]] = {key: [] for key in axes}
    for (key, _), ev in zip(flat, evals, strict=True):
        out[key].append(ev)
    return out


# ---------------------------------------------------------------- the study's plan
# The calibration notebook's search, step by step: each function is one of its sections.

#: Run length of the search: a resolution choice (T, Np, the lifetime, 1/q and 1/s scale
#: together), so q and s follow from it.
START_STEPS = 50


def start_point(reference: Mapping[str, float] | None = None) -> dict[str, Any]:
    """Return the search's first point: every calibration variable, explicitly.

    ``state_weight`` and ``source_max`` are :func:`physical_start`'s closed forms at
    :data:`START_STEPS` (rounded to 0.1 and 1e-4; Ts = 1 so that ``source_max`` is
    the water per step); the rest are the plainest values, so that the search never
    depends on the current defaults.
    """
    start = physical_start(START_STEPS, reference)
    return {
        "sampling_time": 1.0,
        "horizon": 10,
        "state_weight": round(start["state_weight"], 1),
        "input_weight": 1.0,
        "source_max": round(start["water_per_step"], 4),
        "input_max": None,
        "steps": START_STEPS,
        "bargaining_period": 1,
        "coalition_lifetime": 10,
        "standing_chi": "zero",
        "table_cost": "stage",
        "pairing": "sequential",
    }


def closed_form_check(base: Config, point: Mapping[str, Any]) -> dict[str, float]:
    """CEN and DEC simulated at ``point`` next to their closed forms, and Ts's redundancy.

    Returns
    -------
    dict
        ``cen``, ``dec`` (simulated), ``cen_estimate``, ``dec_estimate`` (closed
        forms), ``cen_ts2`` (CEN at Ts = 2 with ``source_max``/2 and R x 4, the same
        problem in other time units) and ``ts_rel`` (its relative difference from ``cen``).

    """
    c0 = base.replace(**dict(point))
    cen0, dec0 = simulate(c0, "cen").accumulated_cost, simulate(c0, "dec").accumulated_cost
    s0, q0 = c0.source_max, c0.state_weight
    if s0 is None:
        raise ValueError("source_max = None is not allowed: the closed forms need a pump bound")
    c2 = c0.replace(
        sampling_time=2 * c0.sampling_time, source_max=s0 / 2, input_weight=4 * c0.input_weight
    )
    cen2 = simulate(c2, "cen").accumulated_cost
    return {
        "cen": cen0,
        "dec": dec0,
        "cen_estimate": cen_estimate(q0, s0 * c0.sampling_time, c0.steps),
        "dec_estimate": dec_estimate(q0, c0.steps),
        "cen_ts2": cen2,
        "ts_rel": abs(cen2 / cen0 - 1),
    }


def plant_axes(point: Mapping[str, Any], quick: bool = False) -> dict[str, list[Any]]:
    """Stage 1's grid: q x ``source_max`` around ``point`` (+-1 %), every other key fixed."""
    q0, s0 = point["state_weight"], point["source_max"]
    if quick:
        q_axis = [q0 * f for f in (0.99, 1.0)]
        s_axis = [s0 * f for f in (0.99, 1.0)]
    else:
        q_axis = [round(q0 * f, 1) for f in (0.99, 0.995, 1.0, 1.005)]
        s_axis = [round(s0 * f, 5) for f in (0.99, 1.0, 1.01)]
    return {**{k: [v] for k, v in point.items()}, "state_weight": q_axis, "source_max": s_axis}


def coo_axes(quick: bool = False) -> dict[str, list[Any]]:
    """Stage 2's bargaining axes: the horizon, the coalition lifetime, a standing player's chi."""
    if quick:
        return {"horizon": [10, 14], "coalition_lifetime": [6, 10], "standing_chi": ["zero"]}
    return {
        "horizon": [10, 12, 13, 14, 15],
        "coalition_lifetime": [5, 6, 7, 10],
        "standing_chi": ["zero", "index"],
    }


def refine_axes(best: PointEvaluation, quick: bool = False) -> dict[str, list[Any]]:
    """Stage 3's moves around the stage-2 winner: fine q and s, R, a link bound, chi in Table I."""
    q, s = best.overrides["state_weight"], best.overrides["source_max"]
    if quick:
        return {"state_weight": [round(q * 0.998, 1)]}
    return {
        "state_weight": [round(q * f, 1) for f in (0.996, 0.998, 1.002)],
        "source_max": [round(s * f, 5) for f in (0.995, 1.005)],
        "input_weight": [0.1, 10.0],
        "input_max": [0.5],
        "table_cost": ["stage_plus_chi"],
    }


#: The pairing rules compared at the chosen point, in the order the record lists them.
PAIRINGS: tuple[str, ...] = ("random", "imbalance", "sequential")


def compare_pairings(
    base: Config,
    best: PointEvaluation,
    seeds: Sequence[int],
    processes: int = 2,
    reference: Mapping[str, float] | None = None,
) -> list[PointEvaluation]:
    """All four entries at the chosen point under each of :data:`PAIRINGS`."""
    points = [{**best.overrides, "pairing": p} for p in PAIRINGS]
    return evaluate_points(base, points, seeds, LABELS, processes, None, reference)


def sensitivity_axes(best: PointEvaluation, quick: bool = False) -> dict[str, list[Any]]:
    """Return the one-at-a-time moves around the chosen point (:func:`one_at_a_time`)."""
    o = best.overrides
    h, L, q, s = o["horizon"], o["coalition_lifetime"], o["state_weight"], o["source_max"]
    if quick:
        return {"horizon": [h - 1, h + 1]}
    return {
        "state_weight": [round(q * f, 1) for f in (0.98, 0.99, 1.01, 1.02)],
        "source_max": [round(s * f, 5) for f in (0.98, 0.99, 1.01, 1.02)],
        "horizon": [h - 2, h - 1, h + 1, h + 2],
        "coalition_lifetime": [L - 1, L + 1, L + 2],
        "steps": [48, 49, 51, 52],
        "bargaining_period": [2],
    }


def sensitivity_slopes(
    sens: Mapping[str, Sequence[PointEvaluation]], best: PointEvaluation
) -> dict[str, float]:
    """Largest change of any entry's relative error over each variable's sweep."""
    return {
        key: max(abs(e.errors[k] - best.errors[k]) for e in evs for k in LABELS)
        for key, evs in sens.items()
    }


def final_claims(base: Config, overrides: Mapping[str, Any]) -> list[Any]:
    """All seven claims of Sec. V at the chosen point: the six schemes, one shared bank.

    Returns
    -------
    list of coal.study.claims.Claim
        In claim order.

    """
    from coal.study.claims import evaluate_claims

    chosen = base.replace(**dict(overrides))
    bank = ControllerBank(network_from_config(chosen), chosen)
    runs = {}
    for scheme in SCHEMES:
        r = simulate(chosen, scheme, bank=bank)
        runs[r.label] = r
    return list(evaluate_claims(runs))


#: Why each calibrated value was kept (the record's ``reasons``).
REASONS: Mapping[str, str] = MappingProxyType(
    {
        "sampling_time": "redundant: only source_max*Ts, input_max*Ts and R/Ts^2 enter, so Ts = 1",
        "steps": "a resolution choice (T, Np, lifetime, 1/q, 1/s scale together)",
        "state_weight": "DEC ~ 15 q 0.25^2 T = 4.68e4 fixes q T; refined on CEN and DEC",
        "source_max": (
            "CEN/DEC ~ 0.3: the pump needs ~81% of the run to bring in the 4 missing units"
        ),
        "input_weight": "R hardly moves any entry; 1 keeps flows cheap next to q",
        "input_max": "unbounded links: CEN spreads water at once, as the closed form assumes",
        "horizon": (
            "sets how far a merger's benefit outweighs chi; fitted on COO(a) with the claims"
        ),
        "coalition_lifetime": "short enough for the structure to end decentralized at the setpoint",
        "bargaining_period": (
            "bargaining every step; a longer period delays mergers and COO overshoots"
        ),
        "standing_chi": "a merger pays its whole chi12; with 'index' indices (a) and (b) coincide",
        "table_cost": (
            "Table I counts the stage cost of eq. (16); adding chi overshoots COO(a) by far"
        ),
        "pairing": (
            "deterministic: Table I is one reproducible run; random's seed mean is reported too"
        ),
    }
)


def calibration_record(
    *,
    source: str,
    quick: bool,
    kind: Kind,
    reference: Mapping[str, float],
    best: PointEvaluation,
    claims: Sequence[Any],
    pairings: Sequence[PointEvaluation],
    sens: Mapping[str, Sequence[PointEvaluation]],
    stages: tuple[Sequence[PointEvaluation], Sequence[PointEvaluation], Sequence[PointEvaluation]],
    seeds: Sequence[int],
) -> dict[str, Any]:
    """Return the calibration's JSON record (``results/calibration.json``), in its key order.

    ``source`` names what produced it (the notebook); ``stages`` are the plant,
    bargaining and refinement stages; ``claims`` are :func:`final_claims`. The record
    holds no wall time, so that a rerun rewrites the committed file byte for byte (write it
    with :func:`coal.study.precision.stable_json`).
    """
    stage1, stage2, stage3 = stages
    return {
        "source": source,
        "quick": quick,
        "objective": kind,
        "reference": dict(reference),
        "chosen": best.overrides,
        "reasons": {k: REASONS.get(k, "") for k in best.overrides},
        "table": best.table,
        "relative_errors": best.errors,
        "screened_claims": best.claims,
        "claims": {str(c.id): c.passed for c in claims},
        "pairing_comparison": [p.to_dict() for p in pairings],
        "sensitivity": {k: [e.to_dict() for e in v] for k, v in sens.items()},
        "search": {
            "plant_stage": [p.to_dict() for p in stage1],
            "coo_stage": [p.to_dict() for p in stage2],
            "refine_stage": [p.to_dict() for p in stage3],
        },
        "seeds": list(seeds),
    }


# ---------------------------------------------------------------- the notebook's text


def pct(x: float) -> str:
    """Format a relative error as a signed percentage, ``'+0.40%'``."""
    return f"{100 * x:+.2f}%"


def claims_cell(p: PointEvaluation) -> str:
    """Summarise a point's screened claims: ``'hold'`` or ``'fail 5,6'``."""
    return "hold" if p.feasible else "fail " + ",".join(k for k, v in p.claims.items() if not v)


def points_markdown(points: Iterable[PointEvaluation], keys: Sequence[str], kind: Kind) -> str:
    """Markdown table of points: the varied ``keys``, the four errors, the misfit, the claims."""
    head = "| " + " | ".join(keys) + " | CEN | DEC | COO(a) | COO(b) | max | claims |"
    rows = [head, "|" + "---|" * (len(keys) + 6)]
    for p in points:
        cells = [str(p.overrides.get(k)) for k in keys] + [pct(p.errors[k]) for k in LABELS]
        cells += [f"{100 * p.score(kind):.2f}%", claims_cell(p)]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def pairings_markdown(pairings: Iterable[PointEvaluation], kind: Kind) -> str:
    """Markdown table of :func:`compare_pairings`: errors, the seeds' spread, misfit, claims."""
    rows = [
        "| pairing | runs | CEN | DEC | COO(a) | COO(b) | COO(a) std | COO(b) std | max | claims |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for p in pairings:
        cells = [p.overrides["pairing"], str(len(p.seeds))] + [pct(p.errors[k]) for k in LABELS]
        cells += [f"{p.spread[k]:.0f}" for k in ("COO(a)", "COO(b)")]
        cells += [f"{100 * p.score(kind):.2f}%", claims_cell(p)]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def start_markdown(
    start: Mapping[str, float], check: Mapping[str, float], ref: Mapping[str, float]
) -> str:
    """Section 1's result: the closed forms (:func:`physical_start`), :func:`closed_form_check`."""
    return (
        f"Closed forms at T = {START_STEPS}: q = **{start['state_weight']:.1f}**, "
        f"s = source_max·Ts = **{start['water_per_step']:.4f}**, CEN needs "
        f"{start['fill_steps']:.1f} of the {START_STEPS} steps to bring in the missing water.  \n"
        f"Simulated there: CEN = {check['cen']:.0f} ({pct(check['cen'] / ref['CEN'] - 1)}, "
        f"closed form {check['cen_estimate']:.0f}), DEC = {check['dec']:.0f} "
        f"({pct(check['dec'] / ref['DEC'] - 1)}, closed form {check['dec_estimate']:.0f}).  \n"
        f"Ts = 2 with source_max/2 and R×4: CEN = {check['cen_ts2']:.4f} vs {check['cen']:.4f} "
        f"(relative difference {check['ts_rel']:.1e})."
    )


def claims_markdown(claims: Iterable[Any]) -> str:
    """One line per claim of :func:`final_claims`: its id, PASS or FAIL, and its statement."""
    verdict = {True: "PASS", False: "FAIL"}
    return "\n".join(f"- claim {c.id}: **{verdict[c.passed]}**: {c.statement}" for c in claims)


def chosen_markdown(record: Mapping[str, Any], written_to: str | Path, runtime_s: float) -> str:
    """Describe the chosen set and its errors, from a :func:`calibration_record`."""
    return (
        "**Chosen:** "
        + ", ".join(f"`{k}` = {v}" for k, v in record["chosen"].items())
        + "  \n**Errors vs Table I:** "
        + ", ".join(f"{k} {pct(v)}" for k, v in record["relative_errors"].items())
        + f"  \nWritten to `{written_to}` in {runtime_s:.0f} s."
    )


def plant_markdown(best: PointEvaluation) -> str:
    """Describe stage 1's best plant point and its CEN and DEC errors."""
    o = best.overrides
    return (
        f"Best plant point: q = {o['state_weight']}, source_max = {o['source_max']}: "
        f"CEN {pct(best.errors['CEN'])}, DEC {pct(best.errors['DEC'])}."
    )


def slopes_markdown(slopes: Mapping[str, float]) -> str:
    """Describe :func:`sensitivity_slopes` in percentage points."""
    return "Largest change of any entry's error per variable (over its sweep): " + ", ".join(
        f"{k}: {100 * v:.2f} pp" for k, v in slopes.items()
    )
