"""Command line: ``coal run --scheme coo --cost b [--network FILE.yaml] --out result.json``.

Also ``coal seeds`` (one scheme over pairing seeds), ``coal sweep`` (the
robustness study), ``coal keys`` (the settable parameters) and ``coal --version``.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from coal import __version__
from coal.config import ConfigError, load_config, load_schema, parse_overrides
from coal.mpc import SolverError
from coal.network import FlowNetwork, NetworkError, load_network
from coal.scheme import COST_INDICES, RULES, Scheme, SchemeError
from coal.simulate import simulate

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="coal",
        description=(
            "Coalitional MPC (Fele, Maestre & Camacho, ACC 2015): simulate the storage grid "
            "under centralized, decentralized or coalitional control."
        ),
    )
    p.add_argument("--version", action="version", version=f"coal {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run = sub.add_parser(
        "run",
        help="run one closed-loop simulation and write its result record as JSON",
        description=(
            "Run one closed-loop simulation. Parameters come from the packaged defaults, "
            "then --config FILE, then each --set KEY=VALUE. Prints the accumulated cost."
        ),
        epilog=_keys_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("--scheme", required=True, choices=RULES, help="control scheme")
    run.add_argument(
        "--cost",
        choices=COST_INDICES,
        default=None,
        help="cooperation-cost index for coo/cir: a = (|P1|+|P2|)^2, b = n_l1 + n_l2 + 1",
    )
    run.add_argument("--config", metavar="FILE", default=None, help="YAML file of parameters")
    run.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        dest="overrides",
        help="override one parameter, e.g. --set horizon=12 (repeatable)",
    )
    run.add_argument(
        "--network",
        metavar="FILE",
        default=None,
        help="YAML network file (nodes, links, sources, sinks, positions) instead of the grid",
    )
    run.add_argument("--out", metavar="FILE", required=True, help="where to write the result JSON")
    run.add_argument("--no-progress", action="store_true", help="never show a progress bar")

    seeds = sub.add_parser(
        "seeds",
        help="run a scheme once per pairing seed and write a JSON summary of the costs",
        description="Run one scheme for each pairing seed (controllers compiled once) and "
        "write the per-seed accumulated costs, their mean and spread.",
    )
    seeds.add_argument("--scheme", required=True, choices=RULES, help="control scheme")
    seeds.add_argument("--cost", choices=COST_INDICES, default=None, help="cost index for coo/cir")
    seeds.add_argument("--config", metavar="FILE", default=None, help="YAML file of parameters")
    seeds.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        dest="overrides",
        help="override one parameter (repeatable)",
    )
    seeds.add_argument(
        "--seeds",
        metavar="N",
        type=int,
        nargs="+",
        required=True,
        help="pairing seeds, e.g. --seeds 0 1 2",
    )
    seeds.add_argument(
        "--out", metavar="FILE", required=True, help="where to write the summary JSON"
    )

    sub.add_parser(
        "keys",
        help="list the parameters that --set accepts, with their meaning",
        description="List every experiment parameter, its default and its meaning.",
    )
    # -- coal sweep: the robustness study's batch runner (coal.study.robustness.commands, lazily) --
    sweep = sub.add_parser(
        "sweep",
        help="evaluate Table I and the claims at every point of a parameter space (CSV)",
        description="Evaluate the points of a space file (config/sweep/*.yaml) and write one "
        "CSV row per point, in the design's order.",
    )
    from coal.study.robustness.commands import add_sweep_arguments

    add_sweep_arguments(sweep)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``coal`` command; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    _hint_set_syntax(argv)
    args = _parser().parse_args(argv)
    if args.command == "keys":
        print(_keys_help())
        return 0
    if args.command == "seeds":
        return _seeds(args)
    if args.command == "sweep":
        return _sweep(args)
    try:
        config = load_config(args.config, parse_overrides(args.overrides))
        scheme = _scheme(args.scheme, args.cost)
        network = _network(args.network, config.sampling_time)
        _check_out(args.out)
        if sys.stderr.isatty() and not args.no_progress:
            from tqdm import tqdm

            with tqdm(total=config.steps, desc=scheme.label, unit="step", leave=False) as bar:

                def tick(_k: int) -> None:
                    bar.update()

                result = simulate(config, scheme, network=network, progress=tick)
        else:
            result = simulate(config, scheme, network=network)
    except (ConfigError, SchemeError, NetworkError, SolverError) as exc:
        print(f"coal: error: {exc}", file=sys.stderr)
        return 2
    try:
        result.to_json(args.out)
    except OSError as exc:
        print(f"coal: error: cannot write --out {args.out!r}: {exc.strerror}", file=sys.stderr)
        return 2
    print(
        f"{result.label}: accumulated cost {result.accumulated_cost:.6g} "
        f"(with chi {result.accumulated_cost_with_chi:.6g}) over {config.steps} steps -> {args.out}"
    )
    return 0


def _seeds(args: argparse.Namespace) -> int:
    import json

    from coal.results import atomic_write_text
    from coal.study.seeds import seed_summary

    try:
        config = load_config(args.config, parse_overrides(args.overrides))
        if any(s < 0 for s in args.seeds):
            raise ConfigError(f"--seeds {args.seeds} is not allowed: seeds must be >= 0")
        scheme = _scheme(args.scheme, args.cost)
        _check_out(args.out)
        summary = seed_summary(config, scheme, args.seeds)
    except (ConfigError, SchemeError, SolverError) as exc:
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


def _sweep(args: argparse.Namespace) -> int:
    """``coal sweep``: lazily imports the study's batch runner (not needed by ``coal run``)."""
    from coal.study.robustness.commands import sweep_run

    return sweep_run(args)


def _check_out(out: str) -> None:
    """Refuse an ``--out`` that cannot be written, before any simulation runs."""
    path = Path(out)
    if path.is_dir():
        raise ConfigError(f"--out {out!r} is not allowed: it is a directory, give a file path")
    parent = path.parent
    while not parent.exists():  # atomic_write_text creates missing folders
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"--out {out!r} is not allowed: {str(parent)!r} is not a directory")
    if not os.access(parent, os.W_OK):
        raise ConfigError(f"--out {out!r} is not allowed: {str(parent)!r} is not writable")


def _scheme(rule: str, cost: str | None) -> Scheme:
    """Return the scheme of ``--scheme`` and ``--cost`` (the CLI words a missing cost)."""
    if rule in ("coo", "cir") and cost is None:
        raise ConfigError(f"--cost is required for --scheme {rule}: one of a, b")
    if rule in ("cen", "dec") and cost is not None:
        raise ConfigError(f"--cost {cost} is not allowed with --scheme {rule}")
    return Scheme.of(rule, cost)


def _network(path: str | None, sampling_time: float) -> FlowNetwork | None:
    """Return the network of ``--network FILE``, or ``None`` for the configured grid."""
    return None if path is None else load_network(path, sampling_time)


def _keys_help() -> str:
    """Every settable key with its default and meaning, for ``coal keys`` and ``run --help``."""
    import yaml

    from coal.config import DEFAULTS_PATH

    defaults = yaml.safe_load(DEFAULTS_PATH.read_text())
    lines = ["settable keys (--set KEY=VALUE; null, none or None for no value):"]
    for key, prop in load_schema()["properties"].items():
        lines.append(f"  {key} (default {defaults.get(key)!r}): {prop['description']}")
    return "\n".join(lines)


def _hint_set_syntax(argv: list[str]) -> None:
    """Refuse ``--set KEY VALUE`` with a hint, instead of argparse's 'unrecognized arguments'."""
    for i, arg in enumerate(argv[:-1]):
        nxt = argv[i + 2] if i + 2 < len(argv) else None
        spaced = "=" not in argv[i + 1] and nxt is not None and not nxt.startswith("-")
        if arg == "--set" and spaced:
            print(
                f"coal: error: --set {argv[i + 1]} {nxt}: write --set {argv[i + 1]}={nxt}",
                file=sys.stderr,
            )
            raise SystemExit(2)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
