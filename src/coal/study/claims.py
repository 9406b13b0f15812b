"""The seven claims of Section V, each measured by one continuous, signed margin.

Every claim is a :class:`Claim`: the paper's sentence it tests, one number
``margin`` whose sign is the verdict (``margin > 0``: the claim holds), the
practical ``tolerance`` that places the zero, and the measured ``evidence``.
The margins are scale-free, so that they can be compared across the points of
a parameter sweep: costs enter as fractions of the DEC-CEN gap of Table I,
levels as fractions of the initial gap ``|x-bar - x0|``, and trends as
tolerance-weighted rank concordances. No verdict is decided at rounding level:
each tolerance sits decades above the noise of what it measures (1e-16 relative
in costs, about 1e-10 in solved levels), and near its zero a margin moves by
less than 1e-3 when any level moves by 1e-9 or any Table I cost by a relative
1e-9.

:func:`claim_margins` gives the margins alone (the sweep's ``claim_1`` ...
``claim_7`` columns); :func:`evaluate_claims` gives the full records that the
workflow writes to ``results/claims.{json,md}``. Both are one computation, so
the default point's verdicts in a sweep equal the workflow's.

Inputs are :class:`~coal.results.SimulationResult` records keyed by label
(CEN, DEC, COO(a), COO(b), CIR(a), CIR(b)), and optionally pairing-seed
summaries (:func:`coal.study.seeds.seed_summary`) for the costs. A COO or CIR
entry may also be a sequence of runs, one per pairing seed. Seeds are combined
as follows:

* cost claims (2, 3, 7) use the mean over seeds of the Table I cost, i.e. the
  margin of the mean: that mean is the Table I entry the workflow and the
  sweep report (``coo_a``, ``coo_b``), and costs are additive;
* trajectory claims (4, 5, 6) use the mean over seeds of each run's margin:
  Figs. 1-2 show single runs, so these are properties of a run, and a mean
  trajectory (a mean link count, mean final errors) is no run's trajectory.

Run as ``python -m coal.study.cli claims --results R.json ... [--seeds S.json ...]
--json claims.json --md claims.md``; the exit status is 1 if any claim fails.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coal.results import SimulationResult, atomic_write_text
from coal.scheme import Scheme
from coal.study.precision import rounded, stable_json

__all__ = [
    "ALLOCATION_TOL",
    "CLOSE_TO_CEN",
    "LEVEL_NOISE",
    "NEEDS",
    "REACHED_FRACTION",
    "REQUIRED",
    "TABLE_RESOLUTION",
    "TRAJECTORY_TOL",
    "Claim",
    "Runs",
    "claim_margins",
    "evaluate_claims",
    "shapley_table",
    "summary_label",
    "write_claims",
]

#: Results every evaluation needs, by label.
REQUIRED: tuple[str, ...] = ("CEN", "DEC", "COO(a)", "COO(b)", "CIR(a)", "CIR(b)")
#: Level resolution, as a fraction of the initial gap ``|x-bar - x0|`` (0.0025 in
#: the paper's setting). A node "reaches the setpoint" when its final error is
#: below it (claim 1), and two levels or errors closer than it count as tied
#: (claims 5, 6). 1 % of the gap is below the line width of Fig. 1, whose axis
#: spans the gap, and at the calibrated point it lies two decades or more from
#: every error that claim 1 decides on (DEC: 1e-16 and exactly 1).
REACHED_FRACTION = 0.01
#: "Performing comparably to the CEN controller": COO recovers at least 90 % of
#: the DEC-CEN gap, (COO - CEN) / (DEC - CEN) <= 0.1. Table I gives 0.034 (a)
#: and 0.018 (b), a third and a fifth of it.
CLOSE_TO_CEN = 0.1
#: Two Table I costs closer than this fraction of the DEC-CEN gap are tied: one
#: printed unit of Table I (0.01e4 against a gap of 3.28e4 = 0.0030). Orderings
#: (claims 3, 7) must be resolved by at least this much; COO may lie below CEN
#: by up to this much and still be "in between" (claim 2), since the
#: receding-horizon CEN is not a strict lower bound of the closed-loop cost.
TABLE_RESOLUTION = 0.003
#: CIR and COO states "coincide" when they differ by at most this fraction of
#: the initial gap: four decades above the polished solver's 1e-10 agreement,
#: three below anything visible in Fig. 1.
TRAJECTORY_TOL = 1e-6
#: Level differences up to this fraction of the initial gap are noise and weigh
#: nothing in the concordances of claims 5 and 6 (the same four decades above the
#: solver's 1e-10 as ``TRAJECTORY_TOL``), so that flat errors give a margin of
#: exactly 0 (fails) instead of a sign drawn from rounding.
LEVEL_NOISE = 1e-6
#: The Shapley split (eq. (13)) is efficient, individually rational (eq. (14))
#: and its side payments cancel to this relative accuracy. These are identities
#: of floating-point arithmetic on the J's (rounding 1e-16); a real error in the
#: split is of the order of the J's themselves.
ALLOCATION_TOL = 1e-9
_Costs = ("a", "b")
#: Decades of a logarithmic sub-margin between 0 and saturation at +-1.
_DECADES_REACH = 2.0
_DECADES_EXACT = 3.0

#: One run, or one run per pairing seed.
Runs = SimulationResult | Sequence[SimulationResult]


@dataclass(frozen=True)
class Claim:
    """One claim of Section V and its margin.

    Attributes
    ----------
    id
        1-7, in the order of the issue that lists them.
    statement
        The claim in one line.
    quote
        The paper's sentence (or Table I entry) that the claim tests.
    margin
        Continuous, scale-free and signed: positive iff the claim holds. Its
        unit and definition are in ``evidence['criterion']``.
    tolerance
        The practical tolerances that place the margin's zero, by name.
    evidence
        Measured numbers (JSON-serialisable), including the ``criterion``.

    """

    id: int
    statement: str
    quote: str
    margin: float
    tolerance: dict[str, float] = field(default_factory=dict)
    evidence: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # numpy scalars are not JSON-encodable
        object.__setattr__(self, "margin", float(self.margin))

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


# --- measures -----------------------------------------------------------------------------


def _log_margin(ratio: float, decades: float) -> float:
    """``clip(log10(ratio) / decades, -1, 1)``: 0 at ratio 1, +-1 ``decades`` away."""
    if not ratio > 0.0:
        return -1.0
    if math.isinf(ratio):
        return 1.0
    return float(np.clip(math.log10(ratio) / decades, -1.0, 1.0))


def _concordance(x: NDArray[np.float64], y: NDArray[np.float64], eta: float) -> float:
    """Tolerance-weighted Kendall concordance of ``y`` with ``x``, in [-1, 1].

    Mean, over the pairs ``(i, j)`` with ``x_i != x_j``, of
    ``sign(x_j - x_i) * w(y_j - y_i)``, where ``w(dy)`` is 0 for
    ``|dy| <= LEVEL_NOISE``, rises linearly and is ``sign(dy)`` from ``|dy| >= eta``:
    +1 when ``y`` rises with ``x`` by at least ``eta`` in every pair, exactly 0
    when ``y`` is flat to within the noise. Unlike a rank correlation it is
    Lipschitz in ``y`` (constant ``1 / (eta - LEVEL_NOISE)``), so neither ties
    broken by rounding nor noise around a flat ``y`` decide its sign. 0 if no
    pair differs in ``x``.
    """
    sx = np.sign(x[None, :] - x[:, None])
    dy = y[None, :] - y[:, None]
    w = np.sign(dy) * np.clip((np.abs(dy) - LEVEL_NOISE) / (eta - LEVEL_NOISE), 0.0, 1.0)
    upper = np.triu(np.ones_like(sx, dtype=bool), k=1) & (sx != 0)
    n = int(upper.sum())
    return float((sx * w)[upper].sum() / n) if n else 0.0


def _rankdata(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """1-based ranks, ties at their average rank: ``scipy.stats.rankdata``'s default.

    Written out because importing ``scipy.stats`` costs about 0.9 s of CPU in every
    sweep process (issue 16).
    """
    a = np.asarray(a, dtype=float)
    order = np.argsort(a, kind="mergesort")
    s = a[order]
    starts = np.flatnonzero(np.r_[True, s[1:] != s[:-1]])
    ends = np.r_[starts[1:], a.size]
    ranks = np.empty(a.size)
    ranks[order] = np.repeat((starts + ends + 1) / 2.0, ends - starts)
    return ranks


def _spearman(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Spearman rank correlation (average ranks for ties); 0 if either side is constant."""
    ra, rb = _rankdata(a), _rankdata(b)
    if np.ptp(ra) == 0 or np.ptp(rb) == 0:
        return 0.0
    return float(np.corrcoef(ra, rb)[0, 1])


def _at_noise(levels: NDArray[np.float64]) -> NDArray[np.float64]:
    """``levels`` (fractions of the gap) on a grid of ``LEVEL_NOISE``: for rank statistics.

    Nodes whose errors differ by rounding (1e-12) are ties on every machine, instead of
    being ranked by the BLAS kernels' last digits.
    """
    return np.round(levels / LEVEL_NOISE) * LEVEL_NOISE


def _level_gap(r: SimulationResult) -> float:
    """``|x-bar - x0|``, the level unit of the trajectory claims."""
    gap = abs(float(r.config["setpoint"]) - float(r.config["initial_state"]))
    if not gap > 0:
        raise ValueError("setpoint equals initial_state: no initial gap to measure errors by")
    return gap


def _hop_distance(result: SimulationResult) -> NDArray[np.int64]:
    """Hops from the nearest source to every node, on the result's own network."""
    return result.network.hop_distance


def _runs(results: Mapping[str, Runs], label: str) -> list[SimulationResult]:
    """Return the runs under ``label``: one, or one per pairing seed."""
    r = results[label]
    runs = [r] if isinstance(r, SimulationResult) else list(r)
    if not runs:
        raise ValueError(f"no runs given for {label}")
    return runs


def _costs(
    label: str, results: Mapping[str, Runs], seeds: Mapping[str, dict[str, Any]]
) -> NDArray[np.float64]:
    """Table I costs of ``label``: every seed's if a summary is given, else each run's."""
    s = seeds.get(label)
    if s is not None:
        key = (
            "accumulated_cost_with_chi"
            if s.get("table_cost") == "stage_plus_chi"
            else "accumulated_cost"
        )
        return np.asarray(s[key], dtype=float)
    return np.asarray([r.table_cost for r in _runs(results, label)], dtype=float)


@dataclass(frozen=True)
class _Table:
    """Table I costs as fractions of the DEC-CEN gap, ``f = (J - CEN) / (DEC - CEN)``."""

    cen: float
    dec: float
    coo: dict[str, NDArray[np.float64]]  # per-seed costs by cost index

    @property
    def gap(self) -> float:
        return self.dec - self.cen

    def fraction(self, c: str) -> float:
        """Gap fraction of the seed-mean COO(c): the margin of the mean."""
        return float((self.coo[c].mean() - self.cen) / self.gap)

    def fractions(self, c: str) -> NDArray[np.float64]:
        return np.asarray((self.coo[c] - self.cen) / self.gap, dtype=float)


def _table(results: Mapping[str, Runs], seeds: Mapping[str, dict[str, Any]]) -> _Table:
    return _Table(
        cen=float(_costs("CEN", results, {}).mean()),
        dec=float(_costs("DEC", results, {}).mean()),
        coo={c: _costs(f"COO({c})", results, seeds) for c in _Costs},
    )


_NO_GAP = "DEC does not cost more than CEN: there is no gap to place COO in"


# --- the claims ---------------------------------------------------------------------------


def _claim_dec(results: Mapping[str, Runs]) -> Claim:
    r = _runs(results, "DEC")[0]  # DEC is deterministic
    x0 = float(r.config["initial_state"])
    gap = _level_gap(r)
    err = np.abs(r.states[-1] - float(r.config["setpoint"])) / gap
    source = _hop_distance(r) == 0  # the top-left node on the paper's grid
    tau = REACHED_FRACTION
    # decades below tau for the source node, above tau for the nearest other node
    top, others = float(err[source].max()), float(err[~source].min())
    m_top = _log_margin(tau / top if top > 0 else math.inf, _DECADES_REACH)
    m_others = _log_margin(others / tau, _DECADES_REACH)
    return Claim(
        1,
        "DEC: only the top-left node reaches the setpoint.",
        "the absence of communication in the DEC scheme prevents coordination: as a "
        "consequence the top-left subsystem is the only one that reaches the target steady "
        "state.",
        min(m_top, m_others),
        {"reached_fraction": tau},
        {
            "criterion": (
                "e_i = |x_i(T) - x-bar| / |x-bar - x0|, s = the source node (top-left, 0 hops); "
                "margin = min(L(tau / e_s), L(min_{i != s} e_i / tau)), "
                "L(r) = clip(log10(r) / 2, -1, 1): "
                "+1 two decades on the right side of tau, 0 at tau"
            ),
            "reached": [int(i) for i in np.flatnonzero(err <= tau)],
            "top_left_final_error": top,
            "min_final_error_of_others": others,
            "max_drift_of_others_from_x0": float(np.max(np.abs(r.states[:, ~source] - x0)) / gap),
            "top-left sub-margin": m_top,
            "others sub-margin": m_others,
        },
    )


def _claim_between(results: Mapping[str, Runs], seeds: Mapping[str, dict[str, Any]]) -> Claim:
    t = _table(results, seeds)
    F, delta = CLOSE_TO_CEN, TABLE_RESOLUTION
    ev: dict[str, Any] = {
        "criterion": (
            "f = (mean COO - CEN) / (DEC - CEN) for (a) and (b); margin = "
            f"min over (a), (b) of min((F - f) / F, (f + delta) / delta), F = {F:g}, "
            f"delta = {delta:g}: 1 at f = 0, 0 at f = F (not close to CEN) or at f = -delta "
            "(below CEN)"
        ),
        "CEN": t.cen,
        "DEC": t.dec,
    }
    subs = []
    if t.gap > 0:
        for c in _Costs:
            f, per_seed = t.fraction(c), t.fractions(c)
            m = min((F - f) / F, (f + delta) / delta)
            subs.append(m)
            ev[f"COO({c}) mean"] = float(t.coo[c].mean())
            ev[f"COO({c}) gap fraction"] = f
            ev[f"COO({c}) gap fraction range over seeds"] = [
                float(per_seed.min()),
                float(per_seed.max()),
            ]
            ev[f"COO({c}) sub-margin"] = m
    else:
        ev["note"] = _NO_GAP
    return Claim(
        2,
        "COO lies between CEN and DEC and is close to CEN.",
        "Notice that the overall results achieved through autonomous coalition formation are "
        "in between those relative to CEN and DEC. Indeed, they show a sensible improvement "
        "w.r.t. the DEC controller, by actually performing comparably to the CEN controller.",
        min(subs) if subs else -1.0,
        {"close_to_cen": F, "table_resolution": delta},
        ev,
    )


def _claim_b_below_a(results: Mapping[str, Runs], seeds: Mapping[str, dict[str, Any]]) -> Claim:
    t = _table(results, seeds)
    delta = TABLE_RESOLUTION
    a, b = t.coo["a"], t.coo["b"]
    ev: dict[str, Any] = {
        "criterion": (
            "d = (mean COO(a) - mean COO(b)) / (DEC - CEN); margin = (d - delta) / delta, "
            f"delta = {delta:g}: 0 when (b) is below (a) by one printed unit of Table I"
        ),
        "COO(a) mean": float(a.mean()),
        "COO(b) mean": float(b.mean()),
    }
    margin = -1.0
    if t.gap > 0:
        d = float((a.mean() - b.mean()) / t.gap)
        margin = (d - delta) / delta
        ev["gap fraction d"] = d
    else:
        ev["note"] = _NO_GAP
    if len(a) == len(b) and len(a) > 1:
        # the same seed number gives the same first pairings; how often does (b) still win?
        ev["seeds with COO(b) < COO(a)"] = f"{int(np.sum(b < a))}/{len(a)}"
        ev["COO(a) std"], ev["COO(b) std"] = float(a.std(ddof=1)), float(b.std(ddof=1))
    return Claim(
        3,
        "COO(b) < COO(a): the link-count index costs less performance.",
        "Table I: COO (a) 1.51, COO (b) 1.46 (x 10^4).",
        margin,
        {"table_resolution": delta},
        ev,
    )


def shapley_table(result: SimulationResult) -> list[dict[str, Any]]:
    """Return the CIR mergers: J's, phi's (eq. (13)) and side payments, one dict per event."""
    rows = []
    for e in result.events:
        if e.merged:
            rows.append(
                {
                    "step": e.step,
                    "P1": list(e.p1),
                    "P2": list(e.p2),
                    "J1": e.J1,
                    "J2": e.J2,
                    "J12": e.J12,
                    "phi1": e.phi1,
                    "phi2": e.phi2,
                    "side_payment1": e.side_payment1,
                    "side_payment2": e.side_payment2,
                }
            )
    return rows


def _allocation_violation(rows: Sequence[Mapping[str, Any]]) -> float:
    """Largest relative violation of eq. (13)-(14) on the mergers (0 if none).

    Per merger, relative to ``|J1| + |J2|``: ``|phi1 + phi2 - J12|`` (efficiency),
    ``phi_i - J_i`` where positive (individual rationality), and
    ``|side_payment1 + side_payment2|`` (payments cancel).
    """
    worst = 0.0
    for r in rows:
        scale = abs(r["J1"]) + abs(r["J2"]) or 1.0
        v = max(
            abs(r["phi1"] + r["phi2"] - r["J12"]),
            r["phi1"] - r["J1"],
            r["phi2"] - r["J2"],
            abs(r["side_payment1"] + r["side_payment2"]),
        )
        worst = max(worst, v / scale)
    return worst


def _cir_run(coo: SimulationResult, cir: SimulationResult) -> tuple[float, dict[str, Any]]:
    """Claim 4 on one COO/CIR pair: margin and evidence."""
    gap = _level_gap(coo)
    same_shape = coo.states.shape == cir.states.shape
    dx = float(np.max(np.abs(coo.states - cir.states))) / gap if same_shape else math.inf
    m_traj = (
        -1.0
        if not same_shape
        else _log_margin(TRAJECTORY_TOL / dx if dx > 0 else math.inf, _DECADES_EXACT)
    )
    rows = shapley_table(cir)
    v = _allocation_violation(rows)
    m_alloc = _log_margin(ALLOCATION_TOL / v if v > 0 else math.inf, _DECADES_EXACT)
    ev = {
        "max state difference / gap": dx,
        "same structure": same_shape and bool(np.array_equal(coo.players, cir.players)),
        "same decisions": [e.merged for e in coo.events] == [e.merged for e in cir.events],
        "mergers": len(rows),
        "max relative allocation violation": v,
        "trajectory sub-margin": m_traj,
        "allocation sub-margin": m_alloc,
        "table": rows,
    }
    return min(m_traj, m_alloc), ev


def _claim_cir(results: Mapping[str, Runs]) -> Claim:
    ev: dict[str, Any] = {
        "criterion": (
            "D = max_k,i |x_CIR - x_COO| / |x-bar - x0|; v = largest relative violation of "
            "phi1 + phi2 = J12, phi_i <= J_i and payment1 + payment2 = 0 over CIR's mergers; "
            f"margin = min over (a), (b) of mean over seeds of min(L(tol_x / D), L(tol_J / v)), "
            f"L(r) = clip(log10(r) / 3, -1, 1), tol_x = {TRAJECTORY_TOL:g}, "
            f"tol_J = {ALLOCATION_TOL:g}"
        )
    }
    subs = []
    for c in _Costs:
        coo, cir = _runs(results, f"COO({c})"), _runs(results, f"CIR({c})")
        if len(coo) != len(cir):
            raise ValueError(
                f"COO({c}) has {len(coo)} runs and CIR({c}) {len(cir)}; they must pair by seed"
            )
        per = [_cir_run(a, b) for a, b in zip(coo, cir, strict=True)]
        subs.append(float(np.mean([m for m, _ in per])))
        for k, v in per[0][1].items():  # the figures' run (first seed)
            ev[f"({c}) {k}"] = v
        if len(per) > 1:
            ev[f"({c}) margin per seed"] = [m for m, _ in per]
    return Claim(
        4,
        "CIR trajectories coincide with COO's; "
        "CIR differs only in the a-posteriori Shapley allocation.",
        "Plots relative to the CIR criterion coincide with the ones relative to the COO "
        "algorithm [...]. Indeed, the effect of the application of the CIR criterion is seen "
        "on an a posteriori cost redistribution. (footnote to Fig. 1)",
        min(subs),
        {"trajectory_tol": TRAJECTORY_TOL, "allocation_tol": ALLOCATION_TOL},
        ev,
    )


def _cooperation_run(r: SimulationResult) -> tuple[float, dict[str, Any]]:
    """Claim 5 on one COO run: margin and evidence."""
    xbar = float(r.config["setpoint"])
    gap = _level_gap(r)
    M = r.states.shape[1]
    # error seen when the step's structure acts, relative to the initial error sqrt(M)*gap
    err = np.linalg.norm(r.states[:-1] - xbar, axis=1) / (math.sqrt(M) * gap)
    links = r.n_enabled_links.astype(float)
    T = len(links)
    active = np.flatnonzero(links > 0)
    last = int(active[-1]) if active.size else -1
    # cooperation falls with the error: more links go with more error, step pair by step pair
    falls = _concordance(links, err, REACHED_FRACTION)
    # decentralized at the end: the fraction of the run after the last enabled link
    ends_dec = (T - 1 - last) / T
    margin = min(falls, ends_dec)
    half = T // 2
    return margin, {
        "concordance(links, error)": falls,
        "fraction of the run decentralized at the end": ends_dec,
        "spearman(error, links)": _spearman(_at_noise(err), links),
        "mean links first/second half": [float(links[:half].mean()), float(links[half:].mean())],
        "links at last step": int(links[-1]),
        "last step with links": last if active.size else None,
    }


def _claim_cooperation_falls(results: Mapping[str, Runs]) -> Claim:
    ev: dict[str, Any] = {
        "criterion": (
            "e_k = ||x(k) - x-bar|| / ||x(0) - x-bar||, n_k = enabled links at step k; "
            "C = mean over step pairs with n_k != n_l of sign(n_l - n_k) * "
            f"w(e_l - e_k), w(v) = sign(v) clip((|v| - nu) / (eta - nu), 0, 1), "
            f"eta = {REACHED_FRACTION:g}, nu = {LEVEL_NOISE:g}; "
            "E = (T - 1 - last step with a link) / T; margin = min over (a), (b) of mean over "
            "seeds of min(C, E): positive iff cooperation is higher where the error is higher "
            "and no link is enabled at the last step (0 if COO never cooperates)"
        )
    }
    subs = []
    for c in _Costs:
        per = [_cooperation_run(r) for r in _runs(results, f"COO({c})")]
        subs.append(float(np.mean([m for m, _ in per])))
        for k, v in per[0][1].items():
            ev[f"({c}) {k}"] = v
        if len(per) > 1:
            ev[f"({c}) margin per seed"] = [m for m, _ in per]
    return Claim(
        5,
        "Cooperation falls as the error falls, and the structure ends decentralized.",
        "As the error decreases, so decreases the cooperation rate. [...] Hence, the active "
        "coordination among agents is reduced until the structure of the overall control "
        "corresponds to a decentralized architecture once the setpoint is reached.",
        min(subs),
        {"error_resolution": REACHED_FRACTION, "level_noise": LEVEL_NOISE},
        ev,
    )


def _distance_run(r: SimulationResult) -> tuple[float, dict[str, Any]]:
    """Claim 6 on one COO run: margin and evidence."""
    d = _hop_distance(r)
    err = np.abs(r.states[-1] - float(r.config["setpoint"])) / _level_gap(r)
    margin = _concordance(d.astype(float), err, REACHED_FRACTION)
    per_d = [float(err[d == k].mean()) for k in range(int(d.max()) + 1) if np.any(d == k)]
    return margin, {
        "concordance(distance, error)": margin,
        "mean error / gap by distance": per_d,
        "spearman(distance, error)": _spearman(d.astype(float), _at_noise(err)),
    }


def _claim_distance(results: Mapping[str, Runs]) -> Claim:
    ev: dict[str, Any] = {
        "criterion": (
            "e_i = |x_i(T) - x-bar| / |x-bar - x0|, d_i = hops from the source; margin = min over "
            "(a), (b) of mean over seeds of the mean over node pairs with d_i != d_j of "
            f"sign(d_j - d_i) * w(e_j - e_i), w(v) = sign(v) clip((|v| - nu) / (eta - nu), 0, 1), "
            f"eta = {REACHED_FRACTION:g}, nu = {LEVEL_NOISE:g}: +1 if every farther node has an "
            "error larger by eta, 0 if the errors are flat to within nu"
        )
    }
    subs = []
    for c in _Costs:
        per = [_distance_run(r) for r in _runs(results, f"COO({c})")]
        subs.append(float(np.mean([m for m, _ in per])))
        for k, v in per[0][1].items():
            ev[f"({c}) {k}"] = v
        if len(per) > 1:
            ev[f"({c}) margin per seed"] = [m for m, _ in per]
    return Claim(
        6,
        "COO's steady-state error grows with the distance from the source.",
        "the closer a subsystem is located to the external water inflow, the smaller is its "
        "final steady state error.",
        min(subs),
        {"error_resolution": REACHED_FRACTION, "level_noise": LEVEL_NOISE},
        ev,
    )


def _claim_ordering(results: Mapping[str, Runs], seeds: Mapping[str, dict[str, Any]]) -> Claim:
    t = _table(results, seeds)
    delta = TABLE_RESOLUTION
    ev: dict[str, Any] = {
        "criterion": (
            "f = (J - CEN) / (DEC - CEN) of the seed means; margin = min((f_b - delta), "
            f"(f_a - f_b - delta), (1 - f_a - delta)) / delta, delta = {delta:g}: each "
            "consecutive pair of Table I apart by at least one printed unit"
        ),
        "CEN": t.cen,
        "COO(b) mean": float(t.coo["b"].mean()),
        "COO(a) mean": float(t.coo["a"].mean()),
        "DEC": t.dec,
        "COO(b) min": float(t.coo["b"].min()),
        "COO(a) max": float(t.coo["a"].max()),
    }
    margin = -1.0
    if t.gap > 0:
        fa, fb = t.fraction("a"), t.fraction("b")
        steps = {"CEN < COO(b)": fb, "COO(b) < COO(a)": fa - fb, "COO(a) < DEC": 1.0 - fa}
        subs = {k: (v - delta) / delta for k, v in steps.items()}
        ev["sub-margins"] = subs
        margin = min(subs.values())
    else:
        ev["note"] = _NO_GAP
    return Claim(
        7,
        "Table I's ordering CEN < COO(b) < COO(a) < DEC holds.",
        "Table I: CEN 1.40, DEC 4.68, COO (a) 1.51, COO (b) 1.46 (x 10^4).",
        margin,
        {"table_resolution": delta},
        ev,
    )


#: Which results each claim reads (CIR only for claim 4).
NEEDS: Mapping[int, tuple[str, ...]] = {
    1: ("DEC",),
    2: ("CEN", "DEC", "COO(a)", "COO(b)"),
    3: ("CEN", "DEC", "COO(a)", "COO(b)"),
    4: ("COO(a)", "COO(b)", "CIR(a)", "CIR(b)"),
    5: ("COO(a)", "COO(b)"),
    6: ("COO(a)", "COO(b)"),
    7: ("CEN", "DEC", "COO(a)", "COO(b)"),
}


def evaluate_claims(
    results: Mapping[str, Runs],
    seed_summaries: Mapping[str, dict[str, Any]] | None = None,
    ids: Sequence[int] | None = None,
) -> list[Claim]:
    """Measure the seven claims of Section V.

    Parameters
    ----------
    results
        Results keyed by label: ``'CEN'``, ``'DEC'``, ``'COO(a)'``,
        ``'COO(b)'``, ``'CIR(a)'``, ``'CIR(b)'``. A COO or CIR entry may be a
        sequence of runs, one per pairing seed (CIR paired with COO by position).
    seed_summaries
        Optional :func:`coal.study.seeds.seed_summary` dicts keyed by label
        (``'COO(a)'``, ``'COO(b)'``); only ``table_cost`` and
        ``accumulated_cost`` (or ``accumulated_cost_with_chi``) are read. When
        given, the cost claims (2, 3, 7) use their seed mean instead of the
        runs' costs.
    ids
        Measure only these claims (default: all seven); e.g. the calibration
        and a sweep without CIR runs skip claim 4.

    Returns
    -------
    list of Claim
        The claims, in order of id; ``claim.passed`` is ``claim.margin > 0``.

    Raises
    ------
    ValueError
        If a result that a requested claim reads is missing, or COO and CIR
        have different numbers of seed runs.

    """
    wanted = sorted(set(ids)) if ids is not None else list(NEEDS)
    unknown = [i for i in wanted if i not in NEEDS]
    if unknown:
        raise ValueError(f"unknown claim ids {unknown}; allowed: 1-7")
    needed = {k for i in wanted for k in NEEDS[i]}
    missing = [k for k in REQUIRED if k in needed and k not in results]
    if missing:
        raise ValueError(
            f"claims {wanted} need results for {', '.join(k for k in REQUIRED if k in needed)}; "
            f"missing: {', '.join(missing)}"
        )
    seeds = dict(seed_summaries or {})
    checks: dict[int, Callable[[], Claim]] = {
        1: lambda: _claim_dec(results),
        2: lambda: _claim_between(results, seeds),
        3: lambda: _claim_b_below_a(results, seeds),
        4: lambda: _claim_cir(results),
        5: lambda: _claim_cooperation_falls(results),
        6: lambda: _claim_distance(results),
        7: lambda: _claim_ordering(results, seeds),
    }
    return [checks[i]() for i in wanted]


def claim_margins(
    results: Mapping[str, Runs],
    seed_summaries: Mapping[str, dict[str, Any]] | None = None,
    ids: Sequence[int] | None = None,
) -> dict[int, float]:
    """Return the signed margin of each claim, keyed by id; positive iff it holds.

    The same computation as :func:`evaluate_claims` (same parameters, same
    errors), without the evidence. The margins are scale-free: invariant to
    multiplying every cost by a constant and to an affine change of the level
    unit (``setpoint``, ``initial_state`` and the states together).
    """
    return {c.id: c.margin for c in evaluate_claims(results, seed_summaries, ids)}


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{rounded(v):.6g}"  # rounding-level values (~1e-16) print as 0
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_fmt(x)}" for k, x in v.items()) + "}"
    return str(v)


def _verdict(c: Claim) -> str:
    return "PASS" if c.passed else "FAIL"


def _markdown(claims: Sequence[Claim]) -> str:
    lines = [
        "# Claims of Section V (Fele, Maestre & Camacho, ACC 2015)",
        "",
        f"{sum(c.passed for c in claims)}/{len(claims)} claims pass. Each claim has one "
        "continuous, scale-free margin; it holds iff its margin is positive "
        "(`coal.study.claims.claim_margins`).",
        "",
        "| # | claim | margin | result |",
        "|---|---|---:|---|",
    ]
    lines += [f"| {c.id} | {c.statement} | {c.margin:.4g} | {_verdict(c)} |" for c in claims]
    for c in claims:
        lines += ["", f"## Claim {c.id}: {_verdict(c)}", "", c.statement, "", f"> {c.quote}", ""]
        lines.append(f"Margin: **{c.margin:.6g}**")
        lines.append("")
        lines.append(f"Definition: {c.evidence.get('criterion', '')}")
        lines.append("")
        lines.append("Tolerance: " + ", ".join(f"{k} = {v:g}" for k, v in c.tolerance.items()))
        lines.append("")
        for k, v in c.evidence.items():
            if k == "criterion" or k.endswith(" table"):
                continue
            lines.append(f"- {k}: {_fmt(v)}")
        for k, rows in c.evidence.items():
            if not k.endswith(" table"):
                continue
            lines += [
                "",
                f"Mergers under CIR{k.split()[0]}: Shapley split (eq. (13)) and side payments",
                "",
            ]
            lines.append(
                "| step | P1 | P2 | J1* | J2* | J12* | phi1 | phi2 | payment 1 | payment 2 |"
            )
            lines.append("|---|---|---|---|---|---|---|---|---|---|")
            for r in rows:
                lines.append(
                    f"| {r['step']} | {r['P1']} | {r['P2']} | {r['J1']:.4g} | {r['J2']:.4g} | "
                    f"{r['J12']:.4g} | {r['phi1']:.4g} | {r['phi2']:.4g} | "
                    f"{r['side_payment1']:.4g} | {r['side_payment2']:.4g} |"
                )
    return "\n".join(lines) + "\n"


def write_claims(claims: Sequence[Claim], json_path: str | Path, md_path: str | Path) -> None:
    """Write the claims as JSON and as a Markdown report, each atomically."""
    # every float (margins and evidence) at the committed precision, which absorbs
    # cross-machine rounding (coal.study.precision); the verdicts use the exact margins
    payload = {
        "n_claims": len(claims),
        "n_passed": sum(c.passed for c in claims),
        "rule": "a claim holds iff its margin > 0",
        "margins": {str(c.id): c.margin for c in claims},
        "claims": [c.to_dict() for c in claims],
    }
    atomic_write_text(json_path, stable_json(payload))
    atomic_write_text(md_path, _markdown(claims))


def summary_label(d: Mapping[str, Any]) -> str:
    """Return the table label of a seed summary, e.g. ``'COO(b)'`` (see :mod:`coal.study.seeds`)."""
    return Scheme.of(d["scheme"], d.get("cost")).label
