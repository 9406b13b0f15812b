"""Which of the paper's conclusions survive: analysis of a parameter sweep.

The sweep (:mod:`coal.study.sweep`) evaluates the four Table I entries and
the seven claim margins of Sec. V at every point of a design over the
parameters that the paper leaves unstated, and writes one row per point to
``points.csv``. This module turns those rows into the robustness study's
answers; the notebook ``notebooks/robustness.ipynb`` only calls it.

* **The consistent set** (:func:`consistent_masks`): the points whose four
  Table I entries are all within :data:`RELATIVE_TOL` of the published
  values, and, separately, within the printed precision (each entry inside the
  interval of values that print as the published three digits).
* **Pinning** (:func:`pinning`): whether Table I pins a parameter down, measured
  by how far its distribution inside the consistent set departs from its
  distribution over the rest of the space (Kolmogorov-Smirnov distance for an
  ordered parameter, total-variation distance for an unordered one), with a
  permutation p-value.
* **Claim robustness** (:func:`claim_fraction`): the fraction of points where a
  claim's margin is positive, with a 95 % Wilson score interval; points whose
  run failed are counted separately, never dropped.
* **Sensitivity** (:func:`sensitivity`): SALib's Morris screening (mu*, sigma)
  on a Morris design and Sobol indices (S1, ST) on a Saltelli design, for the
  Table I errors and the claim margins. Incomplete Morris trajectories and
  Saltelli blocks (a failed point in them) are dropped, and counted.
* **The verdict** (:func:`verdicts`, :func:`verdict_text`): a sentence per
  claim, computed from the numbers above with the thresholds named below.

:func:`build_summary` gathers all of it into one plain record, written by
:func:`write_summary` as JSON (12 significant digits, byte-stable) and Markdown.
"""

from __future__ import annotations

import csv
import io
import json
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from decimal import Decimal
from pathlib import Path
from statistics import NormalDist
from typing import Any, Protocol

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from coal.results import atomic_write_bytes, atomic_write_text
from coal.study.precision import rounded
from coal.study.tables import Reference

__all__ = [
    "ALPHA",
    "CLAIMS",
    "CONFIDENCE",
    "ERRORS",
    "MIN_SET_SIZE",
    "N_PERMUTATIONS",
    "OUTPUTS",
    "PINNED_STATISTIC",
    "PRINTED_DIGITS",
    "README_END",
    "README_START",
    "REFUTED_UPPER",
    "RELATIVE_TOL",
    "ROBUST_LOWER",
    "SEED",
    "TABLE1_COLUMNS",
    "ClaimFraction",
    "ClaimVerdict",
    "Pinning",
    "Points",
    "Sensitivity",
    "Split",
    "analyse",
    "build_summary",
    "check_aligned",
    "claim_fraction",
    "closest_point",
    "consistent_masks",
    "in_intervals",
    "influence",
    "influence_text",
    "load_statements",
    "pinning",
    "pinning_text",
    "plot_claims",
    "plot_consistent_set",
    "plot_sensitivity",
    "printed_interval",
    "read_points",
    "save_png",
    "sensitivity",
    "split",
    "summary_markdown",
    "tolerance_intervals",
    "verdict_text",
    "verdicts",
    "wilson_interval",
    "write_summary",
]

# ---- thresholds ----------------------------------------------------------------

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

# ---- the columns of points.csv ------------------------------------------------------

#: Table I label -> cost column of ``points.csv``.
TABLE1_COLUMNS: dict[str, str] = {"CEN": "cen", "DEC": "dec", "COO(a)": "coo_a", "COO(b)": "coo_b"}
#: The relative errors of the Table I entries, ``(reproduced - paper) / paper``.
ERRORS: tuple[str, ...] = ("err_cen", "err_dec", "err_coo_a", "err_coo_b")
#: The claim margins (> 0: the claim holds).
CLAIMS: tuple[str, ...] = tuple(f"claim_{i}" for i in range(1, 8))
#: The outputs of the sensitivity analysis. The *signed* errors: an affine image
#: of the cost itself, so their indices are the Table I entry's own (Sobol
#: indices are invariant under affine maps; Morris mu* is divided by the paper's
#: value, which makes the four comparable). |err| would fold each output at the
#: paper's value and show that kink as spurious nonlinearity (sigma) and
#: interaction. ``max_abs_err`` is added because it defines the consistent set.
OUTPUTS: tuple[str, ...] = (*ERRORS, "max_abs_err", *CLAIMS)
#: Every non-parameter column (the rest of ``points.csv`` are config keys).
_RESULT_COLUMNS = frozenset(
    {"point", "status", "runtime_s", *TABLE1_COLUMNS.values(), "coo_a_std", "coo_b_std", *OUTPUTS}
)
_OK = "ok"
#: Markers between which the README carries the generated summary (laptop preset).
README_START = "<!-- robustness:start -->"
README_END = "<!-- robustness:end -->"


# ---- reading points.csv ------------------------------------------------------------


@dataclass(frozen=True)
class Points:
    """The rows of a sweep's ``points.csv``, by column.

    Attributes
    ----------
    columns
        Column names in file order.
    data
        Column -> array with one entry per point, in design order. A column
        whose every entry reads as a number is ``float64`` (an empty cell is
        NaN); any other column holds the text of its cells.

    """

    columns: tuple[str, ...]
    data: Mapping[str, NDArray[Any]]

    def __len__(self) -> int:
        """Return the number of points."""
        return len(self.data[self.columns[0]]) if self.columns else 0

    def __getitem__(self, column: str) -> NDArray[Any]:
        """Return one column; a ``KeyError`` names the column and the ones present."""
        if column not in self.data:
            raise KeyError(f"points have no column {column!r}; columns: {', '.join(self.columns)}")
        return self.data[column]

    @property
    def ok(self) -> NDArray[np.bool_]:
        """Boolean mask of the points whose run succeeded (``status == 'ok'``)."""
        return np.asarray(self["status"] == _OK, dtype=bool)

    @property
    def config_keys(self) -> tuple[str, ...]:
        """The config-key columns, in file order."""
        return tuple(c for c in self.columns if c not in _RESULT_COLUMNS)

    def numeric(self, column: str) -> NDArray[np.float64]:
        """Return a numeric column as floats; ``ValueError`` if it holds text."""
        col = self[column]
        if col.dtype != np.float64:
            raise ValueError(f"column {column!r} is not numeric: e.g. {col[0]!r}")
        return col

    def is_ordered(self, column: str) -> bool:
        """Whether a column is numeric (ordered levels) rather than categorical text."""
        return bool(self[column].dtype == np.float64)

    @classmethod
    def from_rows(cls, rows: Sequence[Mapping[str, Any]]) -> Points:
        """Build from dicts (one per point), as :func:`read_points` does from text."""
        if not rows:
            raise ValueError("no points")
        columns = tuple(rows[0])
        text = {c: ["" if r.get(c) is None else str(r[c]) for r in rows] for c in columns}
        return cls(columns, {c: _column(c, v) for c, v in text.items()})


def _column(name: str, cells: Sequence[str]) -> NDArray[Any]:
    # An output column is always numeric (an empty cell: no value, a failed
    # run); a config column is numeric only when every cell is a number, so that
    # e.g. input_max = "" (unbounded) stays a level of its own, not NaN.
    if name in _RESULT_COLUMNS and name != "status":
        return np.array([float(c) if c.strip() else np.nan for c in cells], dtype=np.float64)
    try:
        return np.array([float(c) for c in cells], dtype=np.float64)
    except ValueError:
        return np.array(list(cells), dtype=object)


def read_points(path: str | Path) -> Points:
    """Read a sweep's ``points.csv``.

    Raises
    ------
    ValueError
        If the file has no rows, lacks a ``point``, ``status`` or output column,
        or its ``point`` column is not ``0, 1, ..., n-1`` (the design order that
        the sensitivity analysis relies on).

    """
    with Path(path).open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{path}: no points")
    pts = Points.from_rows(rows)
    missing = [
        c for c in ("point", "status", *TABLE1_COLUMNS.values(), *OUTPUTS) if c not in rows[0]
    ]
    if missing:
        raise ValueError(f"{path}: missing columns {', '.join(missing)}")
    if not np.array_equal(pts.numeric("point"), np.arange(len(pts))):
        raise ValueError(f"{path}: column 'point' must be 0, 1, ..., {len(pts) - 1} in order")
    return pts


# ---- the consistent set ----------------------------------------------------------


def printed_interval(value: float, digits: int = PRINTED_DIGITS) -> tuple[float, float]:
    """Return the values that print as ``value`` at ``digits`` significant digits.

    ``1.40e4`` -> ``(1.395e4, 1.405e4)``: half a unit of the last printed digit
    either side. Both ends are included: at the exact midpoint the printed digit
    depends on the rounding rule, which the paper does not state.
    """
    exponent = Decimal(repr(float(value))).adjusted()  # exact, unlike floor(log10)
    half = Decimal(5) * Decimal(10) ** (exponent - digits)
    v = Decimal(repr(float(value)))
    return float(v - half), float(v + half)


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
        "printed": {k: printed_interval(references[k].value) for k in TABLE1_COLUMNS},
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


# ---- distances between distributions, with permutation p-values ------------------


def _codes(values: NDArray[Any]) -> tuple[NDArray[np.int64], list[Any]]:
    levels = sorted(set(values.tolist()), key=lambda v: (isinstance(v, str), v))
    index = {v: i for i, v in enumerate(levels)}
    return np.array([index[v] for v in values.tolist()], dtype=np.int64), levels


def _distance(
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


def _permutation_test(
    codes: NDArray[np.int64], group: NDArray[np.bool_], n_levels: int, ordered: bool, seed: int
) -> tuple[float, float]:
    stat = float(_distance(codes, group, n_levels, ordered)[0])
    rng = np.random.default_rng(seed)
    perms = np.stack([rng.permutation(group) for _ in range(N_PERMUTATIONS)])
    null = _distance(codes, perms, n_levels, ordered)
    # the observed labelling counts as one of the permutations (p is never 0)
    p = (1 + int(np.sum(null >= stat - 1e-12))) / (N_PERMUTATIONS + 1)
    return stat, p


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
    codes, levels = _codes(values)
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
    stat, p = _permutation_test(codes, mask, len(levels), ordered, SEED)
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
    codes, levels = _codes(values)
    if len(levels) < 2:
        return None
    ordered = points.is_ordered(parameter)
    stat, p = _permutation_test(codes, holds, len(levels), ordered, SEED)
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


# ---- claim robustness ---------------------------------------------------------------


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (Wilson 1927).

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
    low, high = wilson_interval(holds, n_eval)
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


# ---- sensitivity (SALib) -----------------------------------------------------------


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


def sensitivity(
    method: str,
    problem: Mapping[str, Any],
    unit_design: NDArray[np.float64],
    points: Points,
    outputs: Sequence[str] = OUTPUTS,
    *,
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
        Columns to analyse (default :data:`OUTPUTS`).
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
                    conf_level=CONFIDENCE,
                    num_levels=num_levels,
                    seed=SEED,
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
                    conf_level=CONFIDENCE,
                    seed=SEED,
                )
                keys = ("S1", "S1_conf", "ST", "ST_conf")
        idx = {k: [float(v) for v in np.asarray(si[k], dtype=float)] for k in keys}
        out[name] = Sensitivity(*common, indices=idx)
    return out


# ---- the verdict --------------------------------------------------------------------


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


def _pct(x: float) -> str:
    return f"{100 * x:.0f} %"


def _fmt_level(x: float) -> str:
    return f"{x:.4g}"


def _split_words(s: Split) -> str:
    w = s.where
    if "threshold" in w:
        t = _fmt_level(w["threshold"])
        return (
            f"it holds on {_pct(w['holds_at_or_below'])} of the points with {s.parameter} <= {t} "
            f"(n = {w['n_at_or_below']}) and on {_pct(w['holds_above'])} above (n = {w['n_above']})"
        )
    parts = [
        f"{_pct(v['holds'])} of the points with {s.parameter} = {_level_name(lv)} (n = {v['n']})"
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
        f"({_pct(frac.fraction)}; 95 % interval {_pct(frac.low)} to {_pct(frac.high)})"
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
            f"{_pct(ROBUST_LOWER)} or {_pct(REFUTED_UPPER)}."
        )
    if category == "robust":
        return text
    if best is not None:
        text += f" The choice that decides it is {best.parameter}: {_split_words(best)}."
    if driver is not None and (best is None or driver[0] != best.parameter):
        text += f" Its margin is most sensitive to {driver[0]}."
    return text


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
            else f" The closest point (point {closest[0]}) misses by {100 * closest[1]:.2g} %."
        )
        many = "No point reproduces" if n_set == 0 else f"Only {n_set} point(s) reproduce"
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


def influence_text(ranked: Sequence[tuple[str, float]], method: str, top: int = 3) -> str:
    """Name the most and least influential parameters over all outputs, in one sentence."""
    if not ranked:
        return f"The {method} design gives no sensitivity indices."
    measure = "mean share of the largest Morris mu*" if method == "morris" else "mean Sobol ST"
    head = ", ".join(f"{p} ({v:.2f})" for p, v in ranked[:top])
    tail = ", ".join(f"{p} ({v:.2f})" for p, v in ranked[-top:] if (p, v) not in ranked[:top])
    text = f"Over all outputs ({measure}), the most influential parameters are {head}"
    return text + (f"; the least, {tail}." if tail else ".")


# ---- the summary record -------------------------------------------------------------


def build_summary(
    points: Points,
    references: Mapping[str, Reference],
    *,
    preset: str,
    method: str,
    parameters: Sequence[str],
    sens: Mapping[str, Sensitivity] | None,
    statements: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """Every number of the robustness study, as one JSON-serialisable dict.

    Parameters
    ----------
    points
        The sweep's rows.
    references
        Table I's published values (``load_references``).
    preset, method
        The sweep preset and its sampling method (for the record).
    parameters
        The design's varying parameters.
    sens
        :func:`sensitivity` output, or ``None`` for a design without one.
    statements
        Claim column -> the paper's claim in words.

    """
    masks = consistent_masks(points, references)
    everywhere = np.ones(len(points), dtype=bool)
    sets = {"whole_space": everywhere, **masks}
    # parameters fixed by the design cannot be pinned; derived ones (anchored
    # state_weight, source_max) vary with the design and are included, after it
    derived = [
        c for c in points.config_keys if c not in parameters and len(set(points[c].tolist())) > 1
    ]
    varying = [*parameters, *derived]
    status = points["status"]
    failures: dict[str, int] = {}
    for s in status[~points.ok].tolist():
        failures[str(s)] = failures.get(str(s), 0) + 1
    v = verdicts(
        points, masks["within_1pct"], parameters, sens, statements, near=masks["within_5pct"]
    )
    pins = {k: [pinning(points, p, m) for p in varying] for k, m in masks.items()}
    ranked = influence(sens)
    closest = closest_point(points)
    return {
        "study": "robustness of the conclusions of Sec. V (Fele, Maestre & Camacho, ACC 2015)",
        "preset": preset,
        "method": method,
        "n_points": len(points),
        "n_ok": int(points.ok.sum()),
        "failures": dict(sorted(failures.items())),
        "parameters": list(parameters),
        "thresholds": {
            "relative_tol": RELATIVE_TOL,
            "near_tol": NEAR_TOL,
            "printed_digits": PRINTED_DIGITS,
            "confidence": CONFIDENCE,
            "robust_lower": ROBUST_LOWER,
            "refuted_upper": REFUTED_UPPER,
            "min_set_size": MIN_SET_SIZE,
            "pinned_statistic": PINNED_STATISTIC,
            "alpha": ALPHA,
            "n_permutations": N_PERMUTATIONS,
        },
        "intervals": {
            k: {lbl: list(iv) for lbl, iv in ivs.items()}
            for k, ivs in tolerance_intervals(references).items()
        },
        "consistent_set": {
            k: {"n": int(m.sum()), "points": np.flatnonzero(m).tolist()} for k, m in masks.items()
        },
        "closest": None if closest is None else {"point": closest[0], "max_abs_err": closest[1]},
        "pinning": {k: [asdict(p) for p in ps] for k, ps in pins.items()},
        "claims": {
            c: {k: asdict(claim_fraction(points, c, m)) for k, m in sets.items()} for c in CLAIMS
        },
        "statements": dict(statements or {}),
        "sensitivity": None
        if sens is None
        else {k: {**asdict(s), "ranking": s.ranking()} for k, s in sens.items()},
        "influence": ranked,
        "verdicts": [asdict(x) for x in v],
        "findings": [
            pinning_text(pins["within_1pct"], int(masks["within_1pct"].sum()), closest),
            pinning_text(pins["within_5pct"], int(masks["within_5pct"].sum()), closest, NEAR_TOL),
            influence_text(ranked, method),
        ],
        "verdict": [x.sentence for x in v],
    }


def _clean(x: Any) -> Any:
    """Floats at the committed precision (:mod:`coal.study.precision`), NaN -> null."""
    if isinstance(x, float | np.floating):
        f = float(x)
        return None if not math.isfinite(f) else rounded(f)
    if isinstance(x, np.integer | np.bool_):
        return x.item()
    if isinstance(x, Mapping):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x


_SET_NAMES = {
    "whole_space": "whole space",
    "within_5pct": "near: Table I within 5 %",
    "within_1pct": "Table I within 1 %",
    "printed": "Table I at printed precision",
}
#: The sets of the claims table and figure, from the widest to the narrowest.
_SETS = ("whole_space", "within_5pct", "within_1pct", "printed")


def _interval(f: Mapping[str, Any]) -> str:
    if not f["n_evaluated"]:
        return "—"
    s = (
        f"{f['n_holds']}/{f['n_evaluated']} = {_pct(f['fraction'])} "
        f"[{_pct(f['low'])}, {_pct(f['high'])}]"
    )
    unknown = f["n_failed"] + f["n_missing"]
    return s + (f" (+{unknown} failed)" if unknown else "")


def summary_markdown(summary: Mapping[str, Any]) -> str:
    """Render the summary as Markdown: consistent set, pinning, claims, sensitivity, verdict."""
    s = summary
    n = s["n_points"]
    cs = s["consistent_set"]
    # which parameters Table I pins: on the 1 % set, or on the near set when that is too small
    pin_set = "within_1pct" if cs["within_1pct"]["n"] >= MIN_SET_SIZE else "within_5pct"
    fails = ", ".join(f"{v} × {k}" for k, v in s["failures"].items())
    lines = [
        f"Preset `{s['preset']}`: {n} points ({s['method']} design over "
        f"{len(s['parameters'])} parameters: {', '.join(s['parameters'])}); "
        f"{s['n_ok']} ran{'' if not fails else f', failed: {fails}'}.",
        "",
        f"**The consistent set.** {cs['within_1pct']['n']} of {n} points reproduce all four "
        f"Table I entries within {100 * s['thresholds']['relative_tol']:g} %, and "
        f"{cs['printed']['n']} at the printed precision (every entry rounds to the printed "
        f"{s['thresholds']['printed_digits']} digits); {cs['within_5pct']['n']} are near it "
        f"(every entry within {100 * s['thresholds']['near_tol']:g} %).",
        "",
        f"| Parameter | Whole space | Inside the {_SET_NAMES[pin_set]} set | Distance (KS/TV) "
        "| p | Table I |",
        "|---|---|---|---:|---:|---|",
    ]
    for p in s["pinning"][pin_set]:
        if p["ordered"]:
            whole = f"{_fmt_level(p['whole'][0])} – {_fmt_level(p['whole'][1])}"
            inside = (
                "—"
                if p["inside"] is None
                else (f"{_fmt_level(p['inside'][0])} – {_fmt_level(p['inside'][1])}")
            )
        else:
            whole = ", ".join(f"{_level_name(k)} ({v})" for k, v in p["whole"].items())
            inside = ", ".join(f"{_level_name(k)} ({v})" for k, v in p["inside"].items() if v)
        stat = "—" if p["statistic"] is None else f"{p['statistic']:.2f}"
        pv = "—" if p["p_value"] is None else f"{p['p_value']:.3f}"
        lines.append(
            f"| `{p['parameter']}` | {whole} | {inside or '—'} | {stat} | {pv} | {p['verdict']} |"
        )
    lines += [
        "",
        "**The claims.** Points where the claim's margin is positive, with 95 % Wilson intervals; "
        "failed runs are counted apart, not dropped.",
        "",
        "| Claim | " + " | ".join(_SET_NAMES[k] for k in _SETS) + " |",
        "|---|" + "---|" * len(_SETS),
    ]
    for c in CLAIMS:
        cells = [_interval(s["claims"][c][k]) for k in _SETS]
        lines.append(f"| {c.split('_')[1]} | " + " | ".join(cells) + " |")
    sens = s["sensitivity"]
    lines += ["", "**Sensitivity.**"]
    if sens is None:
        lines.append(f"The {s['method']} design supports no global sensitivity analysis.")
    else:
        first = next(iter(sens.values()))
        index = "Morris mu*" if first["method"] == "morris" else "Sobol total index ST"
        groups = "trajectories" if first["method"] == "morris" else "samples"
        lines += [
            f"The three most influential parameters of each output by {index}, "
            f"± the half-width of SALib's 95 % bootstrap interval ({first['n_groups']} {groups}; "
            "groups with a failed point dropped):",
            "",
            "| Output | Most influential | Dropped |",
            "|---|---|---:|",
        ]
        conf_key = "mu_star_conf" if first["method"] == "morris" else "ST_conf"
        for out, x in sens.items():
            moved = [(p, v) for p, v in x["ranking"] if v > 0]
            conf = dict(zip(x["parameters"], x["indices"].get(conf_key, []), strict=False))
            top = ", ".join(
                f"`{p}` ({v:.3g} ± {conf[p]:.2g})"
                if conf.get(p) is not None
                else f"`{p}` ({v:.3g})"
                for p, v in moved[:3]
            ) or (x["note"] or "none: the output does not move")
            lines.append(f"| `{out}` | {top} | {x['n_dropped']} |")
    lines += ["", "**The verdict.**", ""]
    lines += [f"- {t}" for t in [*s["findings"], *s["verdict"]]]
    return "\n".join(lines) + "\n"


def write_summary(summary: Mapping[str, Any], json_path: str | Path, md_path: str | Path) -> None:
    """Write the summary as JSON (12 significant digits) and Markdown, each atomically."""
    atomic_write_text(json_path, json.dumps(_clean(summary), indent=1) + "\n")
    atomic_write_text(md_path, summary_markdown(_clean(summary)))


# ---- figures ------------------------------------------------------------------------


def save_png(fig: Figure, path: str | Path, dpi: int = 150) -> None:
    """Save ``fig`` as a byte-reproducible PNG (no software stamp), atomically; close it."""
    try:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
        atomic_write_bytes(path, buf.getvalue())
    finally:
        plt.close(fig)


def _level_name(v: Any) -> str:
    return "none" if v in ("", "None", "null") else str(v)


def plot_consistent_set(
    points: Points,
    masks: Mapping[str, NDArray[np.bool_]],
    summary: Mapping[str, Any],
    x: str = "horizon",
    y: str = "coalition_lifetime",
    by: str = "pairing",
) -> Figure:
    """Where the space comes close to Table I, and where the consistent set lies.

    Top: heat maps of ``x`` × ``y``, one per level of ``by``; a cell's colour is
    the smallest ``max_abs_err`` (the largest relative miss of the four Table I
    entries) among the design's points there, on a log scale, so the figure is
    informative even when few points reproduce Table I; its text is the number
    within 1 % / at the printed precision, and in total.
    Bottom: every varying parameter's points on the parameter's rank scale
    (levels in order, equally spaced: the scale on which the KS distance is
    measured), coloured by the same miss; the 1 % set is ringed in black, the
    printed-precision set in red; above, the pinning distance and verdict.
    """
    from matplotlib.colors import LogNorm

    xs, ys = points[x].astype(float), points[y].astype(float)
    groups = sorted(set(points[by].tolist()), key=str)
    xl, yl = np.unique(xs), np.unique(ys)
    one, printed = masks["within_1pct"], masks["printed"]
    miss = np.where(points.ok, points.numeric("max_abs_err"), np.nan)
    finite = miss[np.isfinite(miss) & (miss > 0)]
    low = min(float(finite.min()) if finite.size else 1e-3, RELATIVE_TOL / 10)
    high = max(float(finite.max()) if finite.size else 1.0, RELATIVE_TOL * 10)
    norm = LogNorm(vmin=low, vmax=high)
    cmap = "viridis_r"
    fig = plt.figure(figsize=(max(4.2 * len(groups) + 1.2, 9.0), 7.6))
    grid = fig.add_gridspec(2, len(groups), height_ratios=[1.0, 0.9], hspace=0.55)
    top = [fig.add_subplot(grid[0, k]) for k in range(len(groups))]
    for ax, g in zip(top, groups, strict=True):
        in_g = points[by] == g
        best = np.full((yl.size, xl.size), np.nan)
        for i, yv in enumerate(yl):
            for j, xv in enumerate(xl):
                cell = in_g & (xs == xv) & (ys == yv)
                n = int(cell.sum())
                if not n:
                    continue
                n1, n2 = int((cell & one).sum()), int((cell & printed).sum())
                m = miss[cell]
                if np.isfinite(m).any():
                    best[i, j] = max(float(np.nanmin(m)), low)
                ax.text(j, i, f"{n1}/{n2}\n{n}", ha="center", va="center", fontsize=6, color="w")
        ax.imshow(best, origin="lower", cmap=cmap, norm=norm, aspect="auto")
        ax.set_xticks(range(xl.size), [_fmt_level(v) for v in xl], fontsize=7)
        ax.set_yticks(range(yl.size), [_fmt_level(v) for v in yl], fontsize=7)
        ax.set_xlabel(x, fontsize=8)
        ax.set_ylabel(y, fontsize=8)
        ax.set_title(f"{by} = {_level_name(g)}  (n = {int(in_g.sum())})", fontsize=8)
    ax = fig.add_subplot(grid[1, :])
    pins = summary["pinning"]["within_1pct"]
    rng = np.random.default_rng(SEED)  # deterministic jitter
    image = None
    for k, pin in enumerate(pins):
        codes, levels = _codes(points[pin["parameter"]])
        pos = codes / max(len(levels) - 1, 1)
        px = k + rng.uniform(-0.2, 0.2, size=pos.size)
        nan = ~np.isfinite(miss)
        ax.scatter(px[nan], pos[nan], s=6, marker="x", color="0.6", lw=0.6)
        image = ax.scatter(
            px[~nan], pos[~nan], c=np.maximum(miss[~nan], low), s=7, cmap=cmap, norm=norm, lw=0
        )
        ax.scatter(px[one], pos[one], s=22, facecolor="none", edgecolor="black", lw=0.7)
        ax.scatter(px[printed], pos[printed], s=40, facecolor="none", edgecolor="tab:red", lw=0.8)
        stat = "" if pin["statistic"] is None else f"{pin['statistic']:.2f}\n"
        ax.text(k, 1.08, f"{stat}{pin['verdict']}", ha="center", va="bottom", fontsize=6)
    ax.set_xticks(
        range(len(pins)), [p["parameter"] for p in pins], rotation=30, ha="right", fontsize=7
    )
    ax.set_yticks([0, 1], ["lowest level", "highest"], fontsize=7)
    ax.set_ylim(-0.08, 1.3)
    ax.set_xlim(-0.6, len(pins) - 0.4)
    ax.set_title(
        "Each parameter's points, coloured by their miss (failed runs: x); ringed: within 1 % "
        "(black), at printed precision (red); above: KS/TV distance and Table I's verdict",
        fontsize=7,
    )
    if image is not None:
        bar = fig.colorbar(image, ax=[*top, ax], shrink=0.6, pad=0.02)
        bar.set_label("largest relative miss of a Table I entry (max |err|)", fontsize=7)
        bar.ax.axhline(RELATIVE_TOL, color="black", lw=1)
    fig.suptitle(
        f"Consistent set: {int(one.sum())} of {len(points)} points within 1 % of Table I, "
        f"{int(printed.sum())} at printed precision (cell text: 1 %/printed, total; "
        "colour: the cell's smallest miss)",
        fontsize=9,
    )
    return fig


def plot_claims(summary: Mapping[str, Any]) -> Figure:
    """Per-claim fraction of points where it holds, with Wilson intervals, by set."""
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    sets = _SETS
    width = 0.2
    for k, name in enumerate(sets):
        xs, fr, lo, hi = [], [], [], []
        for i, c in enumerate(CLAIMS):
            f = summary["claims"][c][name]
            if not f["n_evaluated"]:
                continue
            xs.append(i + (k - 1.5) * width)
            fr.append(f["fraction"])
            lo.append(f["fraction"] - f["low"])
            hi.append(f["high"] - f["fraction"])
        n = summary["consistent_set"][name]["n"] if name != "whole_space" else summary["n_points"]
        ax.errorbar(
            xs, fr, yerr=[lo, hi], fmt="o", ms=4, capsize=3, label=f"{_SET_NAMES[name]} (n = {n})"
        )
    ax.axhline(summary["thresholds"]["robust_lower"], color="0.5", ls=":", lw=1)
    ax.set_xticks(range(len(CLAIMS)), [c.replace("claim_", "claim ") for c in CLAIMS])
    ax.set_ylim(-0.03, 1.03)
    ax.set_ylabel("fraction of points where it holds")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title(
        "Claims of Sec. V: 95 % Wilson intervals (dotted: robustness threshold)", fontsize=9
    )
    fig.tight_layout()
    return fig


def plot_sensitivity(summary: Mapping[str, Any]) -> Figure:
    """Heat maps of the sensitivity indices, outputs × parameters.

    Morris: mu* and sigma, each divided by the output's largest mu* (so every
    row reads as shares of its most influential parameter). Sobol: S1 and ST.
    """
    sens = summary["sensitivity"]
    if sens is None:
        fig, ax = plt.subplots(figsize=(6, 1.5))
        ax.axis("off")
        ax.text(
            0.5,
            0.5,
            f"The {summary['method']} design supports no sensitivity analysis.",
            ha="center",
            va="center",
        )
        return fig
    outputs = list(sens)
    first = sens[outputs[0]]
    params = first["parameters"]
    morris = first["method"] == "morris"
    keys = ("mu_star", "sigma") if morris else ("S1", "ST")
    mats = {k: np.full((len(outputs), len(params)), np.nan) for k in keys}
    for i, o in enumerate(outputs):
        idx = sens[o]["indices"]
        if not idx:
            continue
        scale = 1.0
        if morris:
            top = max((v for v in idx["mu_star"] if v is not None), default=0.0)
            scale = top if top else 1.0
        for k in keys:
            mats[k][i] = [np.nan if v is None else v / scale for v in idx[k]]
    fig, axes = plt.subplots(
        1, 2, figsize=(2.2 + 0.75 * len(params) * 2, 0.35 * len(outputs) + 2.2)
    )
    for ax, k in zip(axes, keys, strict=True):
        vmax = max(1.0, float(np.nanmax(mats[k]))) if np.isfinite(mats[k]).any() else 1.0
        im = ax.imshow(mats[k], cmap="magma_r", vmin=0, vmax=vmax, aspect="auto")
        for (i, j), v in np.ndenumerate(mats[k]):
            if np.isfinite(v):
                ax.text(
                    j,
                    i,
                    f"{v:.2f}",
                    ha="center",
                    va="center",
                    fontsize=6,
                    color="white" if v > 0.6 * vmax else "black",
                )
        ax.set_xticks(range(len(params)), params, rotation=60, ha="right", fontsize=7)
        ax.set_yticks(range(len(outputs)), outputs, fontsize=7)
        label = {
            "mu_star": "Morris mu* / max mu*",
            "sigma": "Morris sigma / max mu*",
            "S1": "Sobol S1",
            "ST": "Sobol ST",
        }[k]
        ax.set_title(label, fontsize=9)
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.tight_layout()
    return fig


# ---- from files to the summary ----------------------------------------------------


def load_statements(path: str | Path) -> dict[str, str]:
    """Claim column -> the claim in words, from the ``results/claims.json`` of rule ``claims``."""
    data = json.loads(Path(path).read_text())
    return {f"claim_{int(c['id'])}": str(c["statement"]) for c in data["claims"]}


class _SpaceLike(Protocol):
    preset: str
    method: str
    num_levels: int
    second_order: bool

    @property
    def varying(self) -> list[str]: ...

    def salib_problem(self) -> dict[str, Any]: ...

    def unit_design(self) -> NDArray[np.float64]: ...

    def points(self) -> list[dict[str, Any]]: ...


def _same(csv_value: Any, value: Any) -> bool:
    if value is None:
        return str(csv_value) in ("", "None", "null", "nan")
    if isinstance(value, bool):  # the sweep writes booleans as true/false
        return str(csv_value).lower() == str(value).lower()
    if isinstance(value, str):
        return str(csv_value) == value
    try:
        return math.isclose(float(csv_value), float(value), rel_tol=1e-10, abs_tol=0.0)
    except (TypeError, ValueError):
        return False


def check_aligned(space: _SpaceLike, points: Points) -> None:
    """Check that row ``i`` of ``points`` is point ``i`` of the space's design.

    The sensitivity analysis pairs rows with design rows by position, so a
    shuffled or foreign ``points.csv`` would give wrong indices silently.

    Raises
    ------
    ValueError
        Naming the first point and parameter that differ, or the two sizes.

    """
    expected = space.points()
    if len(expected) != len(points):
        raise ValueError(
            f"points.csv has {len(points)} rows; the {space.preset!r} design has {len(expected)}"
        )
    for name in space.varying:
        col = points[name]
        for i, p in enumerate(expected):
            if not _same(col[i], p[name]):
                raise ValueError(
                    f"points.csv row {i}: {name} = {col[i]!r}, "
                    f"the design's point {i} has {p[name]!r}"
                )


def analyse(
    space: _SpaceLike,
    points: Points,
    references: Mapping[str, Reference],
    statements: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """Run the whole study on a sweep's points: :func:`sensitivity`, :func:`build_summary`.

    Parameters
    ----------
    space
        The sweep's :class:`~coal.study.space.Space` (method, design, varying names).
    points
        Its ``points.csv`` (:func:`read_points`), checked by :func:`check_aligned`.
    references
        Table I's published values.
    statements
        Claim column -> the claim in words (:func:`load_statements`).

    """
    check_aligned(space, points)
    sens = sensitivity(
        space.method,
        space.salib_problem(),
        space.unit_design(),
        points,
        num_levels=space.num_levels,
        calc_second_order=space.second_order,
    )
    return build_summary(
        points,
        references,
        preset=space.preset,
        method=space.method,
        parameters=space.varying,
        sens=sens,
        statements=statements,
    )
