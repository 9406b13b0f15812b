"""Table I of the paper: accumulated costs, reproduced next to the published values.

The paper's Table I (Sec. V) reports the accumulated cost ``sum_k l(k)`` of
eq. (16) for CEN, DEC, COO(a) and COO(b); its footnote says CIR coincides with
COO. The reproduced value of CEN and DEC is their single (deterministic) run;
that of COO and CIR is the mean over the pairing seeds of a ``coal seeds``
summary, because the random pairing makes one run a sample, not the number.

The published values live in ``references.yaml`` with their source and their
relative tolerance; :func:`load_references` reads and checks that file.
Everything is written atomically, so an interrupted run leaves either the old
file or the new one, never half of one.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from importlib import resources
from itertools import pairwise
from pathlib import Path
from typing import Any

import yaml

from coal.results import SimulationResult, atomic_write_text
from coal.scheme import SCHEMES, Scheme
from coal.study.precision import rounded, stable_json

__all__ = [
    "MAX_TOLERANCE",
    "README_END",
    "README_START",
    "REFERENCES_PATH",
    "RUNS",
    "Reference",
    "Row",
    "Table1",
    "build_table1",
    "inject_markdown",
    "load_references",
    "read_table1",
    "run_label",
]

#: The simulations of Table I, in the paper's column order (CIR after COO).
RUNS: tuple[str, ...] = tuple(s.run_id for s in SCHEMES)

#: The paper's published numbers: the one place they are written, shipped as package data
#: (the repository's ``references.yaml`` links to it). Workflow rules and notebooks pass
#: their own path; this file is the default of the library's paper-derived constants.
REFERENCES_PATH = Path(str(resources.files("coal.study") / "references.yaml"))

#: No reference may be compared more loosely than this relative tolerance.
MAX_TOLERANCE = 0.02

#: Markers between which the README carries the generated table.
README_START = "<!-- table1:start -->"
README_END = "<!-- table1:end -->"


def run_label(run: str) -> str:
    """Table label of a run id: ``'coo_b'`` -> ``'COO(b)'``, ``'cen'`` -> ``'CEN'``."""
    return Scheme.parse(run).label


@dataclass(frozen=True)
class Reference:
    """One published number.

    Attributes
    ----------
    label
        Table label, e.g. ``'COO(b)'``.
    value
        The published accumulated cost (dimensionless, as in the paper).
    source
        Where it is published, e.g. ``'Table I, ACC 2015'``.
    tolerance
        Allowed relative difference ``|reproduced - value| / value``.

    """

    label: str
    value: float
    source: str
    tolerance: float


def load_references(path: str | Path) -> dict[str, Reference]:
    """Read the ``table1`` section of a references file.

    Returns
    -------
    dict
        Label -> :class:`Reference`, in file order.

    Raises
    ------
    ValueError
        If the file is not a mapping with a ``table1`` mapping, or an entry lacks
        a finite positive ``value``, a non-empty ``source`` or a ``tolerance`` in
        ``(0, MAX_TOLERANCE]``; the message names the entry, the field and the value.

    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"references file {str(path)!r} is not valid YAML: {exc}") from exc
    if not isinstance(data, dict) or not isinstance(data.get("table1"), dict):
        raise ValueError(f"references file {str(path)!r} must hold a mapping 'table1: {{...}}'")
    refs: dict[str, Reference] = {}
    for label, entry in data["table1"].items():
        where = f"references {str(path)!r}, entry {label!r}"
        if not isinstance(entry, dict):
            raise ValueError(f"{where} must be a mapping with value, source and tolerance")
        value, source, tol = entry.get("value"), entry.get("source"), entry.get("tolerance")
        if not isinstance(value, int | float) or not _is_number(value) or not value > 0:
            raise ValueError(f"{where}: value = {value!r} is not allowed: must be a number > 0")
        if not isinstance(source, str) or not source.strip():
            raise ValueError(f"{where}: source = {source!r} is not allowed: must be a text")
        if not isinstance(tol, int | float) or not _is_number(tol) or not 0 < tol <= MAX_TOLERANCE:
            raise ValueError(
                f"{where}: tolerance = {tol!r} is not allowed: must be a relative tolerance "
                f"in (0, {MAX_TOLERANCE}]"
            )
        refs[str(label)] = Reference(str(label), float(value), source, float(tol))
    return refs


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class Row:
    """One column of the paper's Table I (a row here).

    Attributes
    ----------
    run, label
        Run id (``'coo_b'``) and table label (``'COO(b)'``).
    reproduced
        The reproduced accumulated cost: the single run for CEN/DEC, the mean
        over the pairing seeds for COO/CIR.
    seed_run
        The accumulated cost of the single run at the configured seed (the run
        that the figures show).
    std
        Sample standard deviation over the pairing seeds (``None`` for CEN/DEC).
    n_seeds
        Number of pairing seeds behind ``reproduced`` (1 for CEN/DEC).
    paper, source, tolerance
        The published value, its source and relative tolerance; ``None`` when
        the paper publishes no number (CIR).
    rel_diff
        ``(reproduced - paper) / paper``, or ``None``.
    within
        ``|rel_diff| <= tolerance``, or ``None``.

    """

    run: str
    label: str
    reproduced: float
    seed_run: float
    std: float | None
    n_seeds: int
    paper: float | None
    source: str | None
    tolerance: float | None
    rel_diff: float | None
    within: bool | None


@dataclass(frozen=True)
class Table1:
    """The reproduced Table I.

    Attributes
    ----------
    rows
        One :class:`Row` per run, in :data:`RUNS` order.
    table_cost
        Which accumulated cost is reported (``'stage'`` or ``'stage_plus_chi'``).
    pairing_seeds
        The seeds behind the COO/CIR means.
    config
        The experiment configuration of the runs (identical for all of them).

    """

    rows: tuple[Row, ...]
    table_cost: str
    pairing_seeds: tuple[int, ...]
    config: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON-serialisable dict (no timestamps, so reruns are byte-identical)."""
        return {
            "table": "Table I, accumulated costs",
            "table_cost": self.table_cost,
            "pairing_seeds": list(self.pairing_seeds),
            "rows": [asdict(r) for r in self.rows],
            "config": dict(self.config),
        }

    def to_csv(self) -> str:
        """Return the rows as CSV text, one line per run."""
        buf = io.StringIO()
        names = list(Row.__dataclass_fields__)
        writer = csv.DictWriter(buf, fieldnames=names, lineterminator="\n")
        writer.writeheader()
        for r in self.rows:
            # floats at the committed precision (coal.study.precision.DIGITS)
            writer.writerow({k: "" if v is None else v for k, v in rounded(asdict(r)).items()})
        return buf.getvalue()

    def to_markdown(self) -> str:
        """Return a Markdown table: paper, reproduced, relative difference, in units of 10^4."""
        seeds = self.pairing_seeds
        lines = [
            "| Scheme | Paper (·10⁴) | Reproduced (·10⁴) | Rel. diff. | Tolerance | Within |",
            "|---|---:|---:|---:|---:|:---:|",
        ]
        for r in self.rows:
            paper = "—" if r.paper is None else f"{r.paper / 1e4:.2f}"
            repro = f"{r.reproduced / 1e4:.3f}"
            if r.std is not None and r.n_seeds > 1:
                repro += f" ± {r.std / 1e4:.3f}"
            diff = "—" if r.rel_diff is None else f"{100 * r.rel_diff:+.1f} %"
            tol = "—" if r.tolerance is None else f"± {100 * r.tolerance:.1f} %"
            ok = "—" if r.within is None else ("yes" if r.within else "**no**")
            lines.append(f"| {r.label} | {paper} | {repro} | {diff} | {tol} | {ok} |")
        cost = {
            "stage": "eq. (16) summed over the run",
            "stage_plus_chi": "eq. (16) plus the cooperation costs paid",
        }.get(self.table_cost, self.table_cost)
        pairing = self.config.get("pairing")
        if pairing == "random":
            spread = f"mean ± sample std over the random-pairing seeds {', '.join(map(str, seeds))}"
        else:
            spread = f"one run (pairing {pairing!r} is deterministic, so no seed spread)"
        lines += [
            "",
            f"Accumulated cost: {cost}. COO and CIR: {spread}; CEN and DEC are deterministic. "
            "The paper publishes no CIR numbers (its footnote: CIR coincides with COO).",
        ]
        return "\n".join(lines) + "\n"

    def describe(self) -> str:
        """Return sentences comparing the reproduced ordering and ratios with the paper's."""
        by = {r.label: r for r in self.rows}
        paper = {r.label: r.paper for r in self.rows if r.paper is not None}
        ours = {k: by[k].reproduced for k in paper}
        order_p, order_o = _ordering(paper), _ordering(ours)
        same = order_p == order_o
        lines = [
            f"Ordering of the accumulated costs: paper {order_p}; "
            f"reproduced {order_o} ({'the same' if same else 'DIFFERENT'})."
        ]
        if "CEN" in paper and "DEC" in paper:
            lines.append(
                f"DEC / CEN: paper {paper['DEC'] / paper['CEN']:.2f}, "
                f"reproduced {ours['DEC'] / ours['CEN']:.2f}."
            )
        for k in ("COO(a)", "COO(b)"):
            if k in paper and "CEN" in paper:
                lines.append(
                    f"{k} / CEN: paper {paper[k] / paper['CEN']:.3f}, "
                    f"reproduced {ours[k] / ours['CEN']:.3f}."
                )
        out = [r.label for r in self.rows if r.within is False]
        lines.append(
            "Every published number is within its tolerance."
            if not out
            else f"Out of tolerance: {', '.join(out)}."
        )
        cir = [r for r in self.rows if r.run.startswith("cir")]
        for r in cir:
            coo = by.get(r.label.replace("CIR", "COO"))
            if coo is not None:
                lines.append(
                    f"{r.label} vs {coo.label}: {r.reproduced:.6g} vs {coo.reproduced:.6g} "
                    f"(the paper: CIR coincides with COO)."
                )
        return "\n".join(lines)

    def write(self, json_path: str | Path, csv_path: str | Path, md_path: str | Path) -> None:
        """Write the JSON, CSV and Markdown forms, each atomically."""
        # floats at the committed precision, which absorbs cross-machine rounding
        atomic_write_text(json_path, stable_json(self.to_dict()))
        atomic_write_text(csv_path, self.to_csv())
        atomic_write_text(md_path, self.to_markdown())


def _ordering(values: Mapping[str, float], rtol: float = 1e-9) -> str:
    """``'CEN < COO(b) < COO(a) < DEC'``, with ``=`` between values equal to ``rtol``."""
    keys = sorted(values, key=lambda k: values[k])
    out = keys[:1]
    for prev, k in pairwise(keys):
        same = abs(values[k] - values[prev]) <= rtol * abs(values[prev])
        out += ["=" if same else "<", k]
    return " ".join(out)


def build_table1(
    results: Mapping[str, SimulationResult],
    seed_summaries: Mapping[str, Mapping[str, Any]],
    references: Mapping[str, Reference],
) -> Table1:
    """Assemble Table I.

    Parameters
    ----------
    results
        Run id (:data:`RUNS`) -> its simulation result.
    seed_summaries
        Run id -> ``coal seeds`` summary, for every coalitional run (``coo_*``, ``cir_*``).
    references
        Label -> published value, from :func:`load_references`.

    Returns
    -------
    Table1
        One row per run, in :data:`RUNS` order.

    Raises
    ------
    ValueError
        If a run is missing, the runs disagree on a configuration key, or a seed
        summary was computed for another configuration or cost.

    """
    missing = [r for r in RUNS if r not in results]
    if missing:
        raise ValueError(f"Table I needs the runs {', '.join(missing)}; got {sorted(results)}")
    config = _common_config(results)
    seeds: tuple[int, ...] = ()
    rows = []
    for run in RUNS:
        res = results[run]
        label = run_label(run)
        if res.label != label:
            raise ValueError(f"result given for {run!r} is a {res.label} run")
        reproduced, std, n = res.table_cost, None, 1
        if run.startswith(("coo", "cir")):
            summary = seed_summaries.get(run)
            if summary is None:
                raise ValueError(f"Table I needs the pairing-seed summary of {label}")
            _check_summary(run, summary, config)
            reproduced, std, n = (
                float(summary["mean"]),
                float(summary["std"]),
                len(summary["seeds"]),
            )
            seeds = tuple(int(s) for s in summary["seeds"])
        ref = references.get(label)
        rel = None if ref is None else (reproduced - ref.value) / ref.value
        rows.append(
            Row(
                run=run,
                label=label,
                reproduced=reproduced,
                seed_run=res.table_cost,
                std=std,
                n_seeds=n,
                paper=None if ref is None else ref.value,
                source=None if ref is None else ref.source,
                tolerance=None if ref is None else ref.tolerance,
                rel_diff=rel,
                within=None if ref is None or rel is None else bool(abs(rel) <= ref.tolerance),
            )
        )
    return Table1(tuple(rows), str(config["table_cost"]), seeds, config)


def _common_config(results: Mapping[str, SimulationResult]) -> dict[str, Any]:
    first = results[RUNS[0]].config
    for run in RUNS[1:]:
        other = results[run].config
        diff = sorted(k for k in first.keys() | other.keys() if first.get(k) != other.get(k))
        if diff:
            k = diff[0]
            raise ValueError(
                f"runs {RUNS[0]!r} and {run!r} used different configurations: "
                f"{k} = {first.get(k)!r} vs {other.get(k)!r}"
            )
    return dict(first)


def _check_summary(run: str, summary: Mapping[str, Any], config: Mapping[str, Any]) -> None:
    scheme, _, cost = run.partition("_")
    if summary.get("scheme") != scheme or summary.get("cost") != cost:
        raise ValueError(
            f"seed summary given for {run!r} is for scheme {summary.get('scheme')!r}, "
            f"cost {summary.get('cost')!r}"
        )
    other = {k: v for k, v in summary["config"].items() if k != "seed"}
    mine = {k: v for k, v in config.items() if k != "seed"}
    if other != mine:
        k = sorted(k for k in other.keys() | mine.keys() if other.get(k) != mine.get(k))[0]
        raise ValueError(
            f"seed summary of {run!r} used another configuration: {k} = {other.get(k)!r}, "
            f"the runs {mine.get(k)!r}"
        )


def read_table1(path: str | Path) -> list[dict[str, Any]]:
    """Return the rows of a ``table1.json`` written by :meth:`Table1.write`, as dicts."""
    data = json.loads(Path(path).read_text())
    rows: list[dict[str, Any]] = data["rows"]
    return rows


def inject_markdown(
    document: str, block: str, start: str = README_START, end: str = README_END
) -> str:
    """Return ``document`` with the text between the ``start`` and ``end`` markers replaced.

    Raises
    ------
    ValueError
        If either marker is missing, or they appear out of order or more than once.

    """
    if document.count(start) != 1 or document.count(end) != 1:
        raise ValueError(f"the document must contain {start!r} and {end!r} exactly once each")
    head, rest = document.split(start)
    if end not in rest:
        raise ValueError(f"{end!r} must come after {start!r}")
    _, tail = rest.split(end)
    return f"{head}{start}\n{block.rstrip()}\n{end}{tail}"
