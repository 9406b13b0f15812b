"""The census's command line, run by workflow/rules/identification.smk.

``python -m coal.study.identification.cli COMMAND``:

* ``plan``: the preset's plants, chunks and a CPU-time projection;
* ``chunk``: stage 0 and stage 1 (``--stage 1 --plants a:b``) or stage 2 (``--stage 2
  --stage1 stage1.csv --part i/n``) for some plants: cell rows, anchor rows, timings;
* ``merge``: chunk files into one sorted file (cells or anchors);
* ``summarize``: cells.csv, consistent.csv, summary.json, summary.md and the figures.

Exit status 0, or 2 on bad input (a one-line message naming the key and the value).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from coal.results import atomic_write_text
from coal.study.precision import stable_json

__all__ = ["main"]

TIMING_COLUMNS = ("plant", "cells", "runs", "wall_s", "cpu_s")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m coal.study.identification.cli", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    plan = sub.add_parser("plan", help="plants, chunks and projected cost of a preset")
    plan.add_argument("--preset", required=True)
    plan.add_argument("--cpu-s-per-run", type=float, default=0.45)
    plan.add_argument("--timings", help="a census's timings.csv: the CPU-s per run measured")
    plan.add_argument("--jobs", type=int, default=100, help="parallel jobs (wall projection)")
    ch = sub.add_parser("chunk", help="evaluate some plants of a stage")
    ch.add_argument("--preset", required=True)
    ch.add_argument("--stage", type=int, choices=(1, 2), required=True)
    ch.add_argument("--plants", help="stage 1: plant range a:b")
    ch.add_argument("--stage1", help="stage 2: the merged stage-1 rows")
    ch.add_argument("--part", help="stage 2: i/n, this job's share of the plants")
    ch.add_argument("--out", required=True)
    ch.add_argument("--anchors", required=True)
    ch.add_argument("--timings", required=True)
    mg = sub.add_parser("merge", help="merge chunk files")
    mg.add_argument("--kind", choices=("cells", "anchors", "timings"), required=True)
    mg.add_argument("--chunks", nargs="*", default=[])
    mg.add_argument("--out", required=True)
    sm = sub.add_parser("summarize", help="consistent sets, verdicts, summary and figures")
    sm.add_argument("--preset", required=True)
    sm.add_argument("--cells", nargs="+", required=True, help="merged stage files")
    sm.add_argument("--anchors", nargs="+", required=True)
    sm.add_argument("--dir", required=True)
    sm.add_argument("--curve", required=True)
    sm.add_argument("--islands", required=True)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = _parser().parse_args(argv)
    from coal.study.identification.lattice import PresetError

    try:
        return {"plan": _plan, "chunk": _chunk, "merge": _merge, "summarize": _summarize}[
            args.command
        ](args)
    except (PresetError, OSError, ValueError) as exc:
        print(f"coal identify {args.command}: error: {exc}", file=sys.stderr)
        return 2


def _range(text: str, key: str) -> tuple[int, int]:
    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise ValueError(f"{key} = {text!r} is not allowed: must be START:STOP") from None
    return a, b


def _plan(args: argparse.Namespace) -> int:
    from coal.study.identification.cells import read_rows
    from coal.study.identification.lattice import load_preset

    p = load_preset(args.preset)
    cells = p.stage1()
    plants = p.plants(cells)
    random = sum(1 for c in cells if c.pairing == "random")
    runs = 2 * (len(cells) - random) + 2 * p.seeds[0] * random + 20 * len(plants)
    per_run = args.cpu_s_per_run
    if args.timings:
        t = read_rows(args.timings, TIMING_COLUMNS)
        n, cpu = sum(r["runs"] for r in t), sum(r["cpu_s"] for r in t)
        per_run = cpu / max(n, 1)
        print(f"measured: {n} runs in {cpu:.0f} CPU-s ({per_run:.3f} CPU-s a run)")
    chunks = -(-len(plants) // p.chunk_size)
    hours = runs * per_run / 3600
    print(f"preset {p.name}: {len(cells)} stage-1 cells, {len(plants)} plants")
    print(f"jobs: {chunks} stage-1 chunks of {p.chunk_size} plants, {p.stage2_parts} stage-2 parts")
    print(
        f"stage 1: at most {runs} runs before pruning, ~{hours:.2f} CPU-hours; on {args.jobs} "
        f"parallel jobs ~{hours * 60 / min(args.jobs, chunks):.0f} min wall (stage 2 after it)"
    )
    return 0


def _chunk(args: argparse.Namespace) -> int:
    from coal.config import load_config
    from coal.study.identification.cells import ANCHOR_COLUMNS, read_rows, write_rows
    from coal.study.identification.census import evaluate_plants, near_cells
    from coal.study.identification.lattice import load_preset

    p = load_preset(args.preset)
    base = load_config()
    if args.stage == 1:
        if not args.plants:
            raise ValueError("--plants is required with --stage 1")
        cells = p.stage1()
        plants = p.plants(cells)
        a, b = _range(args.plants, "--plants")
        if not 0 <= a < b <= len(plants):
            raise ValueError(
                f"--plants = {args.plants!r} is not allowed: must lie in 0:{len(plants)}"
            )
        chosen = plants[a:b]
    else:
        if not args.stage1 or not args.part:
            raise ValueError("--stage1 and --part are required with --stage 2")
        i, n = (int(x) for x in args.part.split("/"))
        if not 0 <= i < n:
            raise ValueError(f"--part = {args.part!r} is not allowed: must be i/n with 0 <= i < n")
        cells = p.stage2(near_cells(read_rows(args.stage1), p.refine_within))
        chosen = p.plants(cells)[i::n]
    rows, anchors, timings = evaluate_plants(
        base, p, cells, chosen, args.stage, lambda m: print(m, flush=True)
    )
    write_rows(args.anchors, anchors, ANCHOR_COLUMNS)
    write_rows(args.timings, timings, TIMING_COLUMNS)
    write_rows(args.out, rows)  # last: the rule's first output marks the chunk finished
    return 0


def _merge(args: argparse.Namespace) -> int:
    from coal.study.identification.cells import (
        ANCHOR_COLUMNS,
        COLUMNS,
        merge,
        read_rows,
        write_rows,
    )

    if args.kind == "timings":
        rows = [r for c in args.chunks for r in read_rows(c, TIMING_COLUMNS)]
        write_rows(args.out, rows, TIMING_COLUMNS)
        return 0
    merge(args.chunks, args.out, COLUMNS if args.kind == "cells" else ANCHOR_COLUMNS)
    return 0


def _summarize(args: argparse.Namespace) -> int:
    from coal.study.identification.anova import anova
    from coal.study.identification.cells import ANCHOR_COLUMNS, COLUMNS, merge, write_rows
    from coal.study.identification.figures import islands, specification_curve
    from coal.study.identification.lattice import CELL_AXES, load_preset, value_order
    from coal.study.identification.report import markdown
    from coal.study.identification.verdicts import at_printed, consistent, summary

    p = load_preset(args.preset)
    out = Path(args.dir)
    rows = merge(args.cells, out / "cells.csv")
    anchors = merge(args.anchors, out / "anchors.csv", ANCHOR_COLUMNS)
    lattice = {k: sorted({r[k] for r in rows}, key=value_order) for k in (*CELL_AXES, "table_cost")}
    s = summary(rows, anchors, lattice, p.consistent)
    stage1 = [r for r in rows if r["stage"] == 1]
    s["anova"] = anova(stage1, (*CELL_AXES, "table_cost"), "err_COO(a)")
    c1 = consistent(rows, p.consistent)
    # one row per consistent reading; "set": within 1 %, at printed precision, or both
    in1, inp = {id(r) for r in c1}, {id(r) for r in at_printed(rows)}
    sets = {
        id(r): ("both" if id(r) in in1 and id(r) in inp else "1 %" if id(r) in in1 else "printed")
        for r in rows
        if id(r) in in1 | inp
    }
    both = [dict(r, set=sets[id(r)]) for r in rows if id(r) in sets]
    write_rows(out / "consistent.csv", both, (*COLUMNS, "set"))
    atomic_write_text(out / "summary.json", stable_json(s))
    atomic_write_text(out / "summary.md", markdown(s, p.name))
    title = f"census {p.name}"
    specification_curve(
        c1, s["informative"], args.curve, title + f": {len(c1)} readings within 1 %"
    )
    islands(rows, p.consistent, args.islands, title)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
