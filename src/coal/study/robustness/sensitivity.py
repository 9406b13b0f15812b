"""Global sensitivity of Table I's errors and the claims' margins (SALib).

Morris screening (mu*, sigma) on a Morris design and Sobol indices (S1, ST) on
a Saltelli design (:func:`indices`). Incomplete Morris trajectories and
Saltelli blocks (a failed point in them) are dropped, and counted.
:func:`influence` ranks the parameters over all outputs.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coal.study.robustness.points import OUTPUTS, Points

__all__ = ["Sensitivity", "indices", "influence", "influence_text"]


@dataclass(frozen=True)
class Sensitivity:
    """Global sensitivity indices of one output.

    Attributes
    ----------
    method
        ``'morris'`` (mu, mu_star, sigma, mu_star_conf) or ``'sobol'`` (S1,
        S1_conf, ST, ST_conf); ``*_conf`` is the half-width of SALib's 95 %
        bootstrap interval.
    output
        The ``points.csv`` column analysed.
    parameters
        Names, in the order of every index list.
    n_groups, n_dropped
        Morris trajectories (or Saltelli blocks) in the design, and those dropped
        because a point in them failed or has no value for this output.
    indices
        Index name -> one value per parameter (empty when nothing was left).
    note
        Why there are no indices, or ``''``.

    """

    method: str
    output: str
    parameters: tuple[str, ...]
    n_groups: int
    n_dropped: int
    indices: dict[str, list[float]] = field(default_factory=dict)
    note: str = ""

    def ranking(self) -> list[tuple[str, float]]:
        """Parameters by decreasing mu* (Morris) or ST (Sobol); empty if none."""
        key = "mu_star" if self.method == "morris" else "ST"
        vals = self.indices.get(key, [])
        pairs = [(p, v) for p, v in zip(self.parameters, vals, strict=True) if math.isfinite(v)]
        return sorted(pairs, key=lambda pv: (-pv[1], pv[0]))


def _complete_groups(y: NDArray[np.float64], ok: NDArray[np.bool_], size: int) -> NDArray[np.bool_]:
    """Per consecutive group of ``size`` rows: no failed point and no NaN in it."""
    good = (ok & np.isfinite(y)).reshape(-1, size)
    return np.asarray(good.all(axis=1))


def indices(
    method: str,
    problem: Mapping[str, Any],
    unit_design: NDArray[np.float64],
    points: Points,
    outputs: Sequence[str] = OUTPUTS,
    *,
    confidence: float,
    seed: int,
    num_levels: int = 4,
    calc_second_order: bool = False,
) -> dict[str, Sensitivity] | None:
    """Global sensitivity indices of every output, or ``None`` if the design has none.

    Parameters
    ----------
    method
        The design's sampling method (``Space.method``): ``'morris'`` gives Morris
        screening, ``'saltelli'`` / ``'sobol_indices'`` Sobol indices; any other
        design (grid, space-filling) supports neither and gives ``None``.
    problem
        SALib problem in unit coordinates (``Space.salib_problem()``).
    unit_design
        The design in the same coordinates, one row per point of ``points``.
    points
        The sweep's rows, aligned with ``unit_design``.
    outputs
        Columns to analyse (default :data:`~coal.study.robustness.points.OUTPUTS`).
    confidence
        Confidence level of SALib's bootstrap intervals.
    seed
        Seed of SALib's bootstrap. Not 0: ``SALib.analyze.sobol`` treats a falsy
        seed as "none" and then draws from NumPy's global state.
    num_levels
        Morris grid levels, as sampled.
    calc_second_order
        Whether the Saltelli design carries the second-order block (``2D + 2``
        rows per sample instead of ``D + 2``).

    Returns
    -------
    dict or None
        Output -> :class:`Sensitivity`.

    """
    # SALib ships no type information
    from SALib.analyze import morris as morris_analyze
    from SALib.analyze import sobol as sobol_analyze

    names = tuple(problem["names"])
    d = len(names)
    if unit_design.shape != (len(points), d):
        raise ValueError(
            f"unit design of shape {unit_design.shape} does not match {len(points)} points "
            f"x {d} parameters"
        )
    if method == "morris":
        size = d + 1
    elif method in ("saltelli", "sobol_indices"):
        size = 2 * d + 2 if calc_second_order else d + 2
    else:
        return None
    if len(points) % size:
        raise ValueError(f"{len(points)} points are not whole {method} groups of {size} rows")
    n_groups = len(points) // size
    out: dict[str, Sensitivity] = {}
    for name in outputs:
        y = points.numeric(name)
        keep_groups = _complete_groups(y, points.ok, size)
        keep = np.repeat(keep_groups, size)
        kept = int(keep_groups.sum())
        common = (method if method == "morris" else "sobol", name, names, n_groups, n_groups - kept)
        if kept < 2:
            out[name] = Sensitivity(*common, note=f"{kept} complete group(s): too few")
            continue
        yk = np.ascontiguousarray(y[keep])
        # SALib raises warnings of its own (pandas, divisions on flat outputs);
        # the flat case is handled below, the rest is not ours to fix.
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            if method == "morris":
                si = morris_analyze.analyze(
                    dict(problem),
                    np.ascontiguousarray(unit_design[keep]),
                    yk,
                    num_resamples=1000,
                    conf_level=confidence,
                    num_levels=num_levels,
                    seed=seed,
                )
                keys = ("mu", "mu_star", "sigma", "mu_star_conf")
            else:
                if np.ptp(yk) == 0:
                    zeros = [0.0] * d
                    idx = {k: zeros for k in ("S1", "S1_conf", "ST", "ST_conf")}
                    out[name] = Sensitivity(*common, indices=idx, note="constant output")
                    continue
                si = sobol_analyze.analyze(
                    dict(problem),
                    yk,
                    calc_second_order=calc_second_order,
                    num_resamples=1000,
                    conf_level=confidence,
                    seed=seed,
                )
                keys = ("S1", "S1_conf", "ST", "ST_conf")
        idx = {k: [float(v) for v in np.asarray(si[k], dtype=float)] for k in keys}
        out[name] = Sensitivity(*common, indices=idx)
    return out


def influence(sens: Mapping[str, Sensitivity] | None) -> list[tuple[str, float]]:
    """Each parameter's influence over all outputs, most influential first.

    Morris: the mean over outputs of mu* / (the output's largest mu*), so that
    every output weighs the same whatever its scale (outputs with no effect at
    all are left out). Sobol: the mean total index ST. Empty without indices.
    """
    if not sens:
        return []
    rows = []
    for s in sens.values():
        if not s.indices:
            continue
        if s.method == "morris":
            mu = np.asarray(s.indices["mu_star"], dtype=float)
            top = float(np.nanmax(mu)) if np.isfinite(mu).any() else 0.0
            if top > 0:
                rows.append(mu / top)
        else:
            rows.append(np.asarray(s.indices["ST"], dtype=float))
    if not rows:
        return []
    names = next(iter(sens.values())).parameters
    score = np.nanmean(np.vstack(rows), axis=0)
    return sorted(zip(names, map(float, score), strict=True), key=lambda t: (-t[1], t[0]))


def influence_text(ranked: Sequence[tuple[str, float]], method: str, top: int = 3) -> str:
    """Name the most and least influential parameters over all outputs, in one sentence."""
    if not ranked:
        return f"The {method} design gives no sensitivity indices."
    measure = "mean share of the largest Morris mu*" if method == "morris" else "mean Sobol ST"
    head = ", ".join(f"{p} ({v:.2f})" for p, v in ranked[:top])
    tail = ", ".join(f"{p} ({v:.2f})" for p, v in ranked[-top:] if (p, v) not in ranked[:top])
    text = f"Over all outputs ({measure}), the most influential parameters are {head}"
    return text + (f"; the least, {tail}." if tail else ".")
