"""Wall time of the Snakemake workflow by rule, from its ``benchmark:`` TSV files.

Every rule of the workflow writes ``results/logs/benchmarks/<name>.tsv`` (a log,
not committed) through Snakemake's ``benchmark:`` directive. A file is attributed
to its rule by matching it against the ``benchmark:`` patterns declared in
``workflow/rules/*.smk``. The whole run's wall time under ``-j2`` is not the sum of
the rules (two run at once);
it is read from ``benchmarks/results/snakemake_wall.json`` (one measurement, recorded
by hand) (``{"wall_s": ...}``) and is otherwise reported as not measured.
"""

from __future__ import annotations

import csv
import itertools
import json
import re
from pathlib import Path
from typing import Any

# also rules under an `if`, and `use rule BASE as NAME with:`
RULE = re.compile(r"^\s*(?:use\s+rule\s+\w+\s+as|rule)\s+(\w+)\s*(?:with\s*)?:", re.M)
# the path as a literal, or through common.smk's out("...")
BENCH = re.compile(r"benchmark:\s*\n\s*(?:out\()?['\"]([^'\"]+)['\"]")


def rule_patterns(root: Path) -> list[tuple[str, re.Pattern[str]]]:
    """``(rule, regex of its benchmark path)`` for every rule that declares one."""
    out = []
    for smk in sorted([*root.glob("workflow/rules/*.smk"), root / "Snakefile"]):
        if not smk.exists():
            continue
        text = smk.read_text()
        starts = [(m.start(), m.group(1)) for m in RULE.finditer(text)] + [(len(text), "")]
        for (a, name), (b, _) in itertools.pairwise(starts):
            m = BENCH.search(text[a:b])
            if m:
                pat = re.sub(r"\\\{\w+\\\}", r"[^/]+", re.escape(m.group(1)))
                out.append((name, re.compile(pat + r"$")))
    return out


def by_rule(root: Path) -> dict[str, Any]:
    """Per-rule job count, summed and largest wall time and peak RSS; or ``measured: False``."""
    folder = root / "results" / "logs" / "benchmarks"
    files = sorted(folder.glob("*.tsv")) if folder.is_dir() else []
    if not files:
        return {
            "measured": False,
            "reason": f"no benchmark TSV files in {folder.relative_to(root)}",
        }
    patterns = rule_patterns(root)
    rules: dict[str, dict[str, Any]] = {}
    for f in files:
        rel = str(f.relative_to(root))
        name = next((r for r, p in patterns if p.search(rel)), f.stem)
        with f.open() as fh:
            rows = list(csv.DictReader(fh, delimiter="\t"))
        if not rows:
            continue
        s = [float(r["s"]) for r in rows]
        rss = [float(r["max_rss"]) for r in rows if r.get("max_rss") not in (None, "", "-", "NA")]
        entry = rules.setdefault(
            name, {"jobs": 0, "total_s": 0.0, "max_s": 0.0, "max_rss_mib": 0.0}
        )
        entry["jobs"] += 1
        entry["total_s"] += sum(s) / len(s)
        entry["max_s"] = max(entry["max_s"], max(s))
        entry["max_rss_mib"] = max([entry["max_rss_mib"], *rss])
    wall_file = root / "benchmarks" / "results" / "snakemake_wall.json"
    wall = json.loads(wall_file.read_text()).get("wall_s") if wall_file.exists() else None
    return {
        "measured": True,
        "rules": dict(sorted(rules.items(), key=lambda kv: -kv[1]["total_s"])),
        "sum_of_rules_s": sum(r["total_s"] for r in rules.values()),
        "wall_s": wall,
        "oldest_tsv_mtime": min(f.stat().st_mtime for f in files),
    }
