"""The consistent sets, and what they pin down.

* **The consistent set** (:func:`consistent_masks`): the points whose four
  Table I entries are all within :data:`RELATIVE_TOL` of the published
  values, and, separately, within the printed precision (each entry inside the
  interval of values that print as the published three digits); the *near*
  set, within :data:`NEAR_TOL`.
* **Pinning** (:func:`pinning`): whether Table I pins a parameter down, measured
  by how far its distribution inside the consistent set departs from its
  distribution over the rest of the space (Kolmogorov-Smirnov distance for an
  ordered parameter, total-variation distance for an unordered one), with a
  permutation p-value (:func:`coal.study.stats.permutation_test`).
* **Splits** (:func:`split`): the same distance between the points where a
  claim holds and those where it fails.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coal.study.robustness.points import TABLE1_COLUMNS, Points
from coal.study.stats import level_codes, permutation_test, printed_interval
from coal.study.tables import Reference

__all__ = [
    "ALPHA",
    "MIN_SET_SIZE",
    "NEAR_TOL",
    "N_PERMUTATIONS",
    "PINNED_STATISTIC",
    "PRINTED_DIGITS",
    "RELATIVE_TOL",
    "SEED",
    "Pinning",
    "Split",
    "closest_point",
    "consistent_masks",
    "in_intervals",
    "pinning",
    "pinning_text",
    "split",
    "tolerance_intervals",
]

#: The looser consistency tolerance: every Table I entry within 1 % of the paper
#: (the issue's definition; twice the 0.5 % that the calibrated point achieves).
RELATIVE_TOL = 0.01
#: The *near* set: every Table I entry within 5 %. Not a match to Table I, but the
#: readings a replicator would still call close: the calibration's own neighbours miss
#: by this much (one lifetime step moves COO(a) by 1.8 points, Np +1 by 2.4 points, the
#: random-pairing seed spread is 2 %), so a claim that fails here fails within a few
#: steps of the readings that match. The verdicts fall back to it when the 1 % set is
#: smaller than :data:`MIN_SET_SIZE`, and say so.
NEAR_TOL = 0.05
#: Table I prints three significant digits (1.40, 4.68, 1.51, 1.46 · 10⁴).
PRINTED_DIGITS = 3
#: Below this many points the consistent set is too small for a distribution
#: (pinning, splits) or a verdict; the verdict then falls back to the whole space.
MIN_SET_SIZE = 5
#: Pinning: a parameter is *pinned* when its distribution inside the consistent
#: set is at least this far (KS or TV distance) from the rest of the space, i.e.
#: at least half the probability mass is displaced, and the permutation p-value
#: is below :data:`ALPHA`. Significant but smaller: *constrained*; else *free*.
PINNED_STATISTIC = 0.5
#: Significance level of the pinning and split permutation tests. 1 %, because
#: about a dozen parameters are tested at once (a 5 % level would call one of
#: them constrained by chance in every other study).
ALPHA = 0.01
#: Permutations behind each p-value (the smallest attainable p is 1/1000).
N_PERMUTATIONS = 999
#: Seed of the permutation tests and of SALib's bootstrap, so that reruns are
#: byte-identical. Not 0: ``SALib.analyze.sobol`` treats a falsy seed as "none"
#: and then draws from NumPy's global state.
SEED = 20150701


def tolerance_intervals(
    references: Mapping[str, Reference],
) -> dict[str, dict[str, tuple[float, float]]]:
    """Return the accepted interval of each Table I entry, for both tolerances.

    Returns
    -------
    dict
        ``{"within_1pct": ..., "printed": ..., "within_5pct": ...}``, each
        ``{label: (low, high)}`` in cost units, for the labels of
        :data:`TABLE1_COLUMNS`, computed from the published values in ``references``.

    """
    missing = [k for k in TABLE1_COLUMNS if k not in references]
    if missing:
        raise ValueError(f"references lack the Table I entries {', '.join(missing)}")
    return {
        "within_1pct": {
            k: (references[k].value * (1 - RELATIVE_TOL), references[k].value * (1 + RELATIVE_TOL))
            for k in TABLE1_COLUMNS
        },
        "printed": {
            k: printed_interval(references[k].value, PRINTED_DIGITS) for k in TABLE1_COLUMNS
        },
        "within_5pct": {
            k: (references[k].value * (1 - NEAR_TOL), references[k].value * (1 + NEAR_TOL))
            for k in TABLE1_COLUMNS
        },
    }


def in_intervals(points: Points, intervals: Mapping[str, tuple[float, float]]) -> NDArray[np.bool_]:
    """Mask of the successful points whose every Table I cost lies in its interval."""
    mask = points.ok.copy()
    for label, (low, high) in intervals.items():
        x = points.numeric(TABLE1_COLUMNS[label])
        with np.errstate(invalid="ignore"):
            mask &= (x >= low) & (x <= high)
    return mask


def consistent_masks(
    points: Points, references: Mapping[str, Reference]
) -> dict[str, NDArray[np.bool_]]:
    """Return the consistent sets and the near one: ``{"within_1pct": mask, ...}``."""
    return {k: in_intervals(points, iv) for k, iv in tolerance_intervals(references).items()}


@dataclass(frozen=True)
class Pinning:
    """How tightly the consistent set pins one parameter down.

    Attributes
    ----------
    parameter
        The config key.
    ordered
        Numeric levels (KS distance) or unordered text levels (TV distance).
    n_in, n_out
        Points inside the consistent set, and the rest of the space.
    statistic
        KS or TV distance between the parameter's distribution inside the set
        and over the rest of the space, in [0, 1]. Scale-free: unchanged by any
        monotone reparametrisation (log or linear range alike).
    p_value
        Permutation p-value of ``statistic`` (:data:`N_PERMUTATIONS` relabellings).
    verdict
        ``'pinned'``, ``'constrained'``, ``'free'``, or ``'undetermined'`` when the
        set has fewer than :data:`MIN_SET_SIZE` points or everything is in it.
    whole, inside
        Ordered: ``[min, max]`` over the space and over the set. Unordered: level
        -> number of points.
    range_ratio
        Ordered only: the set's range over the space's range (1 = unconstrained).

    """

    parameter: str
    ordered: bool
    n_in: int
    n_out: int
    statistic: float | None
    p_value: float | None
    verdict: str
    whole: Any
    inside: Any
    range_ratio: float | None


def pinning(points: Points, parameter: str, mask: NDArray[np.bool_]) -> Pinning:
    """Compare ``parameter`` inside the set ``mask`` with the rest of the space.

    The rest of the space is every other point of the design, failed ones
    included: the question is where inside the *design* Table I puts the
    parameter, and the design is what the sweep drew from.
    """
    values = points[parameter]
    ordered = points.is_ordered(parameter)
    codes, levels = level_codes(values)
    n_in, n_out = int(mask.sum()), int((~mask).sum())
    if ordered:
        x = values.astype(float)
        whole: Any = [float(x.min()), float(x.max())]
        inside: Any = [float(x[mask].min()), float(x[mask].max())] if n_in else None
        span = whole[1] - whole[0]
        ratio = None if inside is None or span == 0 else (inside[1] - inside[0]) / span
    else:
        whole = {str(lv): int(np.sum(values == lv)) for lv in levels}
        inside = {str(lv): int(np.sum(values[mask] == lv)) for lv in levels}
        ratio = None
    if n_in < MIN_SET_SIZE or n_out == 0 or len(levels) < 2:
        return Pinning(
            parameter, ordered, n_in, n_out, None, None, "undetermined", whole, inside, ratio
        )
    stat, p = permutation_test(
        codes, mask, len(levels), ordered, seed=SEED, n_permutations=N_PERMUTATIONS
    )
    verdict = "free" if p > ALPHA else ("pinned" if stat >= PINNED_STATISTIC else "constrained")
    return Pinning(parameter, ordered, n_in, n_out, stat, p, verdict, whole, inside, ratio)


@dataclass(frozen=True)
class Split:
    """How well one parameter separates the points where a claim holds from those where it fails.

    Attributes
    ----------
    parameter
        The config key.
    statistic, p_value
        KS/TV distance between the parameter's distribution among the holding
        and the failing points, and its permutation p-value. The permutation
        test treats the points as exchangeable; on a Morris design (points of
        one trajectory are neighbours) it is a guide, not an exact level.
    where
        Ordered: ``{"threshold": t, "holds_at_or_below": f1, "holds_above": f2,
        "n_at_or_below": n1, "n_above": n2}`` at the threshold of the largest KS
        gap. Unordered: level -> ``{"n": n, "holds": fraction}``.

    """

    parameter: str
    statistic: float
    p_value: float
    where: dict[str, Any]


def split(points: Points, claim: str, mask: NDArray[np.bool_], parameter: str) -> Split | None:
    """Split claim ``claim``'s holds/fails inside ``mask`` by the levels of ``parameter``.

    Only points where the margin is known are used. Returns ``None`` when the
    claim holds everywhere or nowhere there, or the parameter has one level.
    """
    margin = points.numeric(claim)
    use = mask & np.isfinite(margin)
    holds = margin[use] > 0
    values = points[parameter][use]
    if holds.all() or not holds.any():
        return None
    codes, levels = level_codes(values)
    if len(levels) < 2:
        return None
    ordered = points.is_ordered(parameter)
    stat, p = permutation_test(
        codes, holds, len(levels), ordered, seed=SEED, n_permutations=N_PERMUTATIONS
    )
    where: dict[str, Any]
    if ordered:
        n_levels = len(levels)
        cum_h = np.cumsum(np.bincount(codes[holds], minlength=n_levels)) / holds.sum()
        cum_f = np.cumsum(np.bincount(codes[~holds], minlength=n_levels)) / (~holds).sum()
        k = int(np.argmax(np.abs(cum_h - cum_f)[:-1])) if n_levels > 1 else 0
        low = codes <= k
        where = {
            "threshold": float(levels[k]),
            "n_at_or_below": int(low.sum()),
            "holds_at_or_below": float(holds[low].mean()),
            "n_above": int((~low).sum()),
            "holds_above": float(holds[~low].mean()),
        }
    else:
        where = {
            str(lv): {"n": int(np.sum(codes == i)), "holds": float(holds[codes == i].mean())}
            for i, lv in enumerate(levels)
        }
    return Split(parameter, stat, p, where)


def closest_point(points: Points) -> tuple[int, float] | None:
    """``(point, max_abs_err)`` of the successful point nearest to Table I, or ``None``."""
    err = np.where(points.ok, points.numeric("max_abs_err"), np.nan)
    if not np.isfinite(err).any():
        return None
    i = int(np.nanargmin(err))
    return int(points.numeric("point")[i]), float(err[i])


def pinning_text(
    pins: Sequence[Pinning],
    n_set: int,
    closest: tuple[int, float] | None = None,
    tol: float = RELATIVE_TOL,
) -> str:
    """Say in one sentence what Table I pins down, from :func:`pinning` of every parameter.

    ``pins`` are computed on the set of points within ``tol`` of every Table I entry.
    """
    if n_set < MIN_SET_SIZE:
        near = (
            ""
            if closest is None
            else f" The closest point (point {closest[0]}) is off by"
            f" {100 * closest[1]:.2g} % at most."
        )
        many = {0: "No point reproduces", 1: "Only one point reproduces"}.get(
            n_set, f"Only {n_set} points reproduce"
        )
        return (
            f"{many} Table I within {100 * tol:g} %: too few (fewer than "
            f"{MIN_SET_SIZE}) to tell which parameters Table I pins down.{near}"
        )
    groups = {
        verdict: [p.parameter for p in pins if p.verdict == verdict]
        for verdict in ("pinned", "constrained", "free", "undetermined")
    }
    parts = [
        f"{words} {', '.join(groups[key])}"
        for key, words in (
            ("pinned", "pins down"),
            ("constrained", "constrains"),
            ("free", "leaves free"),
            ("undetermined", "cannot say about"),
        )
        if groups[key]
    ]
    return f"Table I (the {n_set} points within {100 * tol:g} %) " + "; ".join(parts) + "."
