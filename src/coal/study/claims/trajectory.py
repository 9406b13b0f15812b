"""The claims on trajectories: 1 (DEC), 4 (CIR = COO), 5 (cooperation falls), 6 (distance).

Levels are fractions of the initial gap ``|x-bar - x0|``. Each margin is computed on
one run (one pairing seed); :func:`coal.study.claims.base.evaluate` averages them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coal.results import SimulationResult
from coal.study.claims.base import (
    CIR,
    COO,
    DEC,
    ClaimSpec,
    SeedView,
    concordance,
    level_gap,
    log_margin,
)

__all__ = [
    "ALLOCATION_TOL",
    "CLAIM_1",
    "CLAIM_4",
    "CLAIM_5",
    "CLAIM_6",
    "GRADIENT_RESOLUTION",
    "REACHED_FRACTION",
    "SETTLED",
    "TRAJECTORY_TOL",
    "cooperation_margin",
    "distance_margin",
    "shapley_table",
]

#: Level resolution, as a fraction of the initial gap (0.0025 in the paper's setting): a
#: node "reaches the setpoint" when its final error is below it (claim 1). Below the line
#: width of Fig. 1, whose axis spans the gap.
REACHED_FRACTION = 0.01
#: Claim 5's "once the setpoint is reached": the error ``||x(k) - x-bar|| / ||x(0) - x-bar||``
#: has fallen below 2 %, i.e. the nodes are on average within twice claim 1's resolution.
SETTLED = 0.02
#: Claim 6's gradient: the least-squares line of final error on hop distance, over the
#: nodes other than the source, must rise by at least this fraction of the gap across
#: the hops it spans (claim 1's resolution: a rise below it is invisible in Fig. 1).
GRADIENT_RESOLUTION = REACHED_FRACTION
#: CIR and COO states "coincide" to this fraction of the initial gap: four decades above
#: the polished solver's 1e-10 agreement.
TRAJECTORY_TOL = 1e-6
#: Efficiency, individual rationality and payments cancel to this relative accuracy.
ALLOCATION_TOL = 1e-9
_DECADES_REACH = 2.0
_DECADES_EXACT = 3.0


def _final_errors(r: SimulationResult) -> NDArray[np.float64]:
    return np.asarray(
        np.abs(r.states[-1] - float(r.config["setpoint"])) / level_gap(r), dtype=float
    )


def _margin_1(v: SeedView) -> tuple[float, dict[str, Any]]:
    r = v.run(DEC)
    err = _final_errors(r)
    source = r.network.hop_distance == 0
    tau = REACHED_FRACTION
    top, others = float(err[source].max()), float(err[~source].min())
    m_top = log_margin(tau / top if top > 0 else math.inf, _DECADES_REACH)
    m_others = log_margin(others / tau, _DECADES_REACH)
    return min(m_top, m_others), {
        "reached": [int(i) for i in np.flatnonzero(err <= tau)],
        "top_left_final_error": top,
        "min_final_error_of_others": others,
    }


def shapley_table(result: SimulationResult) -> list[dict[str, Any]]:
    """Return the CIR mergers: J's, phi's (eq. (13)) and side payments, one dict per event."""
    return [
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
        for e in result.events
        if e.merged
    ]


def _allocation_violation(rows: Sequence[Mapping[str, Any]]) -> float:
    """Largest relative violation of eq. (13)-(14) over the mergers (0 if none)."""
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


def _margin_4(v: SeedView) -> tuple[float, dict[str, Any]]:
    subs: list[float] = []
    ev: dict[str, Any] = {}
    for c in ("a", "b"):
        coo, cir = v.run(COO[c]), v.run(CIR[c])
        same = coo.states.shape == cir.states.shape
        dx = float(np.max(np.abs(coo.states - cir.states))) / level_gap(coo) if same else math.inf
        m_traj = (
            -1.0
            if not same
            else log_margin(TRAJECTORY_TOL / dx if dx > 0 else math.inf, _DECADES_EXACT)
        )
        rows = shapley_table(cir)
        viol = _allocation_violation(rows)
        m_alloc = log_margin(ALLOCATION_TOL / viol if viol > 0 else math.inf, _DECADES_EXACT)
        subs.append(min(m_traj, m_alloc))
        ev[f"({c}) max state difference / gap"] = dx
        ev[f"({c}) mergers"] = len(rows)
        ev[f"({c}) max relative allocation violation"] = viol
        ev[f"({c}) table"] = rows
    return min(subs), ev


def cooperation_margin(r: SimulationResult) -> tuple[float, dict[str, Any]]:
    """Claim 5 on one COO run.

    ``e_k = ||x(k) - x-bar|| / ||x(0) - x-bar||`` is the error when step ``k``'s structure
    acts and ``n_k`` its enabled links. Three parts, the margin is their minimum:

    * ``C``: concordance of ``e`` with ``n`` over step pairs (more links where the error is
      higher), resolution ``REACHED_FRACTION``;
    * ``R = L(SETTLED / min_k e_k)`` (one decade to saturation): the error must fall below
      ``SETTLED``; negative if it never does;
    * ``D``: from the first step ``k*`` with ``e_k < SETTLED`` on, no link may be enabled:
      ``D = (T - k*) / T`` if none is, ``-(steps with links after k*) / (T - k*)`` if any is.
    """
    xbar = float(r.config["setpoint"])
    e = np.linalg.norm(r.states[:-1] - xbar, axis=1)
    e = e / e[0] if e[0] > 0 else e
    links = r.n_enabled_links.astype(float)
    T = len(links)
    C = concordance(links, e, REACHED_FRACTION)
    low = float(e.min())
    R = log_margin(SETTLED / low if low > 0 else math.inf, 1.0)
    below = np.flatnonzero(e < SETTLED)
    if below.size:
        k = int(below[0])
        linked = int(np.count_nonzero(links[k:] > 0))
        D = -linked / (T - k) if linked else (T - k) / T
    else:
        k, D = None, -1.0
    return min(C, R, D), {
        "concordance(links, error)": C,
        "smallest error": low,
        "first step below SETTLED": k,
        "decentralized part": D,
        "links at last step": int(links[-1]),
    }


def _margin_5(v: SeedView) -> tuple[float, dict[str, Any]]:
    parts = {c: cooperation_margin(v.run(COO[c])) for c in ("a", "b")}
    ev = {f"({c}) {k}": x for c, (_, d) in parts.items() for k, x in d.items()}
    return min(m for m, _ in parts.values()), ev


def distance_margin(distance: np.ndarray, final_error: np.ndarray) -> tuple[float, dict[str, Any]]:
    """Claim 6 on one run's final errors, among the nodes other than the source.

    ``C``: concordance of the final error with the hop distance (resolution
    ``REACHED_FRACTION``); ``G = clip((rise - rho) / rho, -1, 1)`` with ``rise`` the
    least-squares slope of error on distance times the span of distances, and ``rho =
    GRADIENT_RESOLUTION``. The margin is ``min(C, G)``: positive iff the farther nodes
    are worse and the gradient is real.
    """
    d = np.asarray(distance, dtype=float)
    err = np.asarray(final_error, dtype=float)
    keep = d > 0
    d, err = d[keep], err[keep]
    C = concordance(d, err, REACHED_FRACTION)
    if np.ptp(d) > 0:
        slope = float(np.polyfit(d, err, 1)[0])
        rise = slope * float(np.ptp(d))
    else:
        rise = 0.0
    rho = GRADIENT_RESOLUTION
    G = float(np.clip((rise - rho) / rho, -1.0, 1.0))
    per_d = [float(err[d == k].mean()) for k in np.unique(d)]
    return min(C, G), {
        "concordance(distance, error), non-source": C,
        "fitted rise over the hops": rise,
        "mean error / gap by distance (from 1 hop)": per_d,
    }


def _margin_6(v: SeedView) -> tuple[float, dict[str, Any]]:
    subs, ev = [], {}
    for c in ("a", "b"):
        r = v.run(COO[c])
        m, d = distance_margin(r.network.hop_distance, _final_errors(r))
        subs.append(m)
        ev.update({f"({c}) {k}": x for k, x in d.items()})
    return min(subs), ev


CLAIM_1 = ClaimSpec(
    id=1,
    statement="DEC: only the top-left node reaches the setpoint.",
    quote="the absence of communication in the DEC scheme prevents coordination: as a "
    "consequence the top-left subsystem is the only one that reaches the target steady state.",
    needs=(DEC,),
    reads="runs",
    tolerance={"reached_fraction": REACHED_FRACTION},
    criterion=(
        "e_i = |x_i(T) - x-bar| / |x-bar - x0|, s = the source node; margin = "
        "min(L(tau / e_s), L(min_{i != s} e_i / tau)), L(r) = clip(log10(r) / 2, -1, 1), "
        f"tau = {REACHED_FRACTION:g}"
    ),
    margin=_margin_1,
    cls="identity",
)

CLAIM_4 = ClaimSpec(
    id=4,
    statement="CIR trajectories coincide with COO's; "
    "CIR differs only in the a-posteriori Shapley allocation.",
    quote="Plots relative to the CIR criterion coincide with the ones relative to the COO "
    "algorithm [...]. Indeed, the effect of the application of the CIR criterion is seen on an "
    "a posteriori cost redistribution. (footnote to Fig. 1)",
    needs=(COO["a"], COO["b"], CIR["a"], CIR["b"]),
    reads="runs",
    tolerance={"trajectory_tol": TRAJECTORY_TOL, "allocation_tol": ALLOCATION_TOL},
    criterion=(
        "D = max_k,i |x_CIR - x_COO| / |x-bar - x0|; v = largest relative violation of "
        "phi1 + phi2 = J12, phi_i <= J_i and payment1 + payment2 = 0; margin = mean over seeds "
        "of min over (a), (b) of min(L(tol_x / D), L(tol_J / v)), L(r) = clip(log10(r) / 3, -1, 1)"
    ),
    margin=_margin_4,
    cls="identity",
)

CLAIM_5 = ClaimSpec(
    id=5,
    statement="Cooperation falls as the error falls, and the structure is decentralized from "
    "the step the setpoint is reached.",
    quote="As the error decreases, so decreases the cooperation rate. [...] Hence, the active "
    "coordination among agents is reduced until the structure of the overall control "
    "corresponds to a decentralized architecture once the setpoint is reached.",
    needs=(COO["a"], COO["b"]),
    reads="runs",
    tolerance={"settled": SETTLED, "error_resolution": REACHED_FRACTION},
    criterion=(
        "e_k = ||x(k) - x-bar|| / ||x(0) - x-bar||, n_k = enabled links; margin = mean over seeds "
        "of min over (a), (b) of min(C, R, D): C = concordance of e with n over step pairs "
        f"(resolution {REACHED_FRACTION:g}); R = clip(log10({SETTLED:g} / min e), -1, 1): the "
        f"error falls below {SETTLED:g}; D = (T - k*) / T if no link is enabled from the first "
        "step k* with e < SETTLED on, else minus the fraction of those steps with links"
    ),
    margin=_margin_5,
    cls="informative",
)

CLAIM_6 = ClaimSpec(
    id=6,
    statement="COO's steady-state error grows with the distance from the source "
    "(among the other nodes, beyond a stated resolution).",
    quote="the closer a subsystem is located to the external water inflow, the smaller is its "
    "final steady state error.",
    needs=(COO["a"], COO["b"]),
    reads="runs",
    tolerance={"gradient_resolution": GRADIENT_RESOLUTION, "error_resolution": REACHED_FRACTION},
    criterion=(
        "over the nodes other than the source: e_i = |x_i(T) - x-bar| / |x-bar - x0|, d_i = hops; "
        "C = concordance of e with d (resolution 0.01), rise = least-squares slope of e on d "
        f"times the span of d; margin = mean over seeds of min over (a), (b) of "
        f"min(C, clip((rise - rho) / rho, -1, 1)), rho = {GRADIENT_RESOLUTION:g}"
    ),
    margin=_margin_6,
    cls="informative",
)
