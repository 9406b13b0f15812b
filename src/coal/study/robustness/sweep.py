"""The sampler of the robustness study: Table I and the claims at every point of a space.

``coal sweep --space config/sweep/laptop.yaml --out points.csv [--points A:B | --chunk I/N]``
(:mod:`coal.study.robustness.commands`) evaluates the points of a
:class:`~coal.study.robustness.space.Space` and gives one row per point, in the
design's order, with the columns of :mod:`coal.study.robustness.points` (which
writes them):

* Table I's accumulated costs (``table_cost`` decides whether chi is
  included); COO is the mean over the space's ``pairing_seeds`` when
  ``pairing: random``, the single run otherwise, as in the main pipeline's
  Table I, with the seeds' spread;
* the relative errors against ``references.yaml``;
* each claim's signed margin, from :mod:`coal.study.claims`; the trajectory
  claims read the runs at the point's ``seed``, CIR is run at that seed only
  (its trajectories are the claim-4 evidence, its costs are not in Table I's
  checked entries);
* ``status``: ``ok``, or the reason the point failed (a ``SolverError`` keeps
  its row, with NaN where nothing could be computed);
* the point's wall and CPU seconds in the batch.

A batch shares, between its points, the import, one
:class:`~coal.simulate.ControllerBank` per distinct MPC data
(:attr:`ControllerBank.MPC_KEYS`; points sharing a bank run consecutively, so
the bank's caches carry over) and every run whose inputs are identical: CEN and
DEC do not depend on the bargaining keys, no run depends on ``table_cost``, and
only random pairing depends on the seed.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from coal.config import Config
from coal.mpc import SolverError
from coal.network import network_from_config
from coal.results import SimulationResult
from coal.simulate import ControllerBank, simulate
from coal.study.robustness.points import CLAIM_IDS, CONFIG_KEYS, ENTRIES, ERRORS
from coal.study.robustness.space import Space, SpaceError

__all__ = [
    "Batch",
    "claim_margins",
    "evaluate_row",
    "parse_selection",
    "run_points",
    "run_sweep",
]

#: Solutions a bank keeps across runs (same player, bit-identical state: no re-solve). CIR
#: after COO, and runs that differ only in lifetime or pairing, revisit COO's states.
SOLUTION_CACHE = 20_000
_HAS_SOLUTION_CACHE = "solution_cache" in inspect.signature(ControllerBank).parameters
#: Keys that a CEN or DEC run never reads (they drive only the bargaining or the report).
_NOT_READ_BY_CEN_DEC = frozenset(Config.keys_read_by("bargaining", "report"))


# ---------------------------------------------------------------- claim margins


def claim_margins(
    results: Mapping[str, SimulationResult], seed_summaries: Mapping[str, dict[str, Any]]
) -> dict[int, float]:
    """Return the signed margin of each claim of Sec. V (positive when it holds), keyed by claim id.

    The claims' own margins (:func:`coal.study.claims.claim_margins`), so that
    the default point's margins are those of ``results/claims.json``.
    """
    from coal.study.claims import claim_margins as margins

    return {int(k): float(v) for k, v in margins(results, seed_summaries).items()}


# ---------------------------------------------------------------- one batch


class Batch:
    """What the points of one batch share: banks, runs, and the published values.

    Parameters
    ----------
    references
        ``references.yaml``: the paper's Table I (read with
        :func:`coal.study.tables.load_references`).
    pairing_seeds
        Seeds averaged at a ``pairing: random`` point.

    """

    def __init__(self, references: str | Path, pairing_seeds: Sequence[int]) -> None:
        from coal.study.tables import load_references

        refs = load_references(references)
        self.paper = {col: refs[label].value for col, (label, _, _) in ENTRIES.items()}
        self.pairing_seeds = tuple(int(s) for s in pairing_seeds)
        self._bank_key: tuple[Any, ...] | None = None
        self._bank: ControllerBank | None = None
        self._runs: dict[tuple[Any, ...], SimulationResult | SolverError] = {}
        self._costs: dict[tuple[Any, ...], tuple[float, float] | SolverError] = {}
        self.n_banks = 0
        self.n_simulations = 0

    @staticmethod
    def bank_key(config: Config) -> tuple[Any, ...]:
        """Return the MPC data that decides whether two points can share a bank."""
        return tuple(getattr(config, k) for k in ControllerBank.MPC_KEYS)

    def bank(self, config: Config) -> ControllerBank:
        """Return the bank for ``config``: the current one if compatible, else a new one."""
        key = self.bank_key(config)
        if self._bank is None or key != self._bank_key:
            network = network_from_config(config)
            if _HAS_SOLUTION_CACHE:  # a state revisited by a later run is not solved again
                self._bank = ControllerBank(network, config, solution_cache=SOLUTION_CACHE)
            else:
                self._bank = ControllerBank(network, config)
            self._bank_key = key
            self.n_banks += 1
        return self._bank

    @staticmethod
    def run_key(config: Config, scheme: str, cost: str | None) -> tuple[Any, ...]:
        """Everything the run reads: two runs with the same key are the same run."""
        d = config.to_dict()
        del d["table_cost"]  # only chooses which of the two accumulated costs is reported
        if scheme in ("cen", "dec"):
            d = {k: v for k, v in d.items() if k not in _NOT_READ_BY_CEN_DEC}
        elif d["pairing"] != "random":
            del d["seed"]  # only random pairing draws from the seed
        return (scheme, cost, *sorted(d.items()))

    def run(self, config: Config, scheme: str, cost: str | None) -> SimulationResult:
        """Return the run of ``scheme`` at ``config``, simulated once per batch.

        The result's ``config`` is ``config``'s (a shared run may have been
        simulated under another ``table_cost`` or lifetime, which it never read).
        """
        key = self.run_key(config, scheme, cost)
        r = self._runs.get(key)
        if r is None:
            try:
                r = simulate(config, scheme, cost, bank=self.bank(config))
                self.n_simulations += 1
            except SolverError as exc:
                r = exc
            self._runs[key] = r
        if isinstance(r, SolverError):
            raise r
        return dataclasses.replace(r, config=config.to_dict())

    def costs(self, config: Config, scheme: str, cost: str | None) -> tuple[float, float]:
        """Return ``(accumulated_cost, accumulated_cost_with_chi)`` of a run (not kept whole)."""
        key = self.run_key(config, scheme, cost)
        c = self._costs.get(key)
        if c is None:
            try:
                r = self.run_uncached(config, scheme, cost)
                c = (r.accumulated_cost, r.accumulated_cost_with_chi)
            except SolverError as exc:
                c = exc
            self._costs[key] = c
        if isinstance(c, SolverError):
            raise c
        return c

    def run_uncached(self, config: Config, scheme: str, cost: str | None) -> SimulationResult:
        """Simulate without keeping the result (a seed that only enters a mean)."""
        key = self.run_key(config, scheme, cost)
        r = self._runs.get(key)
        if isinstance(r, SimulationResult):
            return r
        self.n_simulations += 1
        return simulate(config, scheme, cost, bank=self.bank(config))


def _table(config: Config, stage: float, with_chi: float) -> float:
    return with_chi if config.table_cost == "stage_plus_chi" else stage


def evaluate_row(config: Config, batch: Batch) -> dict[str, Any]:
    """Table I, the errors and the claim margins at one point (no ``point``/``runtime_s``).

    Returns
    -------
    dict
        Column -> value for every column of
        :data:`~coal.study.robustness.points.COLUMNS` but ``point`` and ``runtime_s``.
        A ``SolverError`` gives ``status = 'SolverError: ...'``
        and NaN for what it prevented.

    """
    row: dict[str, Any] = {k: getattr(config, k) for k in CONFIG_KEYS}
    for col in (*ENTRIES, "coo_a_std", "coo_b_std", *ERRORS):
        row[col] = math.nan
    row["max_abs_err"] = math.nan
    row.update({f"claim_{i}": math.nan for i in CLAIM_IDS})
    seeds = batch.pairing_seeds if config.pairing == "random" else (config.seed,)
    try:
        results: dict[str, SimulationResult] = {}
        summaries: dict[str, dict[str, Any]] = {}
        for col, (label, scheme, cost) in ENTRIES.items():
            if cost is None:
                r = batch.run(config, scheme, None)
                results[label] = r
                row[col] = _table(config, r.accumulated_cost, r.accumulated_cost_with_chi)
                continue
            # the run the trajectory claims read (and the figures would show): at `seed`
            results[label] = batch.run(config, scheme, cost)
            stage, with_chi = [], []
            for s in seeds:
                st, wc = batch.costs(config.replace(seed=s), scheme, cost)
                stage.append(st)
                with_chi.append(wc)
            table = np.asarray([_table(config, a, b) for a, b in zip(stage, with_chi, strict=True)])
            row[col] = float(table.mean())
            row[f"{col}_std"] = float(table.std(ddof=1)) if len(seeds) > 1 else 0.0
            # the same record as `coal seeds` (coal.study.seeds.seed_summary) writes
            summaries[label] = {
                "scheme": scheme,
                "cost": cost,
                "seeds": list(seeds),
                "accumulated_cost": stage,
                "accumulated_cost_with_chi": with_chi,
                "table_cost": config.table_cost,
                "mean": row[col],
                "std": row[f"{col}_std"],
            }
        for cost in ("a", "b"):
            results[f"CIR({cost})"] = batch.run(config, "cir", cost)
    except SolverError as exc:
        row["status"] = f"SolverError: {exc}"
        _errors(row, batch)
        return row
    _errors(row, batch)
    margins = claim_margins(results, summaries)
    for i in CLAIM_IDS:
        row[f"claim_{i}"] = float(margins[i])
    row["status"] = "ok"
    return row


def _errors(row: dict[str, Any], batch: Batch) -> None:
    """Relative errors against the paper, from the unrounded costs (rounded when written)."""
    errs = []
    for col, paper in batch.paper.items():
        v = row[col]
        if math.isfinite(v):
            row[f"err_{col}"] = (v - paper) / paper
            errs.append(abs(row[f"err_{col}"]))
    if len(errs) == len(batch.paper):
        row["max_abs_err"] = max(errs)


# ---------------------------------------------------------------- many points


def run_points(
    configs: Mapping[int, Config],
    batch: Batch,
    progress: Callable[[int], None] | None = None,
) -> list[dict[str, Any]]:
    """Evaluate points (index -> config) in one batch; rows come back in index order.

    The points are evaluated grouped by bank (groups in order of their first
    point), so that each bank is built once and its caches serve every point
    that can use them.
    """
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i in sorted(configs):
        groups.setdefault(Batch.bank_key(configs[i]), []).append(i)
    rows: dict[int, dict[str, Any]] = {}
    for indices in groups.values():
        for i in indices:
            t0, c0 = time.perf_counter(), time.process_time()
            row = {"point": i, **evaluate_row(configs[i], batch)}
            row["runtime_s"] = time.perf_counter() - t0
            row["cpu_s"] = time.process_time() - c0  # timings file only: for core-hour estimates
            rows[i] = row
            if progress is not None:
                progress(i)
    return [rows[i] for i in sorted(rows)]


def parse_selection(n_points: int, points: str | None = None, chunk: str | None = None) -> range:
    """Return the indices of ``--points A:B`` (half-open, clipped) or ``--chunk I/N`` (0-based).

    ``--chunk I/N`` splits ``0..n_points-1`` into ``N`` contiguous parts whose
    sizes differ by at most one (``numpy.array_split``'s rule).

    Raises
    ------
    SpaceError
        If the selection is malformed; the message names the option and what is allowed.

    """
    if points is not None and chunk is not None:
        raise SpaceError("--points and --chunk are not allowed together: give one")
    if points is not None:
        a, sep, b = points.partition(":")
        try:
            lo = int(a) if a.strip() else 0
            hi = int(b) if b.strip() else n_points
        except ValueError:
            lo, hi, sep = -1, -1, ""
        if not sep or lo < 0 or hi < lo:
            raise SpaceError(f"--points {points!r} is not allowed: give A:B with 0 <= A <= B")
        return range(min(lo, n_points), min(hi, n_points))
    if chunk is not None:
        i_s, sep, n_s = chunk.partition("/")
        try:
            i, n = int(i_s), int(n_s)
        except ValueError:
            i, n, sep = -1, 0, ""
        if not sep or n < 1 or not 0 <= i < n:
            raise SpaceError(f"--chunk {chunk!r} is not allowed: give I/N with 0 <= I < N")
        base, extra = divmod(n_points, n)
        lo = i * base + min(i, extra)
        return range(lo, lo + base + (1 if i < extra else 0))
    return range(n_points)


def run_sweep(
    space: Space,
    indices: Iterable[int] | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[dict[str, Any]]:
    """Evaluate the space's points ``indices`` (default: all) in one batch; rows in index order."""
    points = space.points()
    chosen = range(len(points)) if indices is None else list(indices)
    base = space.base_config()
    configs = {i: base.replace(**points[i]) for i in chosen}
    return run_points(configs, Batch(space.references, space.pairing_seeds), progress)
