"""Issue 16: the old solve path against the new one, measured in the same run.

* **old path**: cvxpy compilation + Clarabel + active-set polish. In-process (per
  solve) it is today's code with ``qp_backend="cvxpy"`` and ``active_set=False``;
  as whole processes it is the source tree of :data:`BASELINE` (the commit before
  issue 16), extracted with ``git archive`` and put first on ``PYTHONPATH``.
* **new path**: the defaults (QP data built directly, DAQP hot-started where it
  pays, Clarabel + polish above the size threshold, a bounded bank).

Sections: per-solve CPU by player size on the states one COO(b) run really
visits, with its floor (the steps that fix a plan's bits, :func:`solve_floor`); a
sequential-pairing and a random-pairing (10 seeds) sweep point and one
``coal run --scheme coo --cost b`` as whole processes (CPU and wall); the peak RSS
of a laptop sweep chunk; the whole laptop sweep, chunked as the workflow runs it, wall
and CPU; the scaling of CEN, DEC and COO(b) with the grid (time
per step, log-log exponent, peak RSS, plot). Old and new are interleaved, so
machine load hits both alike; every figure is a median. The report goes to
``benchmarks/results/speed/`` (git-ignored: it differs on every run);
``benchmarks/results/speed_snapshot.md`` is one such report, kept as a
measurement snapshot.

Usage: ``python benchmarks/speed.py [--quick] [--out DIR] [--no-scaling] [--max-grid G]
[--no-whole-sweep]`` (the scaling study runs the 4x4 to 32x32 grids; ``--max-grid 16``
leaves out 32x32's minute; the whole laptop sweep, old then new, takes about 10 minutes).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "speed"
#: The last commit before issue 16: the old path as whole processes.
BASELINE = "0c83d20"
#: Issue 16's targets (new / old).
TARGETS = {"sweep_point": 0.5, "coal_run": 0.5, "per_solve": 0.2, "rss_mib": 500.0}


# -- processes ---------------------------------------------------------------------------------


def baseline_tree(tmp: Path) -> Path:
    """Extract :data:`BASELINE`'s ``src/`` into ``tmp``; return the folder for ``PYTHONPATH``."""
    archive = tmp / "baseline.tar"
    subprocess.run(
        [
            "git",
            "archive",
            "--format=tar",
            "-o",
            str(archive),
            BASELINE,
            "src",
            "references.yaml",
            "config",
        ],
        cwd=ROOT,
        check=True,
    )
    with tarfile.open(archive) as tar:
        tar.extractall(tmp / "baseline", filter="data")
    return tmp / "baseline" / "src"


def measure(cmd: list[str], pythonpath: Path | None) -> dict[str, float]:
    """Run ``cmd``; return its wall time, CPU time (user + sys) and peak RSS (MiB).

    ``cmd`` is ``[python, "-m", module, ...]``; it runs under ``hwm.py``, which reads
    the peak RSS in the child (VmHWM), free of the benchmark's own size.
    """
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    fd, hwm_name = tempfile.mkstemp(suffix=".hwm")
    os.close(fd)
    hwm = Path(hwm_name)
    assert cmd[1] == "-m"
    cmd = [cmd[0], str(ROOT / "benchmarks" / "hwm.py"), str(hwm), *cmd[2:]]
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        err = proc.stderr.read().decode() if proc.stderr else ""
        raise RuntimeError(f"{' '.join(cmd)} failed: {err[-2000:]}")
    peak = float(hwm.read_text()) / 1024.0
    hwm.unlink()
    return {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime, "peak_rss_mib": peak}


def old_vs_new(
    cmd: list[str], old: Path, repeats: int, new_cmd: list[str] | None = None
) -> dict[str, Any]:
    """Interleaved runs of ``cmd`` on the old source, ``new_cmd`` (or ``cmd``) on the new."""
    rows: dict[str, list[dict[str, float]]] = {"old": [], "new": []}
    for _ in range(repeats):
        rows["old"].append(measure(cmd, old))
        rows["new"].append(measure(new_cmd or cmd, None))
    med = {
        side: {k: float(np.median([r[k] for r in rs])) for k in rs[0]} for side, rs in rows.items()
    }
    return {
        "command": " ".join(cmd[2:]),
        "repeats": repeats,
        "old": med["old"],
        "new": med["new"],
        "cpu_ratio": med["new"]["cpu_s"] / med["old"]["cpu_s"],
        "wall_ratio": med["new"]["wall_s"] / med["old"]["wall_s"],
        "rss_ratio": med["new"]["peak_rss_mib"] / med["old"]["peak_rss_mib"],
    }


COAL = [sys.executable, "-m", "coal.cli"]


def sweep_points(space: Path) -> dict[str, int]:
    """The first sequential-pairing and the first random-pairing point of ``space``."""
    from coal.config import load_config
    from coal.study.robustness.space import load_space

    base = load_config().to_dict()
    points = load_space(space).points()
    out: dict[str, int] = {}
    for i, p in enumerate(points):
        out.setdefault(str(p.get("pairing", base["pairing"])), i)
    return {k: out[k] for k in ("sequential", "random") if k in out}


#: A sweep row's columns that the solves decide (the costs of Table I's schemes at the point).
SOLVED_COLUMNS = ("point", "cen", "dec", "coo_a", "coo_b", "coo_a_std", "coo_b_std", "status")


def whole_sweep(
    space: Path, old: Path, design: Path, tmp: Path, chunk: int, jobs: int
) -> dict[str, Any]:
    """The whole sweep of ``space`` as the workflow runs it, old source then new.

    Chunks of ``chunk`` points (``sweep_chunk_size``), ``jobs`` processes at a time (as
    ``snakemake -j2``), each a ``coal sweep`` process; the new side reads the design
    drawn once (rule ``sweep_design``), the old source draws its own in every chunk, as it
    did. Wall time is the whole sweep's, CPU the sum over its processes, peak RSS the
    largest chunk's. ``differ``: the points (with their pairing rule) where the two
    sides' accumulated costs, as written, are not the same (:data:`SOLVED_COLUMNS`; the
    claim margins were redefined since the baseline, and ``runtime_s`` is a timing).
    """
    from concurrent.futures import ThreadPoolExecutor

    from coal.study.robustness.space import load_space

    n = len(load_space(space).points())
    out: dict[str, Any] = {"points": n, "chunk": chunk, "jobs": jobs}
    rows: dict[str, dict[int, dict[str, str]]] = {}
    for side, path in (("old", old), ("new", None)):
        cmds = []
        for a in range(0, n, chunk):
            cmd = [*COAL, "sweep", "--space", str(space), "--no-progress"]
            cmd += ["--points", f"{a}:{min(a + chunk, n)}", "--out", str(tmp / f"{side}-{a}.csv")]
            cmds.append(cmd + (["--design", str(design)] if path is None else []))
        t0 = time.perf_counter()
        with ThreadPoolExecutor(jobs) as pool:
            runs = list(pool.map(lambda c, p=path: measure(c, p), cmds))
        out[side] = {
            "wall_s": time.perf_counter() - t0,
            "cpu_s": sum(r["cpu_s"] for r in runs),
            "peak_rss_mib": max(r["peak_rss_mib"] for r in runs),
        }
        rows[side] = {
            int(row["point"]): row
            for f in (tmp / f"{side}-{a}.csv" for a in range(0, n, chunk))
            for row in csv.DictReader(f.open())
        }
    old_rows, new_rows = rows["old"], rows["new"]
    out["differ"] = [
        [p, new_rows[p]["pairing"]]
        for p in sorted(new_rows)
        if [old_rows.get(p, {}).get(k) for k in SOLVED_COLUMNS]
        != [new_rows[p][k] for k in SOLVED_COLUMNS]
    ]
    out["cpu_ratio"] = out["new"]["cpu_s"] / out["old"]["cpu_s"]
    out["wall_ratio"] = out["new"]["wall_s"] / out["old"]["wall_s"]
    out["rss_ratio"] = out["new"]["peak_rss_mib"] / out["old"]["peak_rss_mib"]
    return out


def sweep_point_solvers(space_path: Path, index: int, repeats: int) -> dict[str, Any]:
    """CPU of evaluating one sweep point in-process, old route against new, imports excluded.

    The old route is today's reference path (``qp_backend: cvxpy``, banks with
    ``active_set=False``: Clarabel + polish for every player, no hot start); a warm-up
    evaluation first pays every import, so only QP building and solving differ.
    """
    from functools import partialmethod

    from coal.bank import ControllerBank
    from coal.study.robustness.space import load_space
    from coal.study.robustness.sweep import Batch, evaluate_row

    space = load_space(space_path)
    config = space.configs()[index]
    bank_init = ControllerBank.__init__

    def run(old: bool) -> float:
        if old:
            ControllerBank.__init__ = partialmethod(bank_init, active_set=False)  # type: ignore[assignment,method-assign]
        c = config.replace(qp_backend="cvxpy") if old else config
        try:
            t0 = time.process_time()
            evaluate_row(c, Batch(space.references, space.pairing_seeds))
            return time.process_time() - t0
        finally:
            ControllerBank.__init__ = bank_init  # type: ignore[method-assign]

    run(True)  # imports (cvxpy, the study) paid once
    t_old, t_new = [], []
    for _ in range(repeats):
        t_old.append(run(True))
        t_new.append(run(False))
    return {
        "point": index,
        "pairing": config.pairing,
        "old_cpu_s": float(np.median(t_old)),
        "new_cpu_s": float(np.median(t_new)),
        "cpu_ratio": float(np.median(t_new) / np.median(t_old)),
    }


# -- per solve ---------------------------------------------------------------------------------


def visited_states(config: Any) -> dict[tuple[int, ...], list[np.ndarray]]:
    """Every (player, state) one COO(b) run solves, in order (CEN's for the whole grid)."""
    import coal
    from coal.mpc import PlayerMPC

    seen: dict[tuple[int, ...], list[np.ndarray]] = defaultdict(list)
    original = PlayerMPC.solve

    def recorded(self: PlayerMPC, x0: np.ndarray) -> Any:
        seen[self.nodes].append(np.array(x0))
        return original(self, x0)

    PlayerMPC.solve = recorded  # type: ignore[method-assign]
    try:
        coal.simulate(config, "coo", "b")
        coal.simulate(config, "cen")
    finally:
        PlayerMPC.solve = original  # type: ignore[method-assign]
    return seen


class _TimedModel:
    """A DAQP model whose ``solve`` is timed (a ``daqp.Model``'s attributes are read-only)."""

    def __init__(self, model: Any) -> None:
        self.model = model
        self.seconds = 0.0

    def update(self, **kwargs: Any) -> Any:
        return self.model.update(**kwargs)

    def solve(self) -> Any:
        t0 = time.process_time()
        out = self.model.solve()
        self.seconds += time.process_time() - t0
        return out


def solve_floor(player: Any, states: list[np.ndarray]) -> list[float]:
    """CPU of the work that fixes the bits of each plan of a fresh active-set player.

    DAQP's solve (its working set is where the plan's set starts) and the build of
    the exact map of the working set the plan is read from: a plan bit-identical to
    today's needs at least these two. What comes on top (the set's rounding-level
    passes, the KKT certificate, the solution's record) is the rest of ``new_us``.
    A solve on the player's last working set calls neither, and counts 0. Empty if
    the player is not on the active-set route.
    """
    asv = player._compiled.activeset
    if asv is None:
        return []
    built: dict[int, float] = {}
    on_set, new_model = asv._on_set, asv.new_model

    def timed_on_set(at_lo: Any, at_hi: Any) -> Any:
        t0 = time.process_time()
        maps = on_set(at_lo, at_hi)
        built[id(maps)] = time.process_time() - t0
        return maps

    def timed_new_model() -> Any:
        ws = new_model()
        ws.model = _TimedModel(ws.model)
        return ws

    asv._on_set, asv.new_model = timed_on_set, timed_new_model
    out = []
    for x0 in states:
        built.clear()
        if player._daqp is not None:
            player._daqp.model.seconds = 0.0
        player.solve(x0)
        ws = player._daqp
        if ws is None:  # not certified: the interior-point route solved it
            continue
        out.append(ws.model.seconds + built.get(id(ws.last), 0.0))
    return out


def per_solve(config: Any, sizes: list[int], max_states: int) -> list[dict[str, Any]]:
    """Median CPU per solve, old against new, for the most-solved player of each size.

    Each side solves the player's visited states in their closed-loop order, so the
    old path's polish cache and the new path's hot start see what they see in a run;
    the two sides alternate state by state. Building the QP is not counted here (it
    is in the whole-process figures).
    """
    from coal.mpc import PlayerMPC

    seen = visited_states(config)
    c = config
    rows = []
    for size in sizes:
        players = [k for k in seen if len(k) == size]
        if not players:
            continue
        key = max(players, key=lambda k: len(seen[k]))
        states = seen[key][:max_states]
        net = __import__("coal.simulate", fromlist=["network_from_config"]).network_from_config(c)
        args = (net, key, c.horizon, c.state_weight, c.input_weight, c.setpoint)
        old = PlayerMPC(*args, qp_backend="cvxpy", active_set=False)
        new = PlayerMPC(*args)
        t_old, t_new, gap = [], [], 0.0
        for x0 in states:
            t0 = time.process_time()
            a = old.solve(x0)
            t1 = time.process_time()
            b = new.solve(x0)
            t2 = time.process_time()
            t_old.append(t1 - t0)
            t_new.append(t2 - t1)
            gap = max(gap, abs(a.cost - b.cost) / max(1.0, abs(a.cost)))
        floor = solve_floor(PlayerMPC(*args), states)
        route = "active set (DAQP)" if new._compiled.activeset is not None else "Clarabel + polish"
        rows.append(
            {
                "size": size,
                "player": list(key),
                "flow_variables": len(new.flows) * c.horizon,
                "solves": len(states),
                "old_us": 1e6 * float(np.median(t_old)),
                "new_us": 1e6 * float(np.median(t_new)),
                "ratio": float(np.median(t_new) / np.median(t_old)),
                "new_route": route,
                "max_rel_cost_gap": gap,
                "floor_us": 1e6 * float(np.median(floor)) if floor else None,
                "floor_ratio": float(np.median(floor) / np.median(t_old)) if floor else None,
            }
        )
    return rows


# -- scaling -----------------------------------------------------------------------------------

_SCALING_CHILD = """
import json, sys, time
from pathlib import Path
import coal
from coal.config import load_config
G, steps, scheme, cost = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
c = load_config(overrides={"grid_size": G, "steps": steps})
t0 = time.process_time()
r = coal.simulate(c, scheme, None if cost == "-" else cost)
cpu = time.process_time() - t0
print(json.dumps({"cpu_s": cpu, "qp_solves": r.solver["qp_solves"],
                  "peak_rss_mib": int([l.split()[1] for l in Path("/proc/self/status").read_text()
                                       .splitlines() if l.startswith("VmHWM:")][0]) / 1024}))
"""

SCALING_RUNS = [("cen", "-"), ("dec", "-"), ("coo", "b")]


def scaling(grids: list[int], steps: dict[int, int]) -> dict[str, Any]:
    """CPU per step and peak RSS of CEN, DEC and COO(b) per grid, each in a fresh process."""
    rows = []
    for G in grids:
        for scheme, cost in SCALING_RUNS:
            cmd = [sys.executable, "-c", _SCALING_CHILD, str(G), str(steps[G]), scheme, cost]
            out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)
            rec = json.loads(out.stdout.strip().splitlines()[-1])
            label = scheme.upper() + ("" if cost == "-" else f"({cost})")
            rows.append(
                {
                    "run": label,
                    "grid": G,
                    "nodes": G * G,
                    "steps": steps[G],
                    "cpu_per_step_s": rec["cpu_s"] / steps[G],
                    "qps_per_step": rec["qp_solves"] / steps[G],
                    "peak_rss_mib": rec["peak_rss_mib"],
                }
            )
            print(f"[speed] scaling {label} {G}x{G}: {rows[-1]['cpu_per_step_s']:.3f} s/step")
    exps = {}
    for run in dict.fromkeys(r["run"] for r in rows):
        sel = [r for r in rows if r["run"] == run]
        if len(sel) >= 2:
            logn = np.log([r["nodes"] for r in sel])
            slope = np.polyfit(logn, np.log([r["cpu_per_step_s"] for r in sel]), 1)[0]
            exps[run] = float(slope)
    return {"rows": rows, "exponents": exps}


def plot(sc: dict[str, Any], path: Path) -> None:
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(9, 3.6))
    for run in dict.fromkeys(r["run"] for r in sc["rows"]):
        sel = [r for r in sc["rows"] if r["run"] == run]
        n = [r["nodes"] for r in sel]
        e = sc["exponents"].get(run)
        ax.loglog(
            n,
            [r["cpu_per_step_s"] for r in sel],
            "o-",
            label=f"{run}" + (f" (slope {e:.2f})" if e is not None else ""),
        )
        bx.semilogx(n, [r["peak_rss_mib"] for r in sel], "o-", label=run)
    nodes = sorted({r["nodes"] for r in sc["rows"]})
    for axis in (ax, bx):
        axis.set_xticks(nodes, [str(n) for n in nodes])
        axis.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("nodes")
    ax.set_ylabel("CPU per step (s)")
    ax.legend(fontsize=8)
    bx.set_xlabel("nodes")
    bx.set_ylabel("peak RSS (MiB)")
    bx.legend(fontsize=8)
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)


# -- report ------------------------------------------------------------------------------------


def markdown(r: dict[str, Any]) -> str:
    lines = [
        "# Issue 16: old path (cvxpy + Clarabel + polish) against the new one",
        "",
        f"Measured {r['date_utc']} at commit {r['commit']} against baseline {BASELINE}, "
        f"{os.cpu_count()} CPUs, load average {r['load_start']} at the start. "
        "Ratios are new / old, measured in the same run, interleaved; medians.",
        "",
        "## Per solve, by player size (CPU, the states one COO(b) run visits; CEN for 16)",
        "",
        "Floor: on the active-set route, the CPU of DAQP's solve and of the exact map of the "
        "working set the plan is read from, measured on a third player over the same states "
        "(a plan bit-identical to the old path's needs at least these; 0 on the player's last "
        "working set).",
        "",
        "| nodes | flow variables | solves | old (µs) | new (µs) | new / old | floor (µs) | "
        "floor / old | new route | max rel. cost gap |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|",
    ]
    for row in r["per_solve"]:
        floor = row.get("floor_us")
        fl = "— | —" if floor is None else f"{floor:.0f} | {row['floor_ratio']:.2f}"
        lines.append(
            f"| {row['size']} | {row['flow_variables']} | {row['solves']} | {row['old_us']:.0f} | "
            f"{row['new_us']:.0f} | {row['ratio']:.2f} | {fl} | {row['new_route']} | "
            f"{row['max_rel_cost_gap']:.1e} |"
        )
    lines += ["", "## Whole processes (old: baseline source tree)", ""]
    lines += [
        "| what | old CPU (s) | new CPU (s) | CPU ratio | wall ratio | old RSS (MiB) | "
        "new RSS (MiB) |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, p in r["processes"].items():
        lines.append(
            f"| {name} | {p['old']['cpu_s']:.2f} | {p['new']['cpu_s']:.2f} | "
            f"{p['cpu_ratio']:.2f} | "
            f"{p['wall_ratio']:.2f} | {p['old']['peak_rss_mib']:.0f} | "
            f"{p['new']['peak_rss_mib']:.0f} |"
        )
    if r.get("in_process"):
        lines += [
            "",
            "## A sweep point in-process, imports excluded (QP building and solving only)",
            "",
            "| point | pairing | old CPU (s) | new CPU (s) | new / old |",
            "|---:|---|---:|---:|---:|",
        ]
        for row in r["in_process"]:
            lines.append(
                f"| {row['point']} | {row['pairing']} | {row['old_cpu_s']:.2f} | "
                f"{row['new_cpu_s']:.2f} | {row['cpu_ratio']:.2f} |"
            )
    sc = r.get("scaling")
    if sc:
        lines += [
            "",
            "## Scaling (new path; one process per run)",
            "",
            "| run | grid | nodes | steps | CPU per step (s) | QPs per step | peak RSS (MiB) |",
            "|---|---:|---:|---:|---:|---:|---:|",
        ]
        for row in sc["rows"]:
            lines.append(
                f"| {row['run']} | {row['grid']}x{row['grid']} | {row['nodes']} | {row['steps']} | "
                f"{row['cpu_per_step_s']:.4f} | {row['qps_per_step']:.1f} | "
                f"{row['peak_rss_mib']:.0f} |"
            )
        lines += [
            "",
            "Log-log exponent of CPU per step against nodes: "
            + ", ".join(f"{k} {v:.2f}" for k, v in sc["exponents"].items())
            + ".",
            "",
        ]
    lines += ["## Targets", "", "| target | measured | met |", "|---|---|---|"]
    for t in r["targets"]:
        lines.append(f"| {t['target']} | {t['measured']} | {'yes' if t['met'] else 'NO'} |")
    return "\n".join(lines) + "\n"


def targets(r: dict[str, Any]) -> list[dict[str, Any]]:
    out = []
    small = [row for row in r["per_solve"] if row["size"] <= 4]
    if small:
        worst = max(row["ratio"] for row in small)
        out.append(
            {
                "target": f"per solve, players of 1-4 nodes <= {TARGETS['per_solve']}x",
                "measured": f"worst {worst:.2f}",
                "met": worst <= TARGETS["per_solve"],
            }
        )
    for name, p in r["processes"].items():
        if name.endswith("drawn in the process"):
            continue  # shown beside the workflow's form of the same point, not a target
        if name.startswith("sweep point") or name.startswith("coal run"):
            goal = TARGETS["sweep_point" if name.startswith("sweep") else "coal_run"]
            out.append(
                {
                    "target": f"{name}: CPU <= {goal}x",
                    "measured": f"{p['cpu_ratio']:.2f}",
                    "met": p["cpu_ratio"] <= goal,
                }
            )
        if name.startswith("laptop sweep chunk"):
            out.append(
                {
                    "target": f"{name}: peak RSS < {TARGETS['rss_mib']:.0f} MiB",
                    "measured": f"{p['new']['peak_rss_mib']:.0f} MiB (old "
                    f"{p['old']['peak_rss_mib']:.0f})",
                    "met": p["new"]["peak_rss_mib"] < TARGETS["rss_mib"],
                }
            )
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a small smoke run")
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--no-scaling", action="store_true")
    parser.add_argument(
        "--no-whole-sweep",
        action="store_true",
        help="leave out the whole laptop sweep, old then new (about 10 minutes on 2 cores)",
    )
    parser.add_argument(
        "--max-grid",
        type=int,
        default=32,
        help="largest grid of the scaling study (32: about a minute, CEN's 11 s per step)",
    )
    args = parser.parse_args(argv)
    from coal.config import load_config
    from coal.results import atomic_write_text

    quick = args.quick
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    r: dict[str, Any] = {
        "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
        "commit": commit,
        "load_start": [round(v, 1) for v in os.getloadavg()],
    }
    config = load_config(overrides={"steps": 10} if quick else None)
    print("[speed] per solve ...", flush=True)
    r["per_solve"] = per_solve(
        config, [1, 2, 4] if quick else [1, 2, 4, 8, 16], 10 if quick else 200
    )
    space = ROOT / "config" / "sweep" / ("smoke.yaml" if quick else "laptop.yaml")
    repeats = 1 if quick else 3
    r["processes"] = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        old = baseline_tree(tmp)
        print("[speed] coal run ...", flush=True)
        run_cmd = [
            *COAL,
            "run",
            "--scheme",
            "coo",
            "--cost",
            "b",
            "--no-progress",
            "--out",
            str(tmp / "r.json"),
        ] + (["--set", "steps=10"] if quick else [])
        r["processes"]["coal run --scheme coo --cost b"] = old_vs_new(run_cmd, old, repeats)
        sweep = [
            *COAL,
            "sweep",
            "--space",
            str(space),
            "--no-progress",
            "--out",
            str(tmp / "s.csv"),
        ]
        # The workflow draws the design once (rule sweep_design) and every chunk reads it;
        # the old source drew it in every process. Both forms of the new side are shown.
        design = tmp / "design.json"
        subprocess.run(
            [*COAL, "design", "--space", str(space), "--out", str(design)],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        for pairing, i in sweep_points(space).items():
            print(f"[speed] sweep point {i} ({pairing}) ...", flush=True)
            one = [*sweep, "--points", f"{i}:{i + 1}"]
            r["processes"][f"sweep point {i} ({pairing} pairing)"] = old_vs_new(
                one, old, repeats, [*one, "--design", str(design)]
            )
            r["processes"][f"sweep point {i} ({pairing}), design drawn in the process"] = (
                old_vs_new(one, old, repeats)
            )
        r["in_process"] = []
        for i in sweep_points(space).values():
            print(f"[speed] sweep point {i} in-process ...", flush=True)
            r["in_process"].append(sweep_point_solvers(space, i, repeats))
        chunk = 4 if quick else 10  # config/workflow.yaml: sweep_chunk_size 10
        print("[speed] sweep chunk ...", flush=True)
        first = [*sweep, "--points", f"0:{chunk}"]
        r["processes"][f"laptop sweep chunk (points 0:{chunk})"] = old_vs_new(
            first, old, 1, [*first, "--design", str(design)]
        )
        if not args.no_whole_sweep:
            print(f"[speed] the whole {space.stem} sweep, old then new ...", flush=True)
            whole = whole_sweep(space, old, design, tmp, chunk, jobs=2)
            differ = whole["differ"]
            same = f"costs identical at {whole['points'] - len(differ)} of {whole['points']} points"
            if differ:
                same += "; not at " + ", ".join(f"{p} ({rule})" for p, rule in differ)
            name = (
                f"the whole {space.stem} sweep ({whole['points']} points, chunks of {chunk}, "
                f"{whole['jobs']} at a time; {same})"
            )
            r["processes"][name] = whole
    if not args.no_scaling:
        grids = [g for g in ([4, 8] if quick else [4, 8, 16, 32]) if g <= args.max_grid]
        # fewer steps on the large grids: CEN takes ~0.8 s per step on 16x16, ~11 s on 32x32
        steps = {4: 10, 8: 10, 16: 6, 32: 3} if quick else {4: 50, 8: 30, 16: 10, 32: 4}
        r["scaling"] = scaling(grids, steps)
    r["targets"] = targets(r)
    args.out.mkdir(parents=True, exist_ok=True)
    if r.get("scaling"):
        plot(r["scaling"], args.out / "scaling.png")
    atomic_write_text(args.out / "speed.json", json.dumps(r, indent=1) + "\n")
    atomic_write_text(args.out / "speed.md", markdown(r))
    print(markdown(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
