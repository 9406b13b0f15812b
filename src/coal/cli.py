"""Command line: ``coal run --scheme coo --cost b [--network FILE.yaml] --out result.json``.

The core's commands are ``coal run`` (one closed-loop simulation) and ``coal keys``
(the settable parameters), plus ``coal --version``. Every other command (``coal
seeds``, ``coal sweep``, ``coal check``, ...) belongs to the replication study and
is added through the entry-point group ``coal.commands``: each entry point names a
function ``register(subparsers, common)`` that adds its subcommands, with
``common`` (the parent parser holding ``--config`` and ``--set``) as a parent where
they take parameters, and sets ``handler`` (``args -> exit status``) as a default;
``args.argv`` is the command line as given.
So the core never imports :mod:`coal.study`, one ``coal`` command reaches every
command, and a package can add commands without editing this file.
"""

from __future__ import annotations

import argparse
import difflib
import os
import sys
from collections.abc import Sequence
from importlib.metadata import entry_points
from pathlib import Path

from coal._version import __version__
from coal.config import Config, ConfigError, load_config, load_schema, parse_overrides
from coal.mpc import SolverError
from coal.network import FlowNetwork, NetworkError, load_network
from coal.scheme import COST_INDICES, RULES, Scheme
from coal.simulate import GRID_KEYS, simulate

__all__ = ["COMMAND_GROUP", "check_out", "common_parser", "load_run_config", "main", "scheme_of"]

#: The entry-point group whose members add commands to ``coal`` (see the module docstring).
COMMAND_GROUP = "coal.commands"

_COST_HELP = (
    "cooperation-cost index of coo/cir: a = (|P1|+|P2|)^2, b = n_l1 + n_l2 + 1 (Sec. V); "
    "cen and dec have no cooperation cost, so with them it is ignored, with a note"
)


def common_parser() -> argparse.ArgumentParser:
    """Return the parent parser of ``--config`` and ``--set``, shared by every command."""
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--config", metavar="FILE", default=None, help="YAML file of parameters")
    p.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        dest="overrides",
        help="override one parameter, e.g. --set horizon=12 (repeatable; see `coal keys`)",
    )
    return p


def _parser(plugins: bool = True) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="coal",
        description=(
            "Coalitional MPC (Fele, Maestre & Camacho, ACC 2015): simulate a network of "
            "storage nodes (the paper's grid, or your own with --network) under centralized, "
            "decentralized or coalitional control, and run the replication study."
        ),
    )
    p.add_argument("--version", action="version", version=f"coal {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    common = common_parser()
    run = sub.add_parser(
        "run",
        parents=[common],
        help="run one closed-loop simulation and write its result record as JSON",
        description=(
            "Run one closed-loop simulation. Parameters come from the packaged defaults, "
            "then --config FILE, then each --set KEY=VALUE. Prints the accumulated cost."
        ),
        epilog=_keys_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("--scheme", required=True, choices=RULES, help="control scheme")
    run.add_argument("--cost", choices=COST_INDICES, default=None, help=_COST_HELP)
    run.add_argument(
        "--network",
        metavar="FILE",
        default=None,
        help="YAML network file (nodes, links, sources, sinks, positions) instead of the "
        "grid; the grid's keys (grid_size, input_max, source_max) then cannot be set",
    )
    run.add_argument(
        "--out",
        metavar="FILE",
        required=True,
        help="where to write the result JSON (missing parent directories are created)",
    )
    run.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    run.set_defaults(handler=_run)
    keys = sub.add_parser(
        "keys",
        help="list the parameters that --set accepts, with their meaning",
        description="List every experiment parameter, its default, its meaning and its values.",
    )
    keys.set_defaults(handler=_keys)
    if plugins:
        for ep in sorted(entry_points(group=COMMAND_GROUP), key=lambda e: e.name):
            ep.load()(sub, common)
    return p


#: The core's own commands: they parse without loading any plugin, so ``coal run``
#: runs exactly the core (the workflow tracks its imports as a rule's inputs).
_CORE_COMMANDS = ("run", "keys")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``coal`` command; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv in (["--version"], ["-V"]):  # answered before any parser or plugin is built
        print(f"coal {__version__}")
        return 0
    _hint_set_syntax(argv)
    first = next((a for a in argv if not a.startswith("-")), None)
    args = _parser(plugins=first not in _CORE_COMMANDS).parse_args(argv)
    args.argv = argv  # a plugin's handler may re-parse its own command line
    status: int = args.handler(args)
    return status


def _keys(_args: argparse.Namespace) -> int:
    print(_keys_help())
    return 0


def _run(args: argparse.Namespace) -> int:
    try:
        config = load_run_config(args, network=args.network)
        scheme = scheme_of(args.scheme, args.cost)
        network = _network(args.network, config.sampling_time)
        check_out(args.out)
        if sys.stderr.isatty() and not args.no_progress:
            from tqdm import tqdm

            with tqdm(total=config.steps, desc=scheme.label, unit="step", leave=False) as bar:

                def tick(_k: int) -> None:
                    bar.update()

                result = simulate(config, scheme, network=network, progress=tick)
        else:
            result = simulate(config, scheme, network=network)
    except (ConfigError, NetworkError, SolverError) as exc:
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


def load_run_config(args: argparse.Namespace, network: str | None = None) -> Config:
    """Return the configuration of ``--config FILE`` and each ``--set KEY=VALUE``.

    An unknown ``--set`` key is refused with the nearest allowed key; with a
    ``network`` file, so is a key that only describes the paper's grid.

    Raises
    ------
    ConfigError
        Naming the key, the value and what is allowed.

    """
    overrides = parse_overrides(args.overrides)
    allowed = list(load_schema()["properties"])
    for key in overrides:
        if key not in allowed:
            near = difflib.get_close_matches(key, allowed, n=1)
            hint = f"did you mean {near[0]!r}? " if near else ""
            raise ConfigError(
                f"unknown config key {key!r} (value {overrides[key]!r}); {hint}"
                f"allowed keys: {', '.join(sorted(allowed))} (coal keys lists them)"
            )
    if network is not None:
        given = dict.fromkeys(overrides) | dict.fromkeys(_file_keys(args.config))
        for key in (k for k in given if k in GRID_KEYS):
            raise ConfigError(
                f"{key} is not allowed with --network: it describes the paper's grid, and the "
                f"network file {network!r} replaces the grid (set bounds in the file: "
                "sources[].max, sinks[].max, input_max)"
            )
    return load_config(args.config, overrides)


def _file_keys(path: str | None) -> list[str]:
    """Return the keys a ``--config`` file sets (none if unreadable: load_config says why)."""
    if path is None:
        return []
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return []
    return [str(k) for k in data] if isinstance(data, dict) else []


def scheme_of(rule: str, cost: str | None) -> Scheme:
    """Return the scheme of ``--scheme`` and ``--cost``.

    ``--cost`` is required for COO and CIR. With CEN or DEC, which pay no
    cooperation cost, it is ignored with a note on stderr, so that one set of
    flags can loop over every scheme.
    """
    if rule in ("coo", "cir") and cost is None:
        raise ConfigError(f"--cost is required for --scheme {rule}: one of a, b")
    if rule in ("cen", "dec") and cost is not None:
        print(
            f"coal: note: --cost {cost} is ignored with --scheme {rule} "
            "(only coo and cir pay a cooperation cost)",
            file=sys.stderr,
        )
        cost = None
    return Scheme.of(rule, cost)


def check_out(out: str) -> None:
    """Refuse an ``--out`` that cannot be written, before any simulation runs.

    Missing parent directories are allowed: the writer creates them.
    """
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


def _network(path: str | None, sampling_time: float) -> FlowNetwork | None:
    """Return the network of ``--network FILE``, or ``None`` for the configured grid."""
    return None if path is None else load_network(path, sampling_time)


def _keys_help() -> str:
    """Every settable key with its default, meaning and values, for ``coal keys`` and ``--help``."""
    import yaml

    from coal.config import DEFAULTS_PATH

    defaults = yaml.safe_load(DEFAULTS_PATH.read_text())
    lines = ["settable keys (--set KEY=VALUE; null, none or None for no value):"]
    for key, prop in load_schema()["properties"].items():
        line = f"  {key} (default {defaults.get(key)!r}): {prop['description']}"
        if "enum" in prop:
            line += f" One of: {', '.join(str(v) for v in prop['enum'])}."
        lines.append(line)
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
