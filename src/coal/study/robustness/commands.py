"""The sweep's commands: ``design`` (draw it once), ``sweep`` (evaluate points), ``merge``.

Registered as subcommands of :mod:`coal.study.cli`, which the ``coal`` command
loads through its ``coal.commands`` entry point (``coal design``, ``coal sweep``,
``coal merge``); the rules ``sweep_design``, ``sweep_chunk`` and ``sweep_merge`` run
them. The logic is in :mod:`.space`, :mod:`.sweep` and :mod:`.points`; exit status 0,
or 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

__all__ = [
    "add_design_arguments",
    "add_merge_arguments",
    "add_sweep_arguments",
    "design_run",
    "merge_run",
    "sweep_run",
]


def add_design_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of ``design`` to ``p``."""
    p.add_argument("--space", required=True, metavar="FILE", help="space YAML (config/sweep/)")
    p.add_argument("--out", required=True, metavar="FILE.json", help="where to write the design")


def add_sweep_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of ``sweep`` to ``p``."""
    p.add_argument("--space", required=True, metavar="FILE", help="space YAML (config/sweep/)")
    p.add_argument("--out", required=True, metavar="FILE.csv", help="where to write the rows")
    p.add_argument(
        "--design",
        metavar="FILE.json",
        default=None,
        help="the space's design, drawn once by `coal design` (else drawn here)",
    )
    sel = p.add_mutually_exclusive_group()
    sel.add_argument("--points", metavar="A:B", default=None, help="only points A..B-1")
    sel.add_argument("--chunk", metavar="I/N", default=None, help="only chunk I of N (0-based)")
    p.add_argument(
        "--timings",
        metavar="FILE.csv",
        default=None,
        help="write runtime_s here and leave the column empty in --out (byte-stable results)",
    )
    p.add_argument("--no-progress", action="store_true", help="never show a progress bar")


def add_merge_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of ``merge`` to ``p``."""
    p.add_argument("--space", required=True, metavar="FILE", help="the chunks' space")
    p.add_argument("--out", required=True, metavar="FILE.csv")
    p.add_argument("--timings-out", default=None, metavar="FILE.csv")
    p.add_argument("--timings", nargs="*", default=[], metavar="CHUNK_TIMINGS.csv")
    p.add_argument("--chunks", nargs="+", required=True, metavar="CHUNK.csv")


def sweep_run(args: argparse.Namespace) -> int:
    """``sweep``: evaluate the selected points and write them; returns the exit status."""
    from coal.config import ConfigError
    from coal.study.robustness.points import write_rows
    from coal.study.robustness.space import SpaceError, load_space
    from coal.study.robustness.sweep import parse_selection, run_sweep

    try:
        space = load_space(args.space, design=args.design)
        indices = parse_selection(space.n_points(), args.points, args.chunk)
        for path in (args.out, args.timings):
            if path is not None and Path(path).is_dir():
                raise SpaceError(f"--out {path!r} is not allowed: it is a directory")
    except (SpaceError, ConfigError, ValueError) as exc:
        print(f"coal sweep: error: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    if sys.stderr.isatty() and not args.no_progress:
        from tqdm import tqdm

        with tqdm(total=len(indices), desc=f"sweep {space.preset}", unit="point") as bar:

            def tick(_i: int) -> None:
                bar.update()

            rows = run_sweep(space, indices, tick)
    else:
        rows = run_sweep(space, indices)
    try:
        write_rows(rows, args.out, args.timings)
    except OSError as exc:
        print(f"coal sweep: error: cannot write {args.out!r}: {exc.strerror}", file=sys.stderr)
        return 2
    failed = sum(r["status"] != "ok" for r in rows)
    print(
        f"sweep {space.preset}: {len(rows)} points ({failed} failed) in "
        f"{time.perf_counter() - t0:.1f} s -> {args.out}"
    )
    return 0


def design_run(args: argparse.Namespace) -> int:
    """``design``: draw a space's design and write it; returns the exit status."""
    from coal.study.robustness.space import SpaceError, load_space, write_design

    try:
        space = load_space(args.space)
        if Path(args.out).is_dir():
            raise SpaceError(f"--out {args.out!r} is not allowed: it is a directory")
        write_design(space, args.out)
    except (SpaceError, OSError) as exc:
        print(f"coal design: error: {exc}", file=sys.stderr)
        return 2
    print(f"design {space.preset}: {space.n_points()} points -> {args.out}")
    return 0


def merge_run(args: argparse.Namespace) -> int:
    """``merge``: join a sweep's chunk CSVs into one, in point order; returns the exit status."""
    from coal.study.robustness.points import merge_chunks
    from coal.study.robustness.space import SpaceError, load_space

    try:
        n = load_space(args.space).n_points()
        merge_chunks(args.chunks, args.out, n, args.timings, args.timings_out)
    except (SpaceError, ValueError, OSError) as exc:
        print(f"coal merge: error: {exc}", file=sys.stderr)
        return 2
    print(f"merged {len(args.chunks)} chunks, {n} points -> {args.out}")
    return 0
