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

import itertools
import math
import multiprocessing as mp
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from coal.config import Config
from coal.results import SimulationResult
from coal.scheme import Scheme
from coal.simulate import ControllerBank, network_from_config, simulate
from coal.study.claims import evaluate_claims
from coal.study.tables import REFERENCES_PATH, load_references

__all__ = [
    "COO_KEYS",
    "ENTRIES",
    "MIN_GAIN",
    "PAPER_TABLE1",
    "PLANT_KEYS",
    "SCREENED_CLAIMS",
    "PointEvaluation",
    "SearchResult",
    "cen_estimate",
    "dec_estimate",
    "evaluate_point",
    "evaluate_points",
    "grid",
    "objective",
    "physical_start",
    "rank_key",
    "refine",
    "relative_errors",
    "sensitivity",
    "staged_search",
]

#: Table I, Fele, Maestre & Camacho, ACC 2015, as references.yaml records it.
PAPER_TABLE1: Mapping[str, float] = {
    label: ref.value for label, ref in load_references(REFERENCES_PATH).items()
}
ENTRIES: tuple[str, ...] = tuple(PAPER_TABLE1)
#: Keys that change CEN and DEC (the plant and every player's QP).
PLANT_KEYS: tuple[str, ...] = (
    "sampling_time",
    "horizon",
    "state_weight",
    "input_weight",
    "source_max",
    "input_max",
    "steps",
)
#: Keys that change only the coalitional schemes.
COO_KEYS: tuple[str, ...] = (
    "bargaining_period",
    "coalition_lifetime",
    "standing_chi",
    "table_cost",
    "pairing",
)
#: Claims checked on every candidate: all but claim 4, which needs CIR runs
#: (CIR's trajectories equal COO's, which claim 4 itself checks on the final runs).
SCREENED_CLAIMS: tuple[int, ...] = (1, 2, 3, 5, 6, 7)
#: Smallest objective gain that refinement accepts: 0.1 percentage point, a
#: fraction of the +-0.36% rounding of Table I's 3 significant digits.
MIN_GAIN = 1e-3
Kind = Literal["max", "rms"]


def relative_errors(
    table: Mapping[str, float], reference: Mapping[str, float] = PAPER_TABLE1
) -> dict[str, float]:
    """Signed relative error ``(table - reference) / reference`` of every entry in ``table``.

    Raises
    ------
    KeyError
        If ``table`` has an entry that ``reference`` lacks.

    """
    return {k: (float(v) - reference[k]) / reference[k] for k, v in table.items()}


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
    reference: Mapping[str, float] = PAPER_TABLE1,
    grid_size: int = 4,
    gap: float = 0.25,
) -> dict[str, float]:
    """``q`` and ``s`` that make the two closed forms hit Table I's DEC and CEN/DEC.

    Returns
    -------
    dict
        ``state_weight`` (q), ``water_per_step`` (s, to be split into
        ``source_max * sampling_time``), ``fill_steps`` (``M gap / s``, the
        steps CEN needs to bring in the missing water) and ``cen_over_dec``.

    """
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
    entries: Sequence[str] = ENTRIES,
    reference: Mapping[str, float] = PAPER_TABLE1,
) -> PointEvaluation:
    """Simulate the requested Table I ``entries`` at ``base`` with ``overrides``.

    One :class:`~coal.simulate.ControllerBank` serves every scheme and seed, so
    each distinct player's QP is compiled once. COO entries use every seed in
    ``seeds`` when ``pairing == 'random'`` and the config's own seed otherwise.
    """
    config = base.replace(**dict(overrides))
    bank = ControllerBank(network_from_config(config), config)
    run_seeds = tuple(seeds) if config.pairing == "random" else (config.seed,)
    if not run_seeds:
        raise ValueError("random pairing needs at least one seed")
    table: dict[str, float] = {}
    spread: dict[str, float] = {}
    per_seed: dict[str, list[float]] = {}
    extras: dict[str, float] = {}
    figure_runs: dict[str, SimulationResult] = {}
    for entry in entries:
        scheme = Scheme.parse(entry)
        if not scheme.coalitional:
            r = simulate(config, scheme, bank=bank)
            values = [r.table_cost]
            figure_runs[entry] = r
        else:
            values, links, stage, with_chi = [], [], [], []
            for s in run_seeds:
                r = simulate(config.replace(seed=s), scheme, bank=bank)
                figure_runs.setdefault(entry, r)
                values.append(r.table_cost)
                links.append(float(r.n_enabled_links.mean()))
                stage.append(r.accumulated_cost)
                with_chi.append(r.accumulated_cost_with_chi)
            extras[f"{entry} links"] = float(np.mean(links))
            extras[f"{entry} stage"] = float(np.mean(stage))
            extras[f"{entry} with_chi"] = float(np.mean(with_chi))
        per_seed[entry] = [float(v) for v in values]
        table[entry] = float(np.mean(values))
        spread[entry] = float(np.std(values, ddof=1)) if len(values) > 1 else 0.0
    screened: dict[str, bool] = {}
    if set(ENTRIES) <= set(figure_runs):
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


def _evaluate_task(
    args: tuple[dict[str, Any], dict[str, Any], tuple[int, ...], tuple[str, ...]],
) -> PointEvaluation:
    base, overrides, seeds, entries = args
    return evaluate_point(Config(**base), overrides, seeds, entries)


def evaluate_points(
    base: Config,
    points: Sequence[Mapping[str, Any]],
    seeds: Sequence[int] = tuple(range(10)),
    entries: Sequence[str] = ENTRIES,
    processes: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> list[PointEvaluation]:
    """:func:`evaluate_point` at every point, in order, on up to ``processes`` workers.

    Workers are spawned (not forked: the parent may hold solver threads) and
    each evaluates whole points, so a point's compiled controllers are shared by
    its schemes and seeds. ``processes`` is capped at 2, the cores available.
    """
    tasks = [(base.to_dict(), dict(p), tuple(seeds), tuple(entries)) for p in points]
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
    stage1 = evaluate_points(base, plant_points, seeds, ("CEN", "DEC"), processes, report("plant"))
    ranked = sorted(stage1, key=lambda p: p.score(kind))[: max(top_k, 1)]
    coo_points = [{**p.overrides, **c} for p in ranked for c in grid(**coo_axes)]
    stage2 = evaluate_points(base, coo_points, seeds, ENTRIES, processes, report("coo"))
    best = min(stage2, key=lambda p: rank_key(p, kind))
    stage3: list[PointEvaluation] = []
    if refine_axes:
        best, stage3 = refine(base, best, refine_axes, seeds, kind, processes, report("refine"))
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
        trial = evaluate_points(base, cands, seeds, ENTRIES, processes, progress)
        evaluated.extend(trial)
        winner = min(trial, key=lambda p: rank_key(p, kind))
        (f_w, s_w), (f_b, s_b) = rank_key(winner, kind), rank_key(best, kind)
        if f_w < f_b or (f_w == f_b and s_w < s_b - min_gain):
            best = winner
    return best, evaluated


def sensitivity(
    base: Config,
    point: Mapping[str, Any],
    axes: Mapping[str, Sequence[Any]],
    seeds: Sequence[int] = tuple(range(10)),
    processes: int = 2,
    entries: Sequence[str] = ENTRIES,
) -> dict[str, list[PointEvaluation]]:
    """One-at-a-time sweeps: for each key, vary it over ``axes[key]`` holding ``point`` fixed.

    Keys in :data:`PLANT_KEYS` alone would only need CEN and DEC, but COO also
    depends on them, so every entry is evaluated.
    """
    flat = [(key, {**dict(point), key: v}) for key, values in axes.items() for v in values]
    evals = evaluate_points(base, [p for _, p in flat], seeds, entries, processes)
    out: dict[str, list[PointEvaluation]] = {key: [] for key in axes}
    for (key, _), ev in zip(flat, evals, strict=True):
        out[key].append(ev)
    return out
