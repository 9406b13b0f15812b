"""The verdict on each claim of Sec. V, and the numbers it rests on.

* **Claim robustness** (:func:`claim_fraction`): the fraction of points where a
  claim's margin is positive, with a 95 % Wilson score interval
  (:func:`coal.study.stats.wilson_interval`); points whose run failed are
  counted separately, never dropped.
* **The verdict** (:func:`verdicts`, :func:`verdict_text`): a sentence per
  claim, computed from those fractions, the splits of :mod:`.sets` and the
  sensitivity indices of :mod:`.sensitivity`, with the thresholds named below.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coal.study.robustness.points import CLAIMS, Points
from coal.study.robustness.sensitivity import Sensitivity
from coal.study.robustness.sets import ALPHA, MIN_SET_SIZE, Split, split
from coal.study.stats import wilson_interval

__all__ = [
    "CONFIDENCE",
    "REFUTED_UPPER",
    "ROBUST_LOWER",
    "ClaimFraction",
    "ClaimVerdict",
    "claim_fraction",
    "fmt_level",
    "level_name",
    "pct",
    "verdict_text",
    "verdicts",
]

#: Confidence level of every interval (Wilson, SALib's bootstrap).
CONFIDENCE = 0.95
#: A claim is *robust* when the Wilson lower bound of the fraction of the
#: consistent set on which it holds is at least this: with 95 % confidence it
#: holds on four points in five of the parameter sets that reproduce Table I.
#: Four in five, not "all": a continuous margin near 0 at a few points on the
#: edge of the set is not a refutation. It needs >= 16 points that all hold.
ROBUST_LOWER = 0.8
#: A claim is *refuted* when even the Wilson upper bound is at most this: with
#: 95 % confidence it holds on at most one point in five of the consistent set.
#: It *depends on an unstated choice* when the whole interval lies strictly
#: between this and :data:`ROBUST_LOWER`: it holds on a fifth or more of the set
#: and fails on a fifth or more, both with 95 % confidence. An interval that
#: straddles either threshold is *inconclusive*: the sweep is too small to say.
REFUTED_UPPER = 0.2


@dataclass(frozen=True)
class ClaimFraction:
    """On how many points of a set one claim holds.

    Attributes
    ----------
    claim
        The margin column, ``'claim_1'`` ... ``'claim_7'``.
    n_points
        Points in the set, failed ones included.
    n_failed
        Points whose run failed (``status != 'ok'``): no verdict.
    n_missing
        Successful points whose margin is nevertheless missing (NaN): no verdict.
    n_evaluated
        ``n_points - n_failed - n_missing``: the denominator of ``fraction``.
    n_holds
        Points where the margin is > 0.
    fraction, low, high
        ``n_holds / n_evaluated`` and its Wilson interval (NaN if none evaluated).
    bound_low, bound_high
        The fraction over *all* points of the set if every unevaluated point
        failed the claim, or held it: what the failures could change at most.

    """

    claim: str
    n_points: int
    n_failed: int
    n_missing: int
    n_evaluated: int
    n_holds: int
    fraction: float
    low: float
    high: float
    bound_low: float
    bound_high: float


def claim_fraction(
    points: Points, claim: str, mask: NDArray[np.bool_] | None = None
) -> ClaimFraction:
    """Fraction of the points in ``mask`` (default: all) where ``claim`` holds, margin > 0."""
    mask = np.ones(len(points), dtype=bool) if mask is None else mask
    margin = points.numeric(claim)[mask]
    ok = points.ok[mask]
    known = ok & np.isfinite(margin)
    n = int(mask.sum())
    n_eval = int(known.sum())
    holds = int(np.sum(margin[known] > 0))
    low, high = wilson_interval(holds, n_eval, CONFIDENCE)
    unknown = n - n_eval
    return ClaimFraction(
        claim=claim,
        n_points=n,
        n_failed=int((~ok).sum()),
        n_missing=int((ok & ~np.isfinite(margin)).sum()),
        n_evaluated=n_eval,
        n_holds=holds,
        fraction=holds / n_eval if n_eval else math.nan,
        low=low,
        high=high,
        bound_low=holds / n if n else math.nan,
        bound_high=(holds + unknown) / n if n else math.nan,
    )


@dataclass(frozen=True)
class ClaimVerdict:
    """The verdict on one claim, and what it rests on.

    Attributes
    ----------
    claim
        ``'claim_1'`` ... ``'claim_7'``.
    statement
        The paper's claim in words (from ``results/claims.json``), or ``''``.
    category
        Where the Wilson interval of the share lies: ``'robust'`` (at or above
        :data:`ROBUST_LOWER`), ``'refuted'`` (at or below :data:`REFUTED_UPPER`),
        ``'depends'`` (on an unstated choice: strictly between the two),
        ``'inconclusive'`` (it straddles a threshold), or ``'no data'``.
    basis
        The set the verdict is computed on: the 1 % consistent set, or the whole
        space when that set has fewer than :data:`MIN_SET_SIZE` evaluated points.
    fraction
        The :class:`ClaimFraction` on ``basis``.
    driver
        ``(parameter, index)``: the largest Morris mu* or Sobol ST of the claim's
        margin, or ``None`` without a sensitivity design.
    split
        The parameter that best separates holds from fails on ``basis``
        (largest significant KS/TV distance), or ``None``.
    sentence
        The verdict in words.

    """

    claim: str
    statement: str
    category: str
    basis: str
    fraction: ClaimFraction
    driver: tuple[str, float] | None
    split: Split | None
    sentence: str


def _category(f: ClaimFraction) -> str:
    if f.n_evaluated == 0:
        return "no data"
    if f.low >= ROBUST_LOWER:
        return "robust"
    if f.high <= REFUTED_UPPER:
        return "refuted"
    if f.low > REFUTED_UPPER and f.high < ROBUST_LOWER:
        return "depends"
    return "inconclusive"


def pct(x: float) -> str:
    """Return a fraction as a whole percentage."""
    return f"{100 * x:.0f} %"


def fmt_level(x: float) -> str:
    """Return a numeric level at 4 significant digits."""
    return f"{x:.4g}"


def _split_words(s: Split) -> str:
    w = s.where
    if "threshold" in w:
        t = fmt_level(w["threshold"])
        return (
            f"it holds on {pct(w['holds_at_or_below'])} of the points with {s.parameter} <= {t} "
            f"(n = {w['n_at_or_below']}) and on {pct(w['holds_above'])} above (n = {w['n_above']})"
        )
    parts = [
        f"{pct(v['holds'])} of the points with {s.parameter} = {level_name(lv)} (n = {v['n']})"
        for lv, v in w.items()
    ]
    return "it holds on " + ", on ".join(parts)


def verdicts(
    points: Points,
    consistent: NDArray[np.bool_],
    parameters: Sequence[str],
    sens: Mapping[str, Sensitivity] | None,
    statements: Mapping[str, str] | None = None,
    near: NDArray[np.bool_] | None = None,
) -> list[ClaimVerdict]:
    """Return the verdict on each claim, computed on the consistent set ``consistent``.

    Parameters
    ----------
    points
        The sweep's rows.
    consistent
        The consistent set (normally the 1 % one).
    parameters
        The parameters that may explain a split (the design's varying ones).
    sens
        :func:`sensitivity` output, or ``None``.
    statements
        Claim column -> the paper's claim in words.
    near
        The near set (Table I within :data:`NEAR_TOL`), used when the consistent
        set has fewer than :data:`MIN_SET_SIZE` points; then the whole space.

    """
    statements = statements or {}
    out = []
    for claim in CLAIMS:
        f_set = claim_fraction(points, claim, consistent)
        f_near = claim_fraction(points, claim, near) if near is not None else None
        if f_set.n_evaluated >= MIN_SET_SIZE:
            basis, frac, mask = "1 % consistent set", f_set, consistent
        elif f_near is not None and near is not None and f_near.n_evaluated >= MIN_SET_SIZE:
            basis, frac, mask = "near set (Table I within 5 %)", f_near, near
        else:
            everywhere = np.ones(len(points), dtype=bool)
            basis, frac, mask = "whole space", claim_fraction(points, claim), everywhere
        category = _category(frac)
        ranking = sens[claim].ranking() if sens is not None and claim in sens else []
        driver = ranking[0] if ranking and ranking[0][1] > 0 else None  # 0: margin constant
        splits = [s for p in parameters if (s := split(points, claim, mask, p)) is not None]
        significant = [s for s in splits if s.p_value <= ALPHA]
        best = max(significant, key=lambda s: (s.statistic, -s.p_value), default=None)
        out.append(
            ClaimVerdict(
                claim=claim,
                statement=statements.get(claim, ""),
                category=category,
                basis=basis,
                fraction=frac,
                driver=driver,
                split=best,
                sentence=verdict_text(claim, category, basis, frac, driver, best, statements),
            )
        )
    return out


def verdict_text(
    claim: str,
    category: str,
    basis: str,
    frac: ClaimFraction,
    driver: tuple[str, float] | None,
    best: Split | None,
    statements: Mapping[str, str] | None = None,
) -> str:
    """One sentence (or two) stating a claim's verdict from its numbers."""
    number = claim.split("_")[1]
    what = f"Claim {number}"
    if statements and statements.get(claim):
        what += f" ({statements[claim].rstrip('.')})"
    if category == "no data":
        return f"{what}: no point of the {basis} has a margin for it."
    share = (
        f"holds on {frac.n_holds} of {frac.n_evaluated} points of the {basis} "
        f"({pct(frac.fraction)}; 95 % interval {pct(frac.low)} to {pct(frac.high)})"
    )
    if frac.n_failed or frac.n_missing:
        share += f"; {frac.n_failed + frac.n_missing} point(s) without a verdict are not counted"
    head = {
        "robust": "is robust",
        "refuted": "does not survive",
        "depends": "depends on an unstated choice",
        "inconclusive": "is inconclusive",
    }[category]
    text = f"{what} {head}: it {share}."
    if category == "inconclusive":
        text += (
            f" Too few points to place the 95 % interval on one side of "
            f"{pct(ROBUST_LOWER)} or {pct(REFUTED_UPPER)}."
        )
    if category == "robust":
        return text
    if best is not None:
        text += f" The choice that decides it is {best.parameter}: {_split_words(best)}."
    if driver is not None and (best is None or driver[0] != best.parameter):
        text += f" Its margin is most sensitive to {driver[0]}."
    return text


def level_name(v: Any) -> str:
    """Return a level as the summary prints it: an unbounded (empty) one as ``none``."""
    return "none" if v in ("", "None", "null") else str(v)
