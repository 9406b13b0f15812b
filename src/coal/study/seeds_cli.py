"""``coal seeds``: one scheme over pairing seeds, its controllers compiled once (rule ``seeds``).

Added to the ``coal`` command through the entry point ``coal.commands``
(:func:`register`); a module of its own, so that the rule ``seeds`` depends on
:mod:`coal.study.seeds` and not on the other study commands. The logic is
:func:`coal.study.seeds.seed_summary`; exit status 0, or 2 on bad input.
"""

from __future__ import annotations

import json
import sys
from typing import Any

from coal.cli import check_out, load_run_config, scheme_of
from coal.config import ConfigError
from coal.mpc import SolverError
from coal.results import atomic_write_text
from coal.scheme import COST_INDICES, RULES

__all__ = ["register", "seeds_run"]


def register(subparsers: Any, common: Any) -> None:
    """Add ``coal seeds`` to the ``coal`` command (``common``: ``--config``, ``--set``)."""
    seeds = subparsers.add_parser(
        "seeds",
        parents=[common],
        help="run a scheme once per pairing seed and write a JSON summary of the costs",
        description="Run one scheme for each pairing seed (controllers compiled once) and "
        "write the per-seed accumulated costs, their mean and spread.",
    )
    seeds.add_argument("--scheme", required=True, choices=RULES, help="control scheme")
    seeds.add_argument("--cost", choices=COST_INDICES, default=None, help="cost index for coo/cir")
    seeds.add_argument(
        "--seeds",
        metavar="N",
        type=int,
        nargs="+",
        required=True,
        help="pairing seeds, e.g. --seeds 0 1 2",
    )
    seeds.add_argument(
        "--out",
        metavar="FILE",
        required=True,
        help="where to write the summary JSON (missing parent directories are created)",
    )
    seeds.set_defaults(handler=seeds_run)


def seeds_run(args: Any) -> int:
    """``coal seeds``: write the seed summary; returns the exit status."""
    from coal.study.seeds import seed_summary

    try:
        config = load_run_config(args)
        if any(s < 0 for s in args.seeds):
            raise ConfigError(f"--seeds {args.seeds} is not allowed: seeds must be >= 0")
        scheme = scheme_of(args.scheme, args.cost)
        check_out(args.out)
        summary = seed_summary(config, scheme, args.seeds)
    except (ConfigError, SolverError) as exc:
        print(f"coal: error: {exc}", file=sys.stderr)
        return 2
    try:
        atomic_write_text(args.out, json.dumps(summary, indent=1) + "\n")
    except OSError as exc:
        print(f"coal: error: cannot write --out {args.out!r}: {exc.strerror}", file=sys.stderr)
        return 2
    print(
        f"{scheme.label} over {len(args.seeds)} seeds: mean "
        f"{summary['mean']:.6g}, std {summary['std']:.3g} -> {args.out}"
    )
    return 0
