"""The claim record, the declaration of a claim, and the one loop over pairing seeds.

A claim is declared once (:class:`ClaimSpec`): its id, the runs it reads (by
:class:`~coal.scheme.Scheme`), the paper's sentence, its tolerances and its margin
function. The margin function sees **one seed** (:class:`SeedView`); with random
pairing, :func:`evaluate` calls it once per pairing seed and averages the margins,
so every claim (costs and trajectories alike) is a mean of per-seed verdict
margins. CEN and DEC are deterministic and shared by every seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from coal.results import SimulationResult
from coal.scheme import Scheme

__all__ = [
    "CEN",
    "CIR",
    "COO",
    "DEC",
    "LEVEL_NOISE",
    "Claim",
    "ClaimClass",
    "ClaimSpec",
    "Runs",
    "SeedView",
    "concordance",
    "evaluate",
    "level_gap",
    "log_margin",
    "normalise",
]

CEN, DEC = Scheme("cen"), Scheme("dec")
COO = {c: Scheme("coo", c) for c in ("a", "b")}
CIR = {c: Scheme("cir", c) for c in ("a", "b")}
#: Level differences up to this fraction of the initial gap are noise and weigh nothing
#: in the concordances (four decades above the polished solver's 1e-10 agreement), so
#: that flat errors give a margin of exactly 0 (fails) instead of a sign drawn from rounding.
LEVEL_NOISE = 1e-6

#: One run, or one run per pairing seed.
Runs = SimulationResult | Sequence[SimulationResult]
#: How a claim stands on the consistent set (:mod:`coal.study.claims.classify`).
ClaimClass = Literal["identity", "implied", "informative"]


@dataclass(frozen=True)
class Claim:
    """One claim of Section V, measured.

    Attributes
    ----------
    id
        1-7.
    statement
        The claim in one line.
    quote
        The paper's sentence (or Table I entry) it tests.
    margin
        Mean over pairing seeds of the per-seed margin: positive iff the claim holds.
    tolerance
        The tolerances that place the margin's zero, by name.
    evidence
        Measured numbers (JSON-serialisable): the ``criterion``, the first seed's
        evidence, and the per-seed margins when there are several seeds.

    """

    id: int
    statement: str
    quote: str
    margin: float
    tolerance: dict[str, float] = field(default_factory=dict)
    evidence: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "margin", float(self.margin))  # numpy scalars are not JSON

    @property
    def passed(self) -> bool:
        """The verdict: ``margin > 0`` (a NaN margin fails)."""
        return bool(self.margin > 0.0)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON."""
        return {
            "id": self.id,
            "statement": self.statement,
            "quote": self.quote,
            "margin": self.margin,
            "passed": self.passed,
            "tolerance": dict(self.tolerance),
            "evidence": self.evidence,
        }


@dataclass(frozen=True)
class SeedView:
    """What one pairing seed gives a claim: runs and Table I costs by scheme.

    ``stage`` is eq. (16) summed (the performance), ``table`` the cost Table I
    reports under the run's ``table_cost`` reading (stage, or stage plus chi).
    """

    runs: Mapping[Scheme, SimulationResult]
    stage: Mapping[Scheme, float]
    table: Mapping[Scheme, float]

    def run(self, scheme: Scheme) -> SimulationResult:
        """Return the run of ``scheme`` for this seed."""
        try:
            return self.runs[scheme]
        except KeyError:
            raise ValueError(f"no run given for {scheme.label}") from None


Margin = Callable[[SeedView], tuple[float, dict[str, Any]]]


@dataclass(frozen=True)
class ClaimSpec:
    """The declaration of one claim.

    Attributes
    ----------
    id, statement, quote
        As in :class:`Claim`.
    needs
        The schemes whose inputs the margin reads.
    reads
        ``'costs'`` (Table I numbers only: seed summaries suffice) or ``'runs'``
        (trajectories: one run per seed).
    tolerance
        Named tolerances.
    criterion
        The margin's definition, in words and symbols.
    margin
        Per-seed margin and evidence.
    cls
        ``'identity'`` for claims that hold by construction of the implementation
        (checks of the pipeline), ``'implied'`` for claims that Table I's entries
        may force (decided per reading by ``box``), ``'informative'`` otherwise.
    box
        For ``'implied'`` claims: the margin from the four Table I numbers alone,
        ``box(cen, dec, coo_a, coo_b, table_cost)``, or ``None`` when the claim does
        not follow from the table under that reading (see
        :mod:`coal.study.claims.classify`).

    """

    id: int
    statement: str
    quote: str
    needs: tuple[Scheme, ...]
    reads: Literal["costs", "runs"]
    tolerance: dict[str, float]
    criterion: str
    margin: Margin
    cls: ClaimClass
    box: Callable[[float, float, float, float, str], float | None] | None = None


def normalise(
    results: Mapping[Any, Runs], summaries: Mapping[Any, Mapping[str, Any]] | None
) -> tuple[dict[Scheme, list[SimulationResult]], dict[Scheme, list[tuple[float, float]]]]:
    """Key the inputs by :class:`~coal.scheme.Scheme` (the boundary: labels parse here).

    Returns runs per scheme and, per scheme, ``(stage, table)`` cost pairs per seed:
    from the seed summaries where given, else from the runs.
    """
    runs: dict[Scheme, list[SimulationResult]] = {}
    for key, r in results.items():
        s = Scheme.parse(key)
        runs[s] = [r] if isinstance(r, SimulationResult) else list(r)
        if not runs[s]:
            raise ValueError(f"no runs given for {s.label}")
    costs = {s: [(r.accumulated_cost, r.table_cost) for r in rs] for s, rs in runs.items()}
    for key, d in (summaries or {}).items():
        s = Scheme.parse(key)
        stage = [float(v) for v in d["accumulated_cost"]]
        chi = d.get("accumulated_cost_with_chi")
        table = (
            [float(v) for v in chi]
            if d.get("table_cost") == "stage_plus_chi" and chi is not None
            else stage
        )
        costs[s] = list(zip(stage, table, strict=True))
    return runs, costs


def _n_seeds(
    spec: ClaimSpec, runs: Mapping[Scheme, list[Any]], costs: Mapping[Scheme, list[Any]]
) -> int:
    source = costs if spec.reads == "costs" else runs
    counts = {s.label: len(source[s]) for s in spec.needs if s.coalitional}
    if len(set(counts.values())) > 1:
        raise ValueError(f"claim {spec.id}: {counts} runs per scheme; they must pair by seed")
    return next(iter(counts.values()), 1)


def _pick(xs: Sequence[Any], i: int) -> Any:
    """Seed ``i``'s entry; CEN and DEC have one run, shared by every seed."""
    return xs[0] if len(xs) == 1 else xs[i]


def evaluate(
    spec: ClaimSpec,
    runs: Mapping[Scheme, list[SimulationResult]],
    costs: Mapping[Scheme, list[tuple[float, float]]],
) -> Claim:
    """Measure ``spec`` once per pairing seed and average: the one per-seed loop."""
    n = _n_seeds(spec, runs, costs)
    margins: list[float] = []
    first: dict[str, Any] = {}
    for i in range(n):
        view = SeedView(
            runs={s: _pick(runs[s], i) for s in spec.needs if s in runs},
            stage={s: _pick(costs[s], i)[0] for s in spec.needs if s in costs},
            table={s: _pick(costs[s], i)[1] for s in spec.needs if s in costs},
        )
        m, ev = spec.margin(view)
        margins.append(float(m))
        if i == 0:
            first = ev
    evidence: dict[str, Any] = {"criterion": spec.criterion, **first}
    if n > 1:
        evidence["seeds"] = n
        evidence["margin per seed"] = margins
        evidence["seeds where the claim holds"] = f"{sum(m > 0 for m in margins)}/{n}"
    return Claim(
        spec.id, spec.statement, spec.quote, float(np.mean(margins)), dict(spec.tolerance), evidence
    )


# --- measures -----------------------------------------------------------------------


def log_margin(ratio: float, decades: float) -> float:
    """``clip(log10(ratio) / decades, -1, 1)``: 0 at ratio 1, +-1 ``decades`` away."""
    if not ratio > 0.0:
        return -1.0
    if math.isinf(ratio):
        return 1.0
    return float(np.clip(math.log10(ratio) / decades, -1.0, 1.0))


def concordance(x: NDArray[np.float64], y: NDArray[np.float64], eta: float) -> float:
    """Tolerance-weighted Kendall concordance of ``y`` with ``x``, in [-1, 1].

    Mean, over the pairs ``(i, j)`` with ``x_i != x_j``, of
    ``sign(x_j - x_i) * w(y_j - y_i)``, where ``w(dy)`` is 0 for
    ``|dy| <= LEVEL_NOISE``, rises linearly and is ``sign(dy)`` from ``|dy| >= eta``.
    Lipschitz in ``y``, so rounding never decides its sign; 0 if no pair differs in ``x``.
    """
    sx = np.sign(x[None, :] - x[:, None])
    dy = y[None, :] - y[:, None]
    w = np.sign(dy) * np.clip((np.abs(dy) - LEVEL_NOISE) / (eta - LEVEL_NOISE), 0.0, 1.0)
    upper = np.triu(np.ones_like(sx, dtype=bool), k=1) & (sx != 0)
    n = int(upper.sum())
    return float((sx * w)[upper].sum() / n) if n else 0.0


def level_gap(r: SimulationResult) -> float:
    """``|x-bar - x0|``, the level unit of the trajectory claims."""
    gap = abs(float(r.config["setpoint"]) - float(r.config["initial_state"]))
    if not gap > 0:
        raise ValueError("setpoint equals initial_state: no initial gap to measure errors by")
    return gap
