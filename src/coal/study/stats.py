"""Small statistics that the study's analyses share: intervals, distances, permutation tests.

Generic on purpose: every tolerance, confidence level and seed is an argument,
so the caller's module states the value it uses and why (e.g. the robustness
study's thresholds in :mod:`coal.study.robustness.sets`).

* :func:`wilson_interval`: Wilson's score interval of a binomial proportion;
* :func:`printed_interval`: the values that print as a number at a given
  number of significant digits;
* :func:`level_codes`, :func:`distance`, :func:`permutation_test`: the
  Kolmogorov-Smirnov (ordered levels) or total-variation (unordered levels)
  distance between two groups of points, and its permutation p-value;
* :func:`concordance`: a tolerance-weighted Kendall concordance.
"""

from __future__ import annotations

import math
from decimal import Decimal
from statistics import NormalDist
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "concordance",
    "distance",
    "level_codes",
    "permutation_test",
    "printed_interval",
    "wilson_interval",
]


def wilson_interval(successes: int, n: int, confidence: float) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (Wilson 1927).

    Parameters
    ----------
    successes, n
        Successes among ``n`` trials.
    confidence
        Confidence level of the interval, in ``(0, 1)``.

    Returns
    -------
    (low, high)
        ``(nan, nan)`` when ``n == 0``.

    Raises
    ------
    ValueError
        Unless ``0 <= successes <= n`` and ``0 < confidence < 1``.

    """
    if not 0 <= successes <= n or not 0 < confidence < 1:
        raise ValueError(
            f"wilson_interval needs 0 <= successes <= n and 0 < confidence < 1; "
            f"got successes = {successes}, n = {n}, confidence = {confidence}"
        )
    if n == 0:
        return math.nan, math.nan
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # at k = 0 or k = n one end is exactly 0 or 1; rounding must not move it
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def printed_interval(value: float, digits: int) -> tuple[float, float]:
    """Return the values that print as ``value`` at ``digits`` significant digits.

    ``1.40e4`` at 3 digits -> ``(1.395e4, 1.405e4)``: half a unit of the last
    printed digit either side. Both ends are included: at the exact midpoint
    the printed digit depends on the rounding rule, which a paper rarely states.
    """
    exponent = Decimal(repr(float(value))).adjusted()  # exact, unlike floor(log10)
    half = Decimal(5) * Decimal(10) ** (exponent - digits)
    v = Decimal(repr(float(value)))
    return float(v - half), float(v + half)


def level_codes(values: NDArray[Any]) -> tuple[NDArray[np.int64], list[Any]]:
    """Return each value's index among the sorted distinct levels, and the levels.

    Numbers sort before text, so a column mixing both has one order.
    """
    levels = sorted(set(values.tolist()), key=lambda v: (isinstance(v, str), v))
    index = {v: i for i, v in enumerate(levels)}
    return np.array([index[v] for v in values.tolist()], dtype=np.int64), levels


def distance(
    codes: NDArray[np.int64], group: NDArray[np.bool_], n_levels: int, ordered: bool
) -> NDArray[np.float64]:
    """KS (ordered) or total-variation (unordered) distance between the two groups.

    ``group`` may be 2-D (one labelling per row) so that all permutations are
    evaluated at once. KS = max over thresholds of |F_in - F_out|; TV = max over
    all sets of levels, i.e. half the L1 distance; they agree for two levels.
    """
    g = np.atleast_2d(group)
    n_in = g.sum(axis=1, keepdims=True)
    n_out = g.shape[1] - n_in
    if ordered:
        # ECDFs along the sorted values, read at the last point of each tie
        # group: O(n) per labelling, however many distinct levels there are
        order = np.argsort(codes, kind="stable")
        sorted_codes = codes[order]
        last = np.flatnonzero(np.r_[sorted_codes[1:] != sorted_codes[:-1], True])
        gs = g[:, order]
        diff = np.cumsum(gs, axis=1) / n_in - np.cumsum(~gs, axis=1) / n_out
        return np.asarray(np.abs(diff[:, last]).max(axis=1))
    onehot = np.zeros((codes.size, n_levels))
    onehot[np.arange(codes.size), codes] = 1.0
    p_in = (g @ onehot) / n_in
    p_out = ((~g) @ onehot) / n_out
    return np.asarray(0.5 * np.abs(p_in - p_out).sum(axis=1))


def permutation_test(
    codes: NDArray[np.int64],
    group: NDArray[np.bool_],
    n_levels: int,
    ordered: bool,
    *,
    seed: int,
    n_permutations: int,
    tie_tol: float = 1e-12,
) -> tuple[float, float]:
    """Return the :func:`distance` of ``group`` and its permutation p-value.

    Parameters
    ----------
    codes, group, n_levels, ordered
        As for :func:`distance` (``group`` 1-D: the observed labelling).
    seed
        Seed of the relabellings (NumPy's ``default_rng``), so reruns are identical.
    n_permutations
        Random relabellings; the smallest attainable p is ``1 / (n_permutations + 1)``.
    tie_tol
        A permuted distance within this of the observed one counts as at least as
        large (the two differ only by rounding of the same fraction).

    """
    stat = float(distance(codes, group, n_levels, ordered)[0])
    rng = np.random.default_rng(seed)
    perms = np.stack([rng.permutation(group) for _ in range(n_permutations)])
    null = distance(codes, perms, n_levels, ordered)
    # the observed labelling counts as one of the permutations (p is never 0)
    p = (1 + int(np.sum(null >= stat - tie_tol))) / (n_permutations + 1)
    return stat, p


def concordance(x: NDArray[np.float64], y: NDArray[np.float64], eta: float, noise: float) -> float:
    """Tolerance-weighted Kendall concordance of ``y`` with ``x``, in [-1, 1].

    Mean, over the pairs ``(i, j)`` with ``x_i != x_j``, of
    ``sign(x_j - x_i) * w(y_j - y_i)``, where ``w(dy)`` is 0 for
    ``|dy| <= noise``, rises linearly and is ``sign(dy)`` from ``|dy| >= eta``:
    +1 when ``y`` rises with ``x`` by at least ``eta`` in every pair, exactly 0
    when ``y`` is flat to within the noise. Unlike a rank correlation it is
    Lipschitz in ``y`` (constant ``1 / (eta - noise)``), so neither ties broken
    by rounding nor noise around a flat ``y`` decide its sign. 0 if no pair
    differs in ``x``.

    Raises
    ------
    ValueError
        Unless ``0 <= noise < eta``.

    """
    if not 0 <= noise < eta:
        raise ValueError(f"concordance needs 0 <= noise < eta; got noise = {noise}, eta = {eta}")
    sx = np.sign(x[None, :] - x[:, None])
    dy = y[None, :] - y[:, None]
    w = np.sign(dy) * np.clip((np.abs(dy) - noise) / (eta - noise), 0.0, 1.0)
    upper = np.triu(np.ones_like(sx, dtype=bool), k=1) & (sx != 0)
    n = int(upper.sum())
    return float((sx * w)[upper].sum() / n) if n else 0.0
