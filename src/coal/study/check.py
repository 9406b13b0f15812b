"""The reference check: every reproduced Table I number within its tolerance.

``coal check --table results/table1.json --references references.yaml
--md results/check.md --json results/check.json`` compares the reproduced
value of each entry of ``references.yaml`` with the published one, using the
values of the references file (not the copy inside the table, which could be
stale). It writes a human-readable report and a JSON verdict, and exits 1,
naming every entry out of tolerance, when any is; an experiment's check
(``--report-only``) reports the same and exits 0, and its report says so.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from coal.study.tables import Reference

__all__ = ["Comparison", "compare", "distinct", "report_markdown"]

#: What an experiment's report adds under its verdict: its FAIL does not fail the run.
REPORT_ONLY_NOTE = (
    "This is an experiment's check (`--report-only`): a FAIL is reported here and the "
    "workflow still exits 0, since exploring other parameters is not an error. Run with "
    "`--config strict=true` to make it fail."
)


def distinct(a: float, b: float, digits: int = 4) -> tuple[str, str]:
    """Format ``a`` and ``b`` with the fewest significant digits (>= ``digits``) that differ.

    So that a log never says ``1.4e+04 vs 1.4e+04`` of two different numbers;
    equal numbers keep ``digits``.
    """
    for d in range(digits, 18):
        fa, fb = f"{a:.{d}g}", f"{b:.{d}g}"
        if fa != fb or a == b:
            return fa, fb
    return repr(a), repr(b)


@dataclass(frozen=True)
class Comparison:
    """One reference against its reproduced value.

    Attributes
    ----------
    label
        Table label, e.g. ``'COO(b)'``.
    paper, source, tolerance
        From the references file.
    reproduced
        From the table; ``None`` if the table has no such entry.
    rel_diff
        ``(reproduced - paper) / paper``; ``None`` if there is no reproduced value.
    passed
        ``|rel_diff| <= tolerance`` (false when the value is missing or not finite).

    """

    label: str
    paper: float
    source: str
    tolerance: float
    reproduced: float | None
    rel_diff: float | None
    passed: bool

    def message(self) -> str:
        """One line saying why the entry failed (or that it passed)."""
        if self.reproduced is None:
            return f"{self.label}: no reproduced value in the table"
        if self.rel_diff is None or not math.isfinite(self.rel_diff):
            return f"{self.label}: reproduced value {self.reproduced!r} is not a finite number"
        verdict = "" if self.passed else " out of tolerance:"
        repro, paper = distinct(self.reproduced, self.paper, digits=5)
        return (
            f"{self.label}:{verdict} reproduced {repro} vs paper {paper} ({self.source}), "
            f"relative difference {_percent(self.rel_diff, self.tolerance)} "
            f"{'within' if self.passed else 'exceeds'} ± {100 * self.tolerance:.2f} %"
        )


def compare(
    rows: Sequence[Mapping[str, Any]], references: Mapping[str, Reference]
) -> list[Comparison]:
    """Compare each reference with the table row of the same label.

    Returns
    -------
    list of Comparison
        One per reference, in references-file order.

    """
    by_label = {str(r["label"]): r for r in rows}
    out = []
    for label, ref in references.items():
        row = by_label.get(label)
        value = None if row is None else row.get("reproduced")
        if value is None:
            out.append(Comparison(label, ref.value, ref.source, ref.tolerance, None, None, False))
            continue
        value = float(value)
        rel = (value - ref.value) / ref.value
        ok = math.isfinite(rel) and abs(rel) <= ref.tolerance
        out.append(Comparison(label, ref.value, ref.source, ref.tolerance, value, rel, ok))
    return out


def _percent(rel: float, tolerance: float) -> str:
    """Return a relative difference in %, with the decimals that compare it with ``tolerance``."""
    text = f"{100 * rel:+.2f} %"
    if abs(rel) != tolerance and f"{100 * abs(rel):.2f}" == f"{100 * tolerance:.2f}":
        text = f"{100 * rel:+.6f} %"  # at the edge: the digits that decide pass or fail
    return text


def report_markdown(
    comparisons: Sequence[Comparison], table: str, references: str, *, report_only: bool = False
) -> str:
    """Return the human-readable report of :func:`compare`.

    With ``report_only`` (an experiment's check) the report says, under a FAIL,
    that the run still exits 0 (:data:`REPORT_ONLY_NOTE`).
    """
    failed = [c for c in comparisons if not c.passed]
    head = "PASS" if not failed else f"FAIL ({len(failed)} of {len(comparisons)} out of tolerance)"
    lines = [
        "# Reference check",
        "",
        f"**{head}**: `{table}` against `{references}`.",
        "",
        *([REPORT_ONLY_NOTE, ""] if failed and report_only else []),
        "| Entry | Paper | Source | Reproduced | Rel. diff. | Tolerance | Result |",
        "|---|---:|---|---:|---:|---:|:---:|",
    ]
    for c in comparisons:
        repro = "missing" if c.reproduced is None else f"{c.reproduced:.5g}"
        diff = "—" if c.rel_diff is None else f"{100 * c.rel_diff:+.2f} %"
        lines.append(
            f"| {c.label} | {c.paper:.4g} | {c.source} | {repro} | {diff} | "
            f"± {100 * c.tolerance:.2f} % | {'pass' if c.passed else '**FAIL**'} |"
        )
    if failed:
        lines += ["", "Out of tolerance:", ""] + [f"- {c.message()}" for c in failed]
    return "\n".join(lines) + "\n"
