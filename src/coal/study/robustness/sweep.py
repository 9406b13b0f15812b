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

A :class:`Batch` is :class:`coal.study.batch.RunCache`: its points share the import,
one :class:`~coal.bank.ControllerBank` per distinct MPC data (points sharing a
bank run consecutively, so the bank's caches carry over) and every run whose
inputs are identical; Table I at each point is :func:`coal.study.batch.table1_at`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from coal.config import Config
from coal.mpc import SolverError
from coal.results import SimulationResult
from coal.scheme import Scheme
from coal.study.batch import SOLUTION_CACHE, RunCache, seed_record, table1_at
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


class Batch(RunCache):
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

        super().__init__(solution_cache=SOLUTION_CACHE)
        refs = load_references(references)
        self.paper = {col: refs[label].value for col, (label, _, _) in ENTRIES.items()}
        self.pairing_seeds = tuple(int(s) for s in pairing_seeds)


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
    schemes = {col: Scheme.of(scheme, cost) for col, (_, scheme, cost) in ENTRIES.items()}
    try:
        results: dict[str, SimulationResult] = {}
        summaries: dict[str, dict[str, Any]] = {}
        for col, scheme in schemes.items():  # one at a time: a failure keeps the entries before
            entry = table1_at(config, [scheme], batch, batch.pairing_seeds)[scheme]
            results[scheme.label] = entry.run
            values = np.asarray(entry.table(config))
            row[col] = float(values.mean())
            if scheme.coalitional:
                row[f"{col}_std"] = float(values.std(ddof=1)) if len(values) > 1 else 0.0
                # the same record as `coal seeds` (coal.study.seeds.seed_summary) writes
                summaries[scheme.label] = seed_record(config, scheme, entry.seeds, entry.costs)
        for cost in ("a", "b"):
            cir = Scheme("cir", cost)
            results[cir.label] = batch.run(config, cir)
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
