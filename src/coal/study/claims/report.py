"""The claims as written by the workflow: ``results/claims.json`` and ``results/claims.md``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from coal.results import atomic_write_text
from coal.study.claims.base import Claim, ClaimClass
from coal.study.precision import rounded, stable_json

__all__ = ["markdown", "write_claims"]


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


def markdown(claims: Sequence[Claim], classes: Mapping[int, ClaimClass]) -> str:
    """Return the Markdown report: a summary table, then each claim's definition and evidence."""
    lines: list[str] = [
        "# Claims of Section V (Fele, Maestre & Camacho, ACC 2015)",
        "",
        f"{sum(c.passed for c in claims)}/{len(claims)} claims pass. Each claim has one "
        "continuous, scale-free margin; it holds iff its margin is positive "
        "(`coal.study.claims.claim_margins`). Class: *identity* = holds by construction of the "
        "implementation (a check of the pipeline); *implied* = forced by Table I's four entries "
        "within 1 % under this run's table_cost reading; *informative* = neither "
        "(`coal.study.claims.classify`).",
        "",
        "| # | claim | class | margin | result |",
        "|---|---|---|---:|---|",
    ]
    lines += [
        f"| {c.id} | {c.statement} | {classes.get(c.id, '')} | {c.margin:.4g} | {_verdict(c)} |"
        for c in claims
    ]
    for c in claims:
        lines += ["", f"## Claim {c.id}: {_verdict(c)}", "", c.statement, "", f"> {c.quote}", ""]
        lines += [f"Margin: **{c.margin:.6g}**", ""]
        lines += [f"Definition: {c.evidence.get('criterion', '')}", ""]
        lines.append("Tolerance: " + ", ".join(f"{k} = {v:.4g}" for k, v in c.tolerance.items()))
        lines.append("")
        tables = {k: v for k, v in c.evidence.items() if k.endswith(" table")}
        for k, v in c.evidence.items():
            if k != "criterion" and k not in tables:
                lines.append(f"- {k}: {_fmt(v)}")
        for k, rows in tables.items():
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


def write_claims(
    claims: Sequence[Claim],
    json_path: str | Path,
    md_path: str | Path,
    classes: Mapping[int, ClaimClass] | None = None,
) -> None:
    """Write the claims as JSON and as a Markdown report, each atomically."""
    classes = dict(classes or {})
    payload = {
        "n_claims": len(claims),
        "n_passed": sum(c.passed for c in claims),
        "rule": "a claim holds iff its margin > 0",
        "margins": {str(c.id): c.margin for c in claims},
        "classes": {str(k): v for k, v in sorted(classes.items())},
        "claims": [c.to_dict() for c in claims],
    }
    atomic_write_text(json_path, stable_json(payload))
    atomic_write_text(md_path, markdown(claims, classes))
