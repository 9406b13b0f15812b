"""Cost of a sweep point in a batch against separate processes (issue 10, Performance).

Three ways to evaluate the same points of a space, each timed as whole processes
(imports and compilations included), interleaved point by point so that the
machine's load affects them alike:

* **batch**: one ``coal sweep --points A:B`` process for all of them;
* **process per point**: one ``coal sweep --points i:i+1`` process per point;
* **separate runs**: what the main pipeline does for one parameter set: one
  ``coal run`` process per run of Table I and the claims (CEN, DEC, COO(a|b),
  CIR(a|b)), plus, with random pairing, one ``coal seeds`` process per COO
  entry over the space's pairing seeds.

The target: a point in a batch costs at most 0.5x the separate runs.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from coal.config import load_config
from coal.study.robustness.space import load_space

#: Issue 10: per-point cost in a batch <= 0.5x separate processes.
RATIO_TARGET = 0.5
COAL = [sys.executable, "-m", "coal.cli"]


def _wall(cmd: list[str], cwd: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, check=True, capture_output=True, text=True)
    return time.perf_counter() - t0


def _set_args(config: dict[str, Any]) -> list[str]:
    return [a for k, v in config.items() for a in ("--set", f"{k}={json.dumps(v)}")]


def separate_runs(config: dict[str, Any], seeds: tuple[int, ...], root: Path, tmp: Path) -> float:
    """Wall time of evaluating one point as the pipeline's separate processes."""
    args = _set_args(config)
    total = 0.0
    for scheme, cost in (("cen", None), ("dec", None), ("coo", "a"), ("coo", "b")):
        s_args = ["--scheme", scheme] + (["--cost", cost] if cost else [])
        total += _wall(
            [*COAL, "run", *s_args, *args, "--no-progress", "--out", str(tmp / "r.json")], root
        )
    for cost in ("a", "b"):
        total += _wall(
            [*COAL, "run", "--scheme", "cir", "--cost", cost, *args, "--no-progress",
             "--out", str(tmp / "r.json")],
            root,
        )  # fmt: skip
    if config["pairing"] == "random":
        for cost in ("a", "b"):
            total += _wall(
                [*COAL, "seeds", "--scheme", "coo", "--cost", cost, *args,
                 "--seeds", *map(str, seeds), "--out", str(tmp / "s.json")],
                root,
            )  # fmt: skip
    return total


def per_point(space_path: Path, start: int, stop: int, root: Path) -> dict[str, Any]:
    """Time points ``start..stop-1`` of a space in the three ways; return the figures."""
    space = load_space(space_path)
    base = load_config().to_dict()
    points = space.points()[start:stop]
    n = len(points)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        sweep = [*COAL, "sweep", "--space", str(space_path), "--no-progress"]
        batch = _wall([*sweep, "--points", f"{start}:{stop}", "--out", str(tmp / "b.csv")], root)
        own, sep = [], []
        for i, p in enumerate(points, start):
            own.append(
                _wall([*sweep, "--points", f"{i}:{i + 1}", "--out", str(tmp / "o.csv")], root)
            )
            sep.append(separate_runs({**base, **p}, space.pairing_seeds, root, tmp))
    random = [p.get("pairing", base["pairing"]) == "random" for p in points]
    return {
        "space": str(space_path.relative_to(root)),
        "points": [start, stop],
        "n_points": n,
        "n_random_pairing": sum(random),
        "pairing_seeds": len(space.pairing_seeds),
        "batch_wall_s": batch,
        "batch_per_point_s": batch / n,
        "process_per_point_s": own,
        "separate_runs_s": sep,
        "ratio_vs_process_per_point": batch / sum(own),
        "ratio_vs_separate_runs": batch / sum(sep),
        "target": RATIO_TARGET,
        "met": batch / sum(sep) <= RATIO_TARGET,
    }


def markdown(r: dict[str, Any]) -> list[str]:
    """Report lines for benchmarks/results/benchmarks.md."""
    own = sum(r["process_per_point_s"]) / r["n_points"]
    sep = sum(r["separate_runs_s"]) / r["n_points"]
    return [
        "## Sweep: a point in a batch against separate processes",
        "",
        f"Points {r['points'][0]}..{r['points'][1] - 1} of `{r['space']}` ({r['n_points']} points, "
        f"{r['n_random_pairing']} with random pairing over {r['pairing_seeds']} seeds), "
        "each way timed as whole processes (imports and compilations included).",
        "",
        "| way | wall per point (s) | batch / this |",
        "|---|---:|---:|",
        f"| one `coal sweep` batch | {r['batch_per_point_s']:.2f} | 1 |",
        f"| one `coal sweep` process per point | {own:.2f} "
        f"| {r['ratio_vs_process_per_point']:.2f} |",
        f"| separate `coal run`/`coal seeds` processes (the pipeline's way) | "
        f"{sep:.2f} | {r['ratio_vs_separate_runs']:.2f} |",
        "",
    ]


if __name__ == "__main__":
    root = Path(__file__).resolve().parent.parent
    quick = "--quick" in sys.argv
    path = root / "config/sweep" / ("smoke.yaml" if quick else "laptop.yaml")
    res = per_point(path, 0, 4 if quick else 6, root)
    print(json.dumps(res, indent=1))
    print("\n".join(markdown(res)))
