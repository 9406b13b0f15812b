"""summary.md, and the generated block of the docs and the README (between markers)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["README_END", "README_START", "markdown"]

#: Markers between which docs/guide/identification.md (and the README) carry the block.
README_START = "<!-- identification:start -->"
README_END = "<!-- identification:end -->"

_CLAIM_NAMES = {
    1: "DEC: only the source node reaches the setpoint",
    2: "COO between CEN and DEC, close to CEN",
    3: "COO(b) < COO(a) in stage cost",
    4: "CIR trajectories = COO's (checked by the pipeline)",
    5: "cooperation falls; decentralized once the error settles",
    6: "final error grows with hop distance (non-source nodes)",
    7: "ordering CEN < COO(b) < COO(a) < DEC (table cost)",
}


def _pct(v: Any) -> str:
    return "" if not isinstance(v, float) else f"{100 * v:+.2f} %"


def markdown(s: Mapping[str, Any], preset: str) -> str:
    """Return the census's summary as Markdown, every number from ``s`` (summary.json)."""
    tol = s["tolerance"]
    lines = [
        f"**Census `{preset}`**: {s['cells']} cells ({s['rows']} rows: each cell under both "
        f"table_cost readings), {s['plants']} anchored plants, {s['runs']} closed-loop runs. "
        "Rows by status: " + ", ".join(f"{k} {v}" for k, v in s["rows by status"].items()) + ".",
        "",
        f"- Within {100 * tol:g} % of Table I on all four entries: **{s['consistent']['rows']} "
        f"rows** ({s['consistent']['cells']} cells).",
        f"- At Table I's printed precision (all four print as 1.40, 4.68, 1.51, 1.46): "
        f"**{s['printed']['rows']} rows** ({s['printed']['cells']} cells).",
    ]
    c = s.get("closest")
    if c:
        choice = ", ".join(
            f"{k} {c[k]}" for k in c if k not in ("max_abs_err", "err_COO(a)", "err_COO(b)")
        )
        lines.append(
            f"- Closest reading: {choice}; max error {_pct(c['max_abs_err'])} "
            f"(COO(a) {_pct(c['err_COO(a)'])}, COO(b) {_pct(c['err_COO(b)'])})."
        )
    lines += [
        "",
        f"| claim | class (1 % box) | verdict on the {100 * tol:g} % set "
        "| verdict at printed precision |",
        "|---|---|---|---|",
    ]
    for i in sorted(_CLAIM_NAMES):
        cls = ", ".join(f"{v} ({k})" for k, v in s["classes"][str(i)].items())
        v1 = s["verdicts (1 %)"].get(str(i))
        vp = s["verdicts (printed)"].get(str(i))
        w1 = f"{v1['holds']}/{v1['of']}: {v1['word']}" if v1 else "not measured per cell"
        wp = f"{vp['holds']}/{vp['of']}: {vp['word']}" if vp else "not measured per cell"
        lines.append(f"| {i}. {_CLAIM_NAMES[i]} | {cls} | {w1} | {wp} |")
    lines += [
        "",
        f"What the {100 * tol:g} % set pins down (values of each parameter among its readings):",
        "",
    ]
    lines += ["| parameter | consistent values | lattice values |", "|---|---|---|"]
    for k, v in s["pinned (1 %)"].items():
        lines.append(
            f"| {k} | {', '.join(map(str, v['consistent values'])) or '—'} | "
            f"{', '.join(map(str, v['lattice values']))} |"
        )
    sp = s["splits (1 %)"]
    lines += [
        "",
        f"Splits of the informative claims on the {100 * tol:g} % set with Holm-adjusted Fisher "
        f"p < 0.05: {len(sp)} of {s['split tests (1 %)']} tests.",
    ]
    for t in sp[:12]:
        lines.append(
            f"- claim {t['claim']}, {t['parameter']} = {t['value']}: holds on "
            f"{t['holds_at'][0]}/{t['holds_at'][1]} there, {t['holds_elsewhere'][0]}/"
            f"{t['holds_elsewhere'][1]} elsewhere (p_Holm = {t['p_holm']:.2g})"
        )
    an = s.get("anova")
    if an and an.get("main"):
        lines += [
            "",
            f"Functional ANOVA of {an['response']} over the stage-1 lattice ({an['rows']} rows), "
            "main effects (fraction of variance): "
            + ", ".join(f"{k} {v:.3f}" for k, v in an["main"].items())
            + ".",
        ]
    return "\n".join(lines) + "\n"
