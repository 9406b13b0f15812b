"""Verdicts from a census: exact counts over the lattice, Fisher exact tests with Holm.

Over a lattice a fraction is exact: the only sampling noise left is that of the
random-pairing seeds, which each row carries (``seeds``, ``COO(.) std``). For each
informative claim and each parameter value that splits the consistent set, a Fisher
exact test (holds/fails x value/other values) is reported, with Holm's correction over
all the splits reported. The words are computed from the numbers (:func:`word`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from scipy.stats import fisher_exact

from coal.study.claims import CLAIMS
from coal.study.claims.classify import classify
from coal.study.identification.anchors import printed
from coal.study.identification.cells import CLAIM_IDS
from coal.study.identification.lattice import CELL_AXES, value_order

__all__ = [
    "ALL_BUT",
    "SPLIT_AXES",
    "classes_on",
    "consistent",
    "holm",
    "pinned",
    "splits",
    "summary",
    "word",
]

#: "Robust" allows at most this many consistent readings where the claim fails.
ALL_BUT = 0
#: Parameters that may split a claim's verdict.
SPLIT_AXES: tuple[str, ...] = (*CELL_AXES, "table_cost")
#: Relative half-width of Table I's printing (3 significant digits) at its smallest entry.
PRINTED_REL = 0.005 / 1.40


def _ok(r: Mapping[str, Any]) -> bool:
    return r.get("status") == "ok" and isinstance(r.get("max_abs_err"), float)


def consistent(rows: Sequence[Mapping[str, Any]], tol: float) -> list[Mapping[str, Any]]:
    """Rows within ``tol`` of Table I on all four entries."""
    return [r for r in rows if _ok(r) and r["max_abs_err"] <= tol]


def at_printed(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """Rows whose four entries print as Table I prints them."""
    return [r for r in rows if _ok(r) and r.get("printed") is True]


def word(holds: int, n: int) -> str:
    """Return the verdict's word, computed from the counts."""
    if n == 0:
        return "undecided: the consistent set is empty"
    if holds == n:
        return "robust: holds on every consistent reading"
    if n - holds <= ALL_BUT:
        return f"robust: holds on all but {n - holds} consistent readings"
    if holds == 0:
        return "fails on every consistent reading"
    return f"depends on the reading: holds on {holds} of {n}"


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the input order."""
    m = len(pvalues)
    order = sorted(range(m), key=lambda i: pvalues[i])
    adj = [0.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        adj[i] = running
    return adj


def splits(rows: Sequence[Mapping[str, Any]], claims: Sequence[int]) -> list[dict[str, Any]]:
    """Fisher exact tests of every (claim, parameter value) split of ``rows``, Holm-adjusted."""
    tests: list[dict[str, Any]] = []
    for i in claims:
        col = f"claim_{i}"
        holds = [bool(r[col] > 0) for r in rows]
        for axis in SPLIT_AXES:
            values = sorted({r[axis] for r in rows}, key=value_order)
            if len(values) < 2:
                continue
            for v in values:
                inside = [r[axis] == v for r in rows]
                a = sum(h and s for h, s in zip(holds, inside, strict=True))
                b = sum((not h) and s for h, s in zip(holds, inside, strict=True))
                c = sum(h and not s for h, s in zip(holds, inside, strict=True))
                d = sum((not h) and not s for h, s in zip(holds, inside, strict=True))
                if (a + c) == 0 or (b + d) == 0:
                    continue  # the claim does not vary: nothing to split
                p = float(fisher_exact([[a, b], [c, d]]).pvalue)
                tests.append(
                    {
                        "claim": i,
                        "parameter": axis,
                        "value": v,
                        "holds_at": [a, a + b],
                        "holds_elsewhere": [c, c + d],
                        "p": p,
                    }
                )
    for t, q in zip(tests, holm([t["p"] for t in tests]), strict=True):
        t["p_holm"] = q
    return tests


def classes_on(rows: Sequence[Mapping[str, Any]], rel: float) -> dict[int, dict[str, Any]]:
    """Each claim's class on the box of ``rel`` under each reading present in ``rows``."""
    readings = sorted({str(r["table_cost"]) for r in rows}) or ["stage", "stage_plus_chi"]
    return {i: dict(classify(CLAIMS[i], rel, readings)) for i in (*CLAIM_IDS, 4)}


def pinned(
    rows: Sequence[Mapping[str, Any]], lattice: Mapping[str, Sequence[Any]]
) -> dict[str, dict[str, Any]]:
    """For each parameter: the values in ``rows`` against the lattice's values."""
    out = {}
    for axis, values in lattice.items():
        seen = sorted({r[axis] for r in rows}, key=value_order)
        out[axis] = {
            "consistent values": seen,
            "lattice values": list(values),
            "pinned": len(seen) == 1,
            "excluded": [v for v in values if v not in seen],
        }
    return out


def _claim_verdicts(
    rows: Sequence[Mapping[str, Any]], classes: Mapping[int, Mapping[str, str]]
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for i in CLAIM_IDS:
        per_reading = {}
        for reading in sorted({str(r["table_cost"]) for r in rows}):
            sub = [r for r in rows if r["table_cost"] == reading]
            k = sum(1 for r in sub if r[f"claim_{i}"] > 0)
            cls = classes[i].get(reading, "informative")
            per_reading[reading] = {
                "class": cls,
                "holds": k,
                "of": len(sub),
                "word": word(k, len(sub))
                if cls == "informative"
                else f"{cls}: holds on {k} of {len(sub)}",
            }
        k = sum(1 for r in rows if r[f"claim_{i}"] > 0)
        out[str(i)] = {
            "holds": k,
            "of": len(rows),
            "word": word(k, len(rows)),
            "by reading": per_reading,
        }
    return out


def summary(
    rows: Sequence[Mapping[str, Any]],
    anchors: Sequence[Mapping[str, Any]],
    lattice: Mapping[str, Sequence[Any]],
    tol: float,
) -> dict[str, Any]:
    """Everything summary.json holds: counts, both consistent sets, classes, verdicts, splits."""
    cells = {tuple(r[k] for k in CELL_AXES) for r in rows}
    status: dict[str, int] = {}
    for r in rows:
        s = str(r["status"]).split(":")[0]
        status[s] = status.get(s, 0) + 1
    ok = [r for r in rows if _ok(r)]
    best = min(ok, key=lambda r: r["max_abs_err"]) if ok else None
    c1, cp = consistent(rows, tol), at_printed(rows)
    classes = classes_on(c1, tol)
    informative = [i for i in CLAIM_IDS if any(v == "informative" for v in classes[i].values())]
    out: dict[str, Any] = {
        "cells": len(cells),
        "rows": len(rows),
        "rows by status": dict(sorted(status.items())),
        "plants": len(anchors),
        "runs": int(sum(int(a.get("runs") or 0) for a in anchors)),
        "anchors failed": sum(1 for a in anchors if a.get("status") != "ok"),
        "tolerance": tol,
        "consistent": {"rows": len(c1), "cells": len({tuple(r[k] for k in CELL_AXES) for r in c1})},
        "printed": {"rows": len(cp), "cells": len({tuple(r[k] for k in CELL_AXES) for r in cp})},
        "closest": None
        if best is None
        else {
            k: best[k]
            for k in (*CELL_AXES, "table_cost", "max_abs_err", "err_COO(a)", "err_COO(b)")
        },
        "classes": {str(i): v for i, v in classes.items()},
        "informative": informative,
        "verdicts (1 %)": _claim_verdicts(c1, classes),
        "verdicts (printed)": _claim_verdicts(cp, classes_on(cp, PRINTED_REL)),
        "pinned (1 %)": pinned(c1, lattice),
        "pinned (printed)": pinned(cp, lattice),
        "splits (1 %)": [t for t in splits(c1, informative) if t["p_holm"] < 0.05],
        "split tests (1 %)": len(splits(c1, informative)),
    }
    if best is not None:
        out["closest printed"] = {k: printed(best[k]) for k in ("CEN", "DEC", "COO(a)", "COO(b)")}
    return out
