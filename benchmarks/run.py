"""coal's benchmark suite (issue 5): ``make bench``, or ``python benchmarks/run.py [--quick]``.

It writes ``benchmarks/results/benchmarks.json`` (every figure),
``benchmarks/results/benchmarks.md`` (the report) and
``benchmarks/results/benchmarks_scaling.png``: timings of one machine, kept apart
from the workflow's results and regenerated only by ``make bench``. The sections:

1. per-solve time of a player MPC against Clarabel called directly on the same QP;
2. cvxpy compilations and QP solves per simulation against the minimum needed;
3. wall time and peak memory of each scheme's 4x4 run (fresh processes);
4. time and QPs per step of CEN, DEC and COO(b) on G x G grids, with growth exponents;
5. the Snakemake workflow's wall time by rule, from its ``benchmark:`` files.

Timings are medians and every ratio compares figures measured in the same run,
interleaved, so machine load affects both sides alike. ``--quick`` runs a small
smoke version of every section (fewer sizes, states, steps and grids).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import coal
from coal.config import load_config
from coal.results import atomic_write_text

sys.path.insert(0, str(Path(__file__).resolve().parent))
import loop
import pipeline
import solves
import sweep_cost

ROOT = Path(__file__).resolve().parent.parent
#: Where the reports go: with the benchmarks, not with the workflow's results.
OUT = ROOT / "benchmarks" / "results"

#: Targets of issue 5.
RATIO_TARGET = 1.2
AGREE_TARGET = 1e-8
PIPELINE_TARGET_S = 60.0

FULL: dict[str, Any] = {
    "sizes": [1, 2, 4, 8, 16],
    "states": 10,
    "repeats": 15,
    "cvxpy_repeats": 2,
    "run_steps": None,  # the default config's steps
    "run_repeats": 1,
    "grids": [4, 6, 8, 12, 16],
    "grid_steps": {4: 50, 6: 50, 8: 50, 12: 20, 16: 10},
    # issue 10: the first 6 points of the laptop preset (4 imbalance, 2 random pairing)
    "sweep": ["config/sweep/laptop.yaml", 0, 6],
}
QUICK: dict[str, Any] = {
    "sizes": [1, 2, 4],
    "states": 3,
    "repeats": 3,
    "cvxpy_repeats": 1,
    "run_steps": 10,
    "run_repeats": 1,
    "grids": [4, 6],
    "grid_steps": {4: 5, 6: 5},
    "sweep": ["config/sweep/smoke.yaml", 0, 4],
}
SCALING_RUNS: list[tuple[str, str | None]] = [("cen", None), ("dec", None), ("coo", "b")]


def machine() -> dict[str, Any]:
    """What the figures were measured on."""
    import clarabel
    import cvxpy
    import numpy

    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return {
        "date_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "commit": commit,
        "cpus": os.cpu_count(),
        "load_average_start": list(os.getloadavg()),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "coal": coal.__version__ if hasattr(coal, "__version__") else "unknown",
        "clarabel": clarabel.__version__,
        "cvxpy": cvxpy.__version__,
        "numpy": numpy.__version__,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small smoke run of every section")
    parser.add_argument("--out", type=Path, default=OUT, help="report folder")
    parser.add_argument("--figures", type=Path, default=OUT, help="plot folder")
    args = parser.parse_args(argv)
    plan = QUICK if args.quick else FULL
    config = load_config()
    if plan["run_steps"]:
        config = config.replace(steps=plan["run_steps"])
    report: dict[str, Any] = {"mode": "quick" if args.quick else "full", "plan": plan}
    report["machine"] = machine()
    t_all = time.perf_counter()

    def section(name: str, fn: Any, *a: Any) -> Any:
        t0 = time.perf_counter()
        print(f"[bench] {name} ...", flush=True)
        out = fn(*a)
        report.setdefault("section_seconds", {})[name] = time.perf_counter() - t0
        return out

    report["per_solve"] = section(
        "per_solve",
        solves.per_solve,
        load_config(),
        plan["sizes"],
        plan["states"],
        plan["repeats"],
        plan["cvxpy_repeats"],
    )
    report["counts"] = section("counts", loop.counts, config)
    overrides = {"steps": config.steps}
    report["runs"] = section("runs", loop.runs, overrides, plan["run_repeats"])
    steps = {int(k): v for k, v in plan["grid_steps"].items()}
    scaling = section("scaling", loop.scaling, config, plan["grids"], steps, SCALING_RUNS)
    report["scaling"] = {"rows": scaling, "exponents": loop.growth_exponents(scaling)}
    report["pipeline"] = section("pipeline", pipeline.by_rule, ROOT)
    space, start, stop = plan["sweep"]
    report["sweep"] = section("sweep", sweep_cost.per_point, ROOT / space, start, stop, ROOT)
    report["machine"]["load_average_end"] = list(os.getloadavg())
    report["total_seconds"] = time.perf_counter() - t_all
    report["targets"] = targets(report)

    args.out.mkdir(parents=True, exist_ok=True)
    args.figures.mkdir(parents=True, exist_ok=True)
    plot(report, args.figures / "benchmarks_scaling.png")
    atomic_write_text(args.out / "benchmarks.json", json.dumps(report, indent=1) + "\n")
    atomic_write_text(args.out / "benchmarks.md", markdown(report))
    print(f"[bench] wrote {args.out / 'benchmarks.md'} in {report['total_seconds']:.0f} s")
    return 0


def targets(r: dict[str, Any]) -> list[dict[str, Any]]:
    """Each issue-5 target with its measured figure and whether it is met."""
    ps = r["per_solve"]
    worst = max(ps, key=lambda row: row["ratio_polish"])
    agree = max(
        max(
            row["agree_nopolish_vs_direct_max_abs"],
            row["agree_polish_vs_direct_polished_max_abs"],
        )
        for row in ps
    )
    counts = r["counts"]
    compiled_ok = all(c["compilations"] <= c["distinct_players"] for c in counts)
    twice = sum(c["steps_above_minimum"] for c in counts)
    big = [row for row in r["scaling"]["rows"] if row["run"] == "COO(b)" and row["grid"] == 16]
    pipe = r["pipeline"]
    out = [
        {
            "target": f"per-solve ratio to direct Clarabel <= {RATIO_TARGET} for every size",
            "measured": f"worst {worst['ratio_polish']:.2f} (size {worst['size']}, polished); "
            f"without polish worst {max(row['ratio_nopolish'] for row in ps):.2f}",
            "met": all(row["ratio_polish"] <= RATIO_TARGET for row in ps),
        },
        {
            "target": f"coal and direct Clarabel answers agree to {AGREE_TARGET:g}",
            "measured": f"{agree:.1e} (max plan difference over sizes and states: unpolished "
            "vs direct, and polished vs the direct answer polished alike)",
            "met": agree <= AGREE_TARGET,
        },
        {
            "target": "every distinct player compiled at most once",
            "measured": ", ".join(
                f"{c['run']} {c['compilations']}/{c['distinct_players']}" for c in counts
            ),
            "met": compiled_ok,
        },
        {
            "target": "no QP solved twice in a step (solves = minimum every step)",
            "measured": f"{twice} steps above the minimum over all runs",
            "met": twice == 0,
        },
        {
            "target": "a COO(b) run on a 16x16 grid completes",
            "measured": (
                f"{big[0]['wall_s']:.1f} s for {big[0]['steps']} steps" if big else "not run"
            ),
            "met": bool(big),
        },
    ]
    sw = r["sweep"]
    out.append(
        {
            "target": f"a sweep point in a batch <= {sweep_cost.RATIO_TARGET}x separate processes",
            "measured": f"{sw['ratio_vs_separate_runs']:.2f} ({sw['n_points']} points of "
            f"{sw['space']}); {sw['ratio_vs_process_per_point']:.2f} against one process per point",
            "met": sw["met"],
        }
    )
    if pipe.get("measured") and pipe.get("wall_s") is not None:
        out.append(
            {
                "target": f"snakemake -j2 from clean <= {PIPELINE_TARGET_S:.0f} s",
                "measured": f"{pipe['wall_s']:.1f} s",
                "met": pipe["wall_s"] <= PIPELINE_TARGET_S,
            }
        )
    else:
        sum_s = pipe.get("sum_of_rules_s")
        out.append(
            {
                "target": f"snakemake -j2 from clean <= {PIPELINE_TARGET_S:.0f} s",
                "measured": "not measured"
                + (f" (sum of rule times {sum_s:.1f} s)" if sum_s is not None else ""),
                "met": None,
            }
        )
    return out


def plot(r: dict[str, Any], path: Path) -> None:
    """Log-log time per step and QPs per step against the number of nodes."""
    rows, expo = r["scaling"]["rows"], r["scaling"]["exponents"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
    for run in dict.fromkeys(row["run"] for row in rows):
        sel = [row for row in rows if row["run"] == run]
        n = [row["nodes"] for row in sel]
        e = expo.get(run, {})
        ax1.loglog(
            n,
            [row["time_per_step_s"] for row in sel],
            "o-",
            label=f"{run} (slope {e.get('time', float('nan')):.2f})",
        )
        ax2.loglog(
            n,
            [row["qps_per_step"] for row in sel],
            "s-",
            label=f"{run} (slope {e.get('qps', float('nan')):.2f})",
        )
    ax1.set(xlabel="nodes M = G^2", ylabel="wall time per step [s]", title="Time per step")
    ax2.set(xlabel="nodes M = G^2", ylabel="QPs solved per step", title="QPs per step")
    nodes = sorted({row["nodes"] for row in rows})
    for ax in (ax1, ax2):
        ax.set_xticks(nodes, [str(n) for n in nodes])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fmt(x: float, unit: str = "") -> str:
    return f"{x:.3g}{unit}"


def markdown(r: dict[str, Any]) -> str:
    """The human-readable report."""
    m = r["machine"]
    L = [
        "# coal benchmarks",
        "",
        f"Mode **{r['mode']}**, commit `{m['commit']}`, {m['date_utc']}, {m['cpus']} CPUs, "
        f"load average {m['load_average_start'][0]:.1f} at start and "
        f"{m['load_average_end'][0]:.1f} at end (other jobs share the machine: ratios are "
        "measured in the same run, interleaved). Python "
        f"{m['python']}, Clarabel {m['clarabel']}, cvxpy {m['cvxpy']}. Total "
        f"{r['total_seconds']:.0f} s. Written by `benchmarks/run.py`; every figure is in "
        "`benchmarks/results/benchmarks.json`.",
        "",
        "## Targets (issue 5)",
        "",
        "| target | measured | met |",
        "|---|---|---|",
    ]
    for t in r["targets"]:
        met = {True: "yes", False: "**no**", None: "n/a"}[t["met"]]
        L.append(f"| {t['target']} | {t['measured']} | {met} |")
    L += [
        "",
        "## 1. Per-solve time against Clarabel called directly",
        "",
        "Median over closed-loop states (from a CEN run) and repeats. `direct` is a fresh",
        "`clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()` on the identical QP;",
        "coal keeps one solver per compiled QP and only updates `b`. The polish (exact",
        "active-set solve) is what removes the interior-point leak.",
        "",
        "| nodes | vars | rows | coal [us] | coal, no polish [us] | direct [us] | cvxpy [us] "
        "| ratio | ratio, no polish | cvxpy ratio | plan diff, no polish | cost diff, polish vs IP "
        "| plan diff, both polished |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in r["per_solve"]:
        md = row["median_us"]
        L.append(
            f"| {row['size']} | {row['variables']} | {row['constraints']} | {md['coal']:.0f} "
            f"| {md['coal_nopolish']:.0f} | {md['direct']:.0f} | {md['cvxpy']:.0f} "
            f"| {row['ratio_polish']:.2f} | {row['ratio_nopolish']:.2f} "
            f"| {row['ratio_cvxpy']:.1f} | {row['agree_nopolish_vs_direct_max_abs']:.1e} "
            f"| {row['agree_polish_vs_direct_cost_rel']:.1e} "
            f"| {row['agree_polish_vs_direct_polished_max_abs']:.1e} |"
        )
    L += [
        "",
        "Plan diff: max |difference| of states and flows. Cost diff: |J_coal - J_direct| /",
        "max(1, |J|) with coal polished and the direct answer not: the interior-point leak",
        "the polish removes (largest at the set-point, where the exact cost is 0). Both",
        "polished: the direct answer run through the same polisher.",
        "",
        "## 2. Compilations and QP solves per simulation",
        "",
        "Minimum solves per step: every player after dissolution once, plus one merger per",
        "bargaining pair. Minimum compilations: the distinct players that solved; coal",
        "compiles once per distinct QP *structure* (players with identical `A_p`, `B_p` and",
        "bounds share one), so it can go below that.",
        "",
        "| run | compilations | distinct players | QP solves | minimum | steps above minimum "
        "| max per step | polish rejected |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in r["counts"]:
        L.append(
            f"| {c['run']} | {c['compilations']} | {c['distinct_players']} | {c['qp_solves']} "
            f"| {c['min_qp_solves']} | {c['steps_above_minimum']} "
            f"| {c['max_qp_solves_per_step']} | {c['polish_rejected']} |"
        )
    L += [
        "",
        "## 3. Each scheme's 4x4 run",
        "",
        "Fresh process per run. `simulate` excludes imports; peak RSS (getrusage) includes",
        "them; tracemalloc peak is a second run's Python allocations.",
        "",
        "| run | simulate [s] | process [s] | peak RSS [MiB] | tracemalloc peak [MiB] |",
        "|---|---|---|---|---|",
    ]
    for x in r["runs"]:
        L.append(
            f"| {x['run']} | {x['simulate_wall_s']:.2f} | {x['process_wall_s']:.2f} "
            f"| {x['peak_rss_mib']:.0f} | {x['tracemalloc_peak_mib']:.1f} |"
        )
    sc = r["scaling"]
    L += [
        "",
        "## 4. Scaling with the grid",
        "",
        "One run per grid and scheme, compilation included (so short runs on big grids",
        "overstate the per-step time). Steps per grid: "
        + ", ".join(f"G={g}: {s}" for g, s in r["plan"]["grid_steps"].items())
        + ". Plot: `benchmarks/results/benchmarks_scaling.png`.",
        "",
        "| run | G | nodes | steps | wall [s] | time per step [s] | QPs per step "
        "| compilations | distinct players |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for x in sc["rows"]:
        L.append(
            f"| {x['run']} | {x['grid']} | {x['nodes']} | {x['steps']} | {x['wall_s']:.2f} "
            f"| {_fmt(x['time_per_step_s'])} | {x['qps_per_step']:.1f} | {x['compilations']} "
            f"| {x['distinct_players']} |"
        )
    L += ["", "Fitted growth exponents in the number of nodes (log-log least squares):", ""]
    L += ["| run | time per step | QPs per step |", "|---|---|---|"]
    for run, e in sc["exponents"].items():
        L.append(f"| {run} | {e['time']:.2f} | {e['qps']:.2f} |")
    p = r["pipeline"]
    L += ["", "## 5. Snakemake workflow by rule", ""]
    if not p.get("measured"):
        L.append(f"Not measured: {p.get('reason')}.")
    else:
        wall = p.get("wall_s")
        L.append(
            "Whole `snakemake -j2` wall time: "
            + (f"{wall:.1f} s." if wall is not None else "not measured (no snakemake_wall.json).")
            + f" Sum of the rules' times: {p['sum_of_rules_s']:.1f} s (two run at once)."
        )
        L += ["", "| rule | jobs | total [s] | longest job [s] | max RSS [MiB] |"]
        L.append("|---|---|---|---|---|")
        for name, x in p["rules"].items():
            L.append(
                f"| {name} | {x['jobs']} | {x['total_s']:.1f} | {x['max_s']:.1f} "
                f"| {x['max_rss_mib']:.0f} |"
            )
    L += ["", "Rerun: `make bench` (full) or `.venv/bin/python benchmarks/run.py --quick`.", ""]
    L += ["", *sweep_cost.markdown(r["sweep"])]
    return "\n".join(L)


if __name__ == "__main__":
    raise SystemExit(main())
