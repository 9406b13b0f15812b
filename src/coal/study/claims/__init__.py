"""The seven claims of Section V, each measured by one continuous, signed margin.

Each claim is one declaration (:class:`~coal.study.claims.base.ClaimSpec`) in
:data:`CLAIMS`: its id, the runs it needs (by :class:`~coal.scheme.Scheme`), the
paper's sentence, its tolerances and its per-seed margin function. The costs claims
(2, 3, 7) are in :mod:`~coal.study.claims.costs`, the trajectory claims (1, 4, 5, 6)
in :mod:`~coal.study.claims.trajectory`. With random pairing, every claim is evaluated
per seed and the margins averaged (:func:`~coal.study.claims.base.evaluate`, the one
loop over seeds). :mod:`~coal.study.claims.classify` says which claims Table I's own
numbers force.

:func:`claim_margins` gives the margins alone (the sweeps' ``claim_1`` ... columns);
:func:`evaluate_claims` the full records that the workflow writes to
``results/claims.{json,md}``. Both are one computation.

Run as ``python -m coal.study.cli claims --results R.json ... [--seeds S.json ...]
--json claims.json --md claims.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from coal.scheme import Scheme
from coal.study.claims.base import (
    LEVEL_NOISE,
    Claim,
    ClaimClass,
    ClaimSpec,
    Runs,
    evaluate,
    normalise,
)
from coal.study.claims.classify import classify
from coal.study.claims.costs import CLAIM_2, CLAIM_3, CLAIM_7, CLOSE_TO_CEN, TABLE_RESOLUTION
from coal.study.claims.report import write_claims
from coal.study.claims.trajectory import (
    ALLOCATION_TOL,
    CLAIM_1,
    CLAIM_4,
    CLAIM_5,
    CLAIM_6,
    GRADIENT_RESOLUTION,
    REACHED_FRACTION,
    SETTLED,
    TRAJECTORY_TOL,
    shapley_table,
)

__all__ = [
    "ALLOCATION_TOL",
    "CLAIMS",
    "CLOSE_TO_CEN",
    "GRADIENT_RESOLUTION",
    "LEVEL_NOISE",
    "NEEDS",
    "REACHED_FRACTION",
    "REQUIRED",
    "SETTLED",
    "TABLE_RESOLUTION",
    "TRAJECTORY_TOL",
    "Claim",
    "ClaimClass",
    "ClaimSpec",
    "Runs",
    "claim_classes",
    "claim_margins",
    "evaluate_claims",
    "shapley_table",
    "summary_label",
    "write_claims",
]

#: The registry: one declaration per claim, by id.
CLAIMS: Mapping[int, ClaimSpec] = {
    c.id: c for c in (CLAIM_1, CLAIM_2, CLAIM_3, CLAIM_4, CLAIM_5, CLAIM_6, CLAIM_7)
}
#: Results every evaluation needs, by label.
REQUIRED: tuple[str, ...] = ("CEN", "DEC", "COO(a)", "COO(b)", "CIR(a)", "CIR(b)")
#: Which results each claim reads, by label.
NEEDS: Mapping[int, tuple[str, ...]] = {
    i: tuple(s.label for s in c.needs) for i, c in CLAIMS.items()
}


def evaluate_claims(
    results: Mapping[Any, Runs],
    seed_summaries: Mapping[Any, Mapping[str, Any]] | None = None,
    ids: Sequence[int] | None = None,
) -> list[Claim]:
    """Measure the claims of Section V.

    Parameters
    ----------
    results
        Runs keyed by :class:`~coal.scheme.Scheme` (or a label such as ``'COO(a)'``,
        parsed here). A COO or CIR entry may be a sequence of runs, one per pairing seed.
    seed_summaries
        Optional :func:`coal.study.seeds.seed_summary` dicts keyed the same way: the cost
        claims (2, 3, 7) then read their per-seed costs instead of the runs'.
    ids
        Measure only these claims (default: all seven).

    Returns
    -------
    list of Claim
        In order of id; each margin is the mean over pairing seeds of the per-seed margin.

    Raises
    ------
    ValueError
        If a requested claim's input is missing, or its schemes have different seed counts.

    """
    wanted = sorted(set(ids)) if ids is not None else list(CLAIMS)
    unknown = [i for i in wanted if i not in CLAIMS]
    if unknown:
        raise ValueError(f"unknown claim ids {unknown}; allowed: 1-7")
    runs, costs = normalise(results, seed_summaries)
    needed = {s for i in wanted for s in CLAIMS[i].needs}
    missing = [
        s.label
        for s in sorted(needed)
        if s not in runs
        and not (
            s in costs and all(CLAIMS[i].reads == "costs" for i in wanted if s in CLAIMS[i].needs)
        )
    ]
    if missing:
        raise ValueError(
            f"claims {wanted} need results for {', '.join(s.label for s in sorted(needed))}; "
            f"missing: {', '.join(missing)}"
        )
    return [evaluate(CLAIMS[i], runs, costs) for i in wanted]


def claim_margins(
    results: Mapping[Any, Runs],
    seed_summaries: Mapping[Any, Mapping[str, Any]] | None = None,
    ids: Sequence[int] | None = None,
) -> dict[int, float]:
    """Return the signed margin of each claim, keyed by id; positive iff it holds."""
    return {c.id: c.margin for c in evaluate_claims(results, seed_summaries, ids)}


def claim_classes(rel: float, reading: str) -> dict[int, ClaimClass]:
    """Each claim's class on a tolerance box of relative size ``rel`` under ``reading``."""
    return {i: classify(c, rel, (reading,))[reading] for i, c in CLAIMS.items()}


def summary_label(d: Mapping[str, Any]) -> str:
    """Return the table label of a seed summary, e.g. ``'COO(b)'`` (see :mod:`coal.study.seeds`)."""
    return Scheme.of(d["scheme"], d.get("cost")).label
