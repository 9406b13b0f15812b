"""The robustness sweep's command line: ``coal sweep`` and ``python -m coal.study.sweep_cli merge``.

* ``coal sweep --space FILE --out FILE.csv [--points A:B | --chunk I/N]`` (rule
  ``sweep_chunk``) evaluates points of a space (:func:`sweep_run`);
* ``merge`` joins a sweep's chunk CSVs into ``points.csv`` in point order (rule
  ``sweep_merge``).

Kept apart from :mod:`coal.study.cli` so that ``coal run`` (whose lazy imports the
workflow tracks as a rule's inputs) depends on the sweep's modules, not on the checks.
The logic is in :mod:`coal.study.sweep`; exit status 0, or 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["add_sweep_arguments", "main", "register", "sweep_run"]


def add_sweep_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of ``coal sweep`` to ``p``."""
    p.add_argument("--space", required=True, metavar="FILE", help="space YAML (config/sweep/)")
    p.add_argument("--out", required=True, metavar="FILE.csv", help="where to write the rows")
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


def register(subparsers: Any, common: argparse.ArgumentParser) -> None:
    """Add ``coal sweep`` to the ``coal`` command (entry point ``coal.commands``)."""
    del common  # a space file holds the parameters
    sweep = subparsers.add_parser(
        "sweep",
        help="evaluate Table I and the claims at every point of a parameter space (CSV)",
        description="Evaluate the points of a space file (config/sweep/*.yaml) and write one "
        "CSV row per point, in the design's order.",
    )
    add_sweep_arguments(sweep)
    sweep.set_defaults(handler=sweep_run)


def sweep_run(args: argparse.Namespace) -> int:
    """``coal sweep``: evaluate the selected points and write them; returns the exit status."""
    from coal.config import ConfigError
    from coal.study.space import SpaceError, load_space
    from coal.study.sweep import parse_selection, run_sweep, write_rows

    try:
        space = load_space(args.space)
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


def _sweep_merge(args: argparse.Namespace) -> int:
    from coal.study.space import SpaceError, load_space
    from coal.study.sweep import merge_chunks

    try:
        n = load_space(args.space).n_points()
        merge_chunks(args.chunks, args.out, n, args.timings, args.timings_out)
    except (SpaceError, ValueError, OSError) as exc:
        print(f"coal sweep merge: error: {exc}", file=sys.stderr)
        return 2
    print(f"merged {len(args.chunks)} chunks, {n} points -> {args.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m coal.study.sweep_cli merge ...``; returns the exit status."""
    p = argparse.ArgumentParser(prog="python -m coal.study.sweep_cli", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    merge = sub.add_parser("merge", help="merge chunk CSVs into one, in point order")
    merge.add_argument("--space", required=True, metavar="FILE", help="the chunks' space")
    merge.add_argument("--out", required=True, metavar="FILE.csv")
    merge.add_argument("--timings-out", default=None, metavar="FILE.csv")
    merge.add_argument("--timings", nargs="*", default=[], metavar="CHUNK_TIMINGS.csv")
    merge.add_argument("--chunks", nargs="+", required=True, metavar="CHUNK.csv")
    args = p.parse_args(argv)
    return _sweep_merge(args)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
