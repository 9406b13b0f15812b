"""Command line: ``coal run --scheme coo --cost b --out result.json``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from coal.bargaining import COST_INDICES
from coal.config import ConfigError, load_config, parse_overrides
from coal.mpc import SolverError
from coal.simulate import SCHEMES, simulate

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="coal",
        description=(
            "Coalitional MPC (Fele, Maestre & Camacho, ACC 2015): simulate the storage grid "
            "under centralized, decentralized or coalitional control."
        ),
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run = sub.add_parser(
        "run",
        help="run one closed-loop simulation and write its result record as JSON",
        description=(
            "Run one closed-loop simulation. Parameters come from the packaged defaults, "
            "then --config FILE, then each --set KEY=VALUE. Prints the accumulated cost."
        ),
    )
    run.add_argument("--scheme", required=True, choices=SCHEMES, help="control scheme")
    run.add_argument(
        "--cost", choices=COST_INDICES, default=None,
        help="cooperation-cost index for coo/cir: a = (|P1|+|P2|)^2, b = n_l1 + n_l2 + 1",
    )
    run.add_argument("--config", metavar="FILE", default=None, help="YAML file of parameters")
    run.add_argument(
        "--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
        help="override one parameter, e.g. --set horizon=12 (repeatable)",
    )
    run.add_argument("--out", metavar="FILE", required=True, help="where to write the result JSON")
    run.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``coal`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        config = load_config(args.config, parse_overrides(args.overrides))
        if args.scheme in ("coo", "cir") and args.cost is None:
            raise ConfigError(f"--cost is required for --scheme {args.scheme}: one of a, b")
        if args.scheme in ("cen", "dec") and args.cost is not None:
            raise ConfigError(f"--cost {args.cost} is not allowed with --scheme {args.scheme}")
        bar = None
        if sys.stderr.isatty() and not args.no_progress:
            from tqdm import tqdm

            bar = tqdm(total=config.steps, desc=args.scheme, unit="step", leave=False)
        try:
            result = simulate(
                config, args.scheme, args.cost, progress=(lambda _k: bar.update()) if bar else None
            )
        finally:
            if bar is not None:
                bar.close()
    except (ConfigError, SolverError) as exc:
        print(f"coal: error: {exc}", file=sys.stderr)
        return 2
    result.to_json(args.out)
    print(
        f"{result.label}: accumulated cost {result.accumulated_cost:.6g} "
        f"(with chi {result.accumulated_cost_with_chi:.6g}) over {config.steps} steps -> {args.out}"
    )
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
