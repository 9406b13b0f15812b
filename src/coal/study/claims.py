"""The seven claims of Section V, each checked numerically on simulation results.

Every claim is a :class:`Claim` with the statement it tests, the measured
evidence and whether it passed. The checks read only
:class:`~coal.results.SimulationResult` records (CEN, DEC, COO(a), COO(b),
CIR(a), CIR(b)) and, optionally, pairing-seed summaries from
:func:`coal.study.seeds.seed_summary`, so that the cost claims are checked over the
whole seed spread and not for one seed only.

Run as ``python -m coal.study.claims --results R.json ... [--seeds S.json ...]
--json claims.json --md claims.md``; the exit status is 1 if any claim fails.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coal.results import SimulationResult, atomic_write_text

__all__ = [
    "CLOSE_TO_CEN",
    "NEEDS",
    "REACHED_FRACTION",
    "REQUIRED",
    "TRAJECTORY_TOL",
    "Claim",
    "evaluate_claims",
    "main",
    "shapley_table",
    "write_claims",
]

#: Results every evaluation needs, by label.
REQUIRED: tuple[str, ...] = ("CEN", "DEC", "COO(a)", "COO(b)", "CIR(a)", "CIR(b)")
#: A node "reaches the setpoint" when its final error is below this fraction of
#: the initial gap |x-bar - x0| (1% of 0.25 = 2.5e-3 in the paper's setting).
REACHED_FRACTION = 0.01
#: "Close to CEN": COO recovers at least 90% of the DEC-CEN gap, i.e.
#: (COO - CEN) / (DEC - CEN) <= 0.1. Table I gives 0.034 (a) and 0.018 (b).
CLOSE_TO_CEN = 0.1
#: CIR and COO trajectories must agree to this absolute tolerance (levels ~0.5).
TRAJECTORY_TOL = 1e-9
_Costs = ("a", "b")


@dataclass(frozen=True)
class Claim:
    """One claim of Section V and its numeric check.

    Attributes
    ----------
    id
        1-7, in the order of the issue that lists them.
    statement
        The claim, paraphrasing the paper.
    evidence
        Measured numbers (JSON-serialisable), including the ``criterion``
        the claim was checked against.
    passed
        Whether the criterion holds.

    """

    id: int
    statement: str
    evidence: dict[str, Any]
    passed: bool

    def __post_init__(self) -> None:
        # numpy comparisons give np.bool_, which JSON cannot encode
        object.__setattr__(self, "passed", bool(self.passed))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON."""
        return asdict(self)


def _costs(
    label: str, results: Mapping[str, SimulationResult], seeds: Mapping[str, dict[str, Any]]
) -> list[float]:
    """Table I cost of ``label``: every seed's if a summary is given, else the one run."""
    s = seeds.get(label)
    if s is not None:
        key = (
            "accumulated_cost_with_chi"
            if s.get("table_cost") == "stage_plus_chi"
            else "accumulated_cost"
        )
        return [float(v) for v in s[key]]
    return [results[label].table_cost]


def _spearman(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Spearman rank correlation (average ranks for ties); 0 if either side is constant."""
    from scipy.stats import rankdata

    ra, rb = rankdata(a), rankdata(b)
    if np.ptp(ra) == 0 or np.ptp(rb) == 0:
        return 0.0
    return float(np.corrcoef(ra, rb)[0, 1])


def _grid_distance(result: SimulationResult) -> NDArray[np.int64]:
    """Hops from the source (top-left node) to every node of the G x G grid."""
    G = int(result.config["grid_size"])
    idx = np.arange(G * G)
    return np.asarray(idx // G + idx % G, dtype=np.int64)


def _claim_dec(results: Mapping[str, SimulationResult]) -> Claim:
    r = results["DEC"]
    xbar, x0 = float(r.config["setpoint"]), float(r.config["initial_state"])
    tol = REACHED_FRACTION * abs(xbar - x0)
    final_err = np.abs(r.states[-1] - xbar)
    reached = [int(i) for i in np.flatnonzero(final_err <= tol)]
    others = np.delete(np.arange(r.states.shape[1]), 0)
    drift = float(np.max(np.abs(r.states[:, others] - x0)))
    return Claim(
        1,
        "DEC: only the top-left node reaches the setpoint; the others stay at x0.",
        {
            "criterion": f"nodes with |x_i(T) - x-bar| <= {tol:g} are exactly [0]",
            "reached": reached,
            "top_left_final_error": float(final_err[0]),
            "min_final_error_of_others": float(final_err[others].min()),
            "max_drift_of_others_from_x0": drift,
        },
        reached == [0],
    )


def _claim_between(
    results: Mapping[str, SimulationResult], seeds: Mapping[str, dict[str, Any]]
) -> Claim:
    cen, dec = results["CEN"].table_cost, results["DEC"].table_cost
    ev: dict[str, Any] = {
        "criterion": (
            f"CEN < COO < DEC for every seed and (COO - CEN)/(DEC - CEN) <= {CLOSE_TO_CEN}"
        ),
        "CEN": cen,
        "DEC": dec,
    }
    ok = True
    for c in _Costs:
        vals = np.asarray(_costs(f"COO({c})", results, seeds))
        frac = (vals - cen) / (dec - cen)
        ev[f"COO({c}) range"] = [float(vals.min()), float(vals.max())]
        ev[f"COO({c}) max gap fraction"] = float(frac.max())
        ok &= bool(np.all(vals > cen) and np.all(vals < dec) and frac.max() <= CLOSE_TO_CEN)
    return Claim(2, "COO lies between CEN and DEC and is close to CEN.", ev, ok)


def _claim_b_below_a(
    results: Mapping[str, SimulationResult], seeds: Mapping[str, dict[str, Any]]
) -> Claim:
    a = np.asarray(_costs("COO(a)", results, seeds))
    b = np.asarray(_costs("COO(b)", results, seeds))
    ev: dict[str, Any] = {
        "criterion": "mean COO(b) < mean COO(a), and COO(b) < COO(a) for the figures' run",
        "COO(a) mean": float(a.mean()),
        "COO(b) mean": float(b.mean()),
        "figures' run": [results["COO(a)"].table_cost, results["COO(b)"].table_cost],
    }
    ok = bool(b.mean() < a.mean()) and results["COO(b)"].table_cost < results["COO(a)"].table_cost
    if len(a) == len(b) and len(a) > 1:
        # the same seed number gives the same first pairings; how often does (b) still win?
        ev["seeds with COO(b) < COO(a)"] = f"{int(np.sum(b < a))}/{len(a)}"
        ev["COO(a) std"], ev["COO(b) std"] = float(a.std(ddof=1)), float(b.std(ddof=1))
    return Claim(3, "COO(b) < COO(a): the link-count index costs less performance.", ev, ok)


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


def _claim_cir(results: Mapping[str, SimulationResult]) -> Claim:
    ev: dict[str, Any] = {
        "criterion": (
            f"max |x_CIR - x_COO| <= {TRAJECTORY_TOL:g}, identical structures and decisions; "
            "phi1 + phi2 = J12 and phi_i <= J_i on every merger"
        )
    }
    ok = True
    for c in _Costs:
        coo, cir = results[f"COO({c})"], results[f"CIR({c})"]
        same_shape = coo.states.shape == cir.states.shape
        dx = float(np.max(np.abs(coo.states - cir.states))) if same_shape else float("inf")
        same_players = same_shape and bool(np.array_equal(coo.players, cir.players))
        same_decisions = [e.merged for e in coo.events] == [e.merged for e in cir.events]
        rows = shapley_table(cir)
        eff = max(
            (abs(r["phi1"] + r["phi2"] - r["J12"]) / max(abs(r["J12"]), 1.0) for r in rows),
            default=0.0,
        )
        rational = all(r["phi1"] <= r["J1"] + 1e-9 and r["phi2"] <= r["J2"] + 1e-9 for r in rows)
        pay = max((abs(r["side_payment1"] + r["side_payment2"]) for r in rows), default=0.0)
        ev[f"({c}) max state difference"] = dx
        ev[f"({c}) same structure"] = same_players
        ev[f"({c}) same decisions"] = same_decisions
        ev[f"({c}) mergers"] = len(rows)
        ev[f"({c}) max relative efficiency gap"] = eff
        ev[f"({c}) individually rational"] = rational
        ev[f"({c}) max |side_payment1 + side_payment2|"] = pay
        ev[f"({c}) table"] = rows
        ok &= dx <= TRAJECTORY_TOL and same_players and same_decisions and eff <= 1e-9 and rational
        ok &= pay <= 1e-6 * max((abs(r["J12"]) for r in rows), default=1.0)
        ok &= len(rows) > 0  # a table of no mergers shows nothing
    return Claim(
        4,
        "CIR trajectories coincide with COO's; "
        "CIR differs only in the a-posteriori Shapley allocation.",
        ev,
        ok,
    )


def _claim_cooperation_falls(results: Mapping[str, SimulationResult]) -> Claim:
    ev: dict[str, Any] = {
        "criterion": (
            "Spearman rank correlation between the total squared error and the enabled links "
            "per step > 0, fewer links in the second half than in the first, "
            "0 links at the last step"
        )
    }
    ok = True
    for c in _Costs:
        r = results[f"COO({c})"]
        xbar = float(r.config["setpoint"])
        err = np.sum(
            (r.states[:-1] - xbar) ** 2, axis=1
        )  # error seen when the step's structure acts
        links = r.n_enabled_links.astype(float)
        half = len(links) // 2
        rho = _spearman(err, links)
        active = np.flatnonzero(links > 0)
        ev[f"({c}) spearman(error, links)"] = rho
        ev[f"({c}) mean links first/second half"] = [
            float(links[:half].mean()),
            float(links[half:].mean()),
        ]
        ev[f"({c}) links at last step"] = int(links[-1])
        ev[f"({c}) last step with links"] = int(active[-1]) if active.size else None
        ok &= rho > 0.0 and links[:half].mean() > links[half:].mean() and links[-1] == 0
    return Claim(
        5,
        "Cooperation falls as the error falls, and the structure ends decentralized.",
        ev,
        ok,
    )


def _claim_distance(results: Mapping[str, SimulationResult]) -> Claim:
    ev: dict[str, Any] = {
        "criterion": (
            "final |x_i - x-bar| averaged per hop distance from the source is non-decreasing, "
            "farthest > nearest, and Spearman(distance, error) > 0.5"
        )
    }
    ok = True
    for c in _Costs:
        r = results[f"COO({c})"]
        d = _grid_distance(r)
        err = np.abs(r.states[-1] - float(r.config["setpoint"]))
        per_d = [float(err[d == k].mean()) for k in range(int(d.max()) + 1)]
        rho = _spearman(d.astype(float), err)
        monotone = bool(np.all(np.diff(per_d) >= -1e-12))
        ev[f"({c}) mean error by distance"] = per_d
        ev[f"({c}) spearman(distance, error)"] = rho
        ok &= monotone and per_d[-1] > per_d[0] and rho > 0.5
    return Claim(
        6,
        "COO's steady-state error grows with the distance from the source.",
        ev,
        ok,
    )


def _claim_ordering(
    results: Mapping[str, SimulationResult], seeds: Mapping[str, dict[str, Any]]
) -> Claim:
    cen, dec = results["CEN"].table_cost, results["DEC"].table_cost
    a = np.asarray(_costs("COO(a)", results, seeds))
    b = np.asarray(_costs("COO(b)", results, seeds))
    ok = bool(cen < b.mean() < a.mean() < dec and cen < b.min() and a.max() < dec)
    return Claim(
        7,
        "Table I's ordering CEN < COO(b) < COO(a) < DEC holds.",
        {
            "criterion": "CEN < mean COO(b) < mean COO(a) < DEC, and every seed inside (CEN, DEC)",
            "CEN": cen,
            "COO(b) mean": float(b.mean()),
            "COO(a) mean": float(a.mean()),
            "DEC": dec,
            "COO(b) min": float(b.min()),
            "COO(a) max": float(a.max()),
        },
        ok,
    )


#: Which results each claim reads (CIR only for claim 4).
NEEDS: Mapping[int, tuple[str, ...]] = {
    1: ("DEC",),
    2: ("CEN", "DEC", "COO(a)", "COO(b)"),
    3: ("COO(a)", "COO(b)"),
    4: ("COO(a)", "COO(b)", "CIR(a)", "CIR(b)"),
    5: ("COO(a)", "COO(b)"),
    6: ("COO(a)", "COO(b)"),
    7: ("CEN", "DEC", "COO(a)", "COO(b)"),
}


def evaluate_claims(
    results: Mapping[str, SimulationResult],
    seed_summaries: Mapping[str, dict[str, Any]] | None = None,
    ids: Sequence[int] | None = None,
) -> list[Claim]:
    """Check the seven claims of Section V.

    Parameters
    ----------
    results
        Results keyed by label: ``'CEN'``, ``'DEC'``, ``'COO(a)'``,
        ``'COO(b)'``, ``'CIR(a)'``, ``'CIR(b)'``.
    seed_summaries
        Optional :func:`coal.study.seeds.seed_summary` dicts keyed by label
        (``'COO(a)'``, ``'COO(b)'``); the cost claims then hold over every seed.
    ids
        Check only these claims (default: all seven); e.g. the calibration
        screens candidates with the claims that need no CIR run.

    Returns
    -------
    list of Claim
        The claims, in order of id.

    Raises
    ------
    ValueError
        If a result that a requested claim reads is missing.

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


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def _markdown(claims: Sequence[Claim]) -> str:
    lines = [
        "# Claims of Section V (Fele, Maestre & Camacho, ACC 2015)",
        "",
        f"{sum(c.passed for c in claims)}/{len(claims)} claims pass.",
        "",
        "| # | claim | result |",
        "|---|---|---|",
    ]
    lines += [f"| {c.id} | {c.statement} | {'PASS' if c.passed else 'FAIL'} |" for c in claims]
    for c in claims:
        lines += ["", f"## Claim {c.id}: {'PASS' if c.passed else 'FAIL'}", "", c.statement, ""]
        lines.append(f"Criterion: {c.evidence.get('criterion', '')}")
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
    payload = {
        "n_claims": len(claims),
        "n_passed": sum(c.passed for c in claims),
        "claims": [c.to_dict() for c in claims],
    }
    atomic_write_text(json_path, json.dumps(payload, indent=1) + "\n")
    atomic_write_text(md_path, _markdown(claims))


def _label_of_summary(d: Mapping[str, Any]) -> str:
    return str(d["scheme"]).upper() + (f"({d['cost']})" if d.get("cost") else "")


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: evaluate the claims from result files and write the reports.

    Returns
    -------
    int
        0 if every claim passes, 1 if any fails, 2 on bad input.

    """
    parser = argparse.ArgumentParser(
        prog="python -m coal.study.claims", description="Check the seven claims of Section V."
    )
    parser.add_argument("--results", nargs="+", required=True, help="SimulationResult JSON files")
    parser.add_argument(
        "--seeds", nargs="*", default=[], help="seed summary JSON files (coal seeds)"
    )
    parser.add_argument("--json", required=True, help="output claims JSON")
    parser.add_argument("--md", required=True, help="output claims Markdown")
    args = parser.parse_args(argv)
    try:
        results = {}
        for p in args.results:
            r = SimulationResult.from_json(p)
            results[r.label] = r
        summaries = {}
        for p in args.seeds:
            with Path(p).open() as fh:
                d = json.load(fh)
            summaries[_label_of_summary(d)] = d
        claims = evaluate_claims(results, summaries)
    except (OSError, ValueError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    write_claims(claims, args.json, args.md)
    failed = [c for c in claims if not c.passed]
    print(f"{len(claims) - len(failed)}/{len(claims)} claims pass")
    if failed:
        print(
            "failed: " + ", ".join(f"claim {c.id} ({c.statement})" for c in failed), file=sys.stderr
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
