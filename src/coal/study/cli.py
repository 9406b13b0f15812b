"""The study's command line, run by the workflow's rules: ``coal COMMAND``.

* ``check``: compare the reproduced Table I with ``references.yaml`` (rule ``check``);
* ``claims``: evaluate the seven claims of Sec. V (rule ``claims``); exit status 1 only if
  an identity or a claim implied by Table I fails (an informative claim is a finding);
* ``readme``: inject a generated Markdown block between the README's markers (``--section
  identification``: the census's summary.md, also into docs/guide/identification.md);
* ``record``: write a run's configuration record (rule ``run_config``);
* ``design``: draw a robustness space's design once, for its chunks (rule ``sweep_design``);
* ``sweep``: evaluate points of a robustness space (rule ``sweep_chunk``; also ``coal sweep``);
* ``merge``: join a sweep's chunk CSVs into ``points.csv`` in point order (rule ``sweep_merge``).

The library modules (:mod:`~coal.study.check`, :mod:`~coal.study.claims`,
:mod:`~coal.study.tables`) hold the logic; this module only parses arguments,
reads the files and reports, with exit status 0 (pass), 1 (a check failed) or
2 (bad input). With ``--report-only`` (an experiment's check) a failed check
is reported and written the same way, with exit status 0.

The commands reach the one ``coal`` command through the entry point
``coal.commands`` (:func:`register`); ``python -m coal.study.cli COMMAND``, the
old spelling, still works and says so.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from coal.results import SimulationResult, atomic_write_text

__all__ = ["main", "register"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m coal.study.cli", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    check = sub.add_parser("check", help="compare Table I with the published values")
    check.add_argument("--table", required=True, help="results/table1.json")
    check.add_argument("--references", required=True, help="references.yaml")
    check.add_argument("--md", required=True, help="where to write the Markdown report")
    check.add_argument("--json", required=True, help="where to write the JSON verdict")
    check.add_argument("--report-only", action="store_true", help=_REPORT_ONLY)
    claims = sub.add_parser("claims", help="check the seven claims of Section V")
    claims.add_argument("--results", nargs="+", required=True, help="SimulationResult JSON files")
    claims.add_argument("--seeds", nargs="*", default=[], help="seed summaries (coal seeds)")
    claims.add_argument("--json", required=True, help="output claims JSON")
    claims.add_argument("--md", required=True, help="output claims Markdown")
    claims.add_argument("--report-only", action="store_true", help=_REPORT_ONLY)
    readme = sub.add_parser("readme", help="inject a Markdown block between the README markers")
    readme.add_argument("--table", required=True, help="Markdown file to inject")
    readme.add_argument("--readme", required=True, help="the README to update in place")
    readme.add_argument("--stamp", required=True, help="file that receives the injected block")
    readme.add_argument(
        "--section",
        choices=("table1", "robustness", "identification"),
        default="table1",
        help="which generated README section: its markers",
    )
    record = sub.add_parser("record", help="write a run's configuration record as JSON")
    record.add_argument("--record", required=True, help="the record, as JSON text")
    record.add_argument("--out", required=True, help="where to write it")
    _add_robustness_commands(sub)
    return p


def _add_robustness_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``design``, ``sweep`` and ``merge``: the robustness study's sampler and its chunks' merge."""
    from coal.study.robustness.commands import (
        add_design_arguments,
        add_merge_arguments,
        add_sweep_arguments,
    )

    design = sub.add_parser("design", help="draw a parameter space's design once (JSON)")
    add_design_arguments(design)
    sweep = sub.add_parser(
        "sweep", help="evaluate Table I and the claims at points of a parameter space (CSV)"
    )
    add_sweep_arguments(sweep)
    merge = sub.add_parser("merge", help="merge a sweep's chunk CSVs into one, in point order")
    add_merge_arguments(merge)


_REPORT_ONLY = "exit 0 even when the check fails (an experiment's check is a report)"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = _parser().parse_args(argv)
    commands = {"check": _check, "claims": _claims, "readme": _readme, "record": _record}
    commands.update({"design": _design, "sweep": _sweep, "merge": _merge})
    command = commands[args.command]
    return command(args)


def _check(args: argparse.Namespace) -> int:
    from coal.study.check import compare, report_markdown
    from coal.study.precision import stable_json
    from coal.study.tables import load_references, read_table1

    try:
        refs = load_references(args.references)
        rows = read_table1(args.table)
    except (OSError, ValueError, KeyError) as exc:
        print(f"coal check: error: {exc}", file=sys.stderr)
        return 2
    comparisons = compare(rows, refs)
    failed = [c for c in comparisons if not c.passed]
    report = report_markdown(comparisons, args.table, args.references, report_only=args.report_only)
    atomic_write_text(args.md, report)
    verdict = {
        "passed": not failed,
        "failed": [c.label for c in failed],
        "entries": [asdict(c) for c in comparisons],
    }
    atomic_write_text(args.json, stable_json(verdict))
    for c in comparisons:
        print(f"coal check: {c.message()}", file=sys.stderr if not c.passed else sys.stdout)
    if failed:
        print(
            "coal check: FAILED, out of tolerance: " + ", ".join(c.label for c in failed),
            file=sys.stderr,
        )
        return _failed(args)
    print(f"coal check: all {len(comparisons)} entries within tolerance")
    return 0


def _claims(args: argparse.Namespace) -> int:
    from coal.study.claims import claim_classes, evaluate_claims, summary_label, write_claims

    try:
        results = {}
        for p in args.results:
            r = SimulationResult.from_json(p)
            results[r.label] = r
        summaries = {}
        for p in args.seeds:
            with Path(p).open() as fh:
                d = json.load(fh)
            summaries[summary_label(d)] = d
        claims = evaluate_claims(results, summaries)
        reading = str(next(iter(results.values())).config.get("table_cost", "stage"))
    except (OSError, ValueError, KeyError, StopIteration) as exc:
        print(f"coal claims: error: {exc}", file=sys.stderr)
        return 2
    classes = claim_classes(0.01, reading)
    write_claims(claims, args.json, args.md, classes)
    failed = [c for c in claims if not c.passed]
    print(f"{len(claims) - len(failed)}/{len(claims)} claims pass")
    for c in failed:
        print(f"failed ({classes[c.id]}): claim {c.id} ({c.statement})", file=sys.stderr)
    # identities and claims Table I forces check the pipeline and the fit; an informative
    # claim that fails is a finding about the paper, reported, not an error of the run
    broken = [c for c in failed if classes[c.id] != "informative"]
    if broken:
        return _failed(args)
    return 0


def _failed(args: argparse.Namespace) -> int:
    """Exit status of a failed check: 1, or 0 with ``--report-only``."""
    if args.report_only:
        print(f"coal {args.command}: report only (an experiment): exit status 0", file=sys.stderr)
        return 0
    return 1


def _design(args: argparse.Namespace) -> int:
    from coal.study.robustness.commands import design_run

    return design_run(args)


def _sweep(args: argparse.Namespace) -> int:
    from coal.study.robustness.commands import sweep_run

    return sweep_run(args)


def _merge(args: argparse.Namespace) -> int:
    from coal.study.robustness.commands import merge_run

    return merge_run(args)


def _readme(args: argparse.Namespace) -> int:
    from types import ModuleType

    from coal.study import tables

    module: ModuleType
    if args.section == "table1":
        module = tables
    elif args.section == "identification":
        from coal.study.identification import report as module
    else:
        from coal.study.robustness import summary as module
    block = Path(args.table).read_text()
    readme = Path(args.readme)
    try:
        new = tables.inject_markdown(
            readme.read_text(), block, module.README_START, module.README_END
        )
    except ValueError as exc:
        print(f"coal readme: error: {args.readme}: {exc}", file=sys.stderr)
        return 2
    if new != readme.read_text():
        atomic_write_text(readme, new)
    atomic_write_text(args.stamp, block)
    return 0


def _record(args: argparse.Namespace) -> int:
    from coal.study.precision import stable_json

    try:
        record = json.loads(args.record)
    except json.JSONDecodeError as exc:
        print(f"coal record: error: --record is not JSON: {exc}", file=sys.stderr)
        return 2
    atomic_write_text(args.out, stable_json(record))
    return 0


def register(subparsers: Any, common: argparse.ArgumentParser) -> None:
    """Add every command of :func:`_parser` to ``coal`` (entry point ``coal.commands``).

    Each becomes ``coal COMMAND`` with the same options (copied as a parent), and
    runs through :func:`main`, so that the two spellings cannot drift apart.
    """
    del common  # these commands read result files, not experiment parameters
    own = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in own._choices_actions}
    for name, parser in own.choices.items():
        cmd = subparsers.add_parser(
            name, parents=[parser], add_help=False, help=helps.get(name),
            description=parser.description,
        )  # fmt: skip
        cmd.set_defaults(handler=_from_coal)


def _from_coal(args: argparse.Namespace) -> int:
    return main(args.argv)


if __name__ == "__main__":  # pragma: no cover
    print(
        "coal: note: `python -m coal.study.cli COMMAND` is deprecated; run `coal COMMAND`",
        file=sys.stderr,
    )
    raise SystemExit(main())
