"""The one owner of ``cells.csv``: its columns, the writer, the reader and the merge.

Every cell evaluated has one row per ``table_cost`` reading, whatever happened to it: a
cell rejected early, or whose QP failed, keeps its row, with the ``status`` and the
reason. Floats are written at :data:`~coal.study.precision.DIGITS` significant digits
(rounding-level values as 0), so that a file depends only on its rows: the merge sorts
them by cell, and the result is byte-identical whatever the chunk sizes, ``-j`` or
interruptions.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from coal.results import atomic_write_text
from coal.study import precision
from coal.study.identification.lattice import CELL_AXES

__all__ = [
    "ANCHOR_COLUMNS",
    "CLAIM_IDS",
    "COLUMNS",
    "format_value",
    "merge",
    "read_rows",
    "write_rows",
]

#: Claims measured in the census: 1 from the plant's DEC run, 2, 3, 5, 6, 7 from the
#: cell's runs. Claim 4 needs CIR runs, an identity of the implementation (CIR merges iff
#: COO does), checked by the pipeline (results/claims.md), not per cell.
CLAIM_IDS: tuple[int, ...] = (1, 2, 3, 5, 6, 7)
#: Columns of cells.csv, in order.
COLUMNS: tuple[str, ...] = (
    "stage",
    *CELL_AXES,
    "table_cost",
    "status",
    "state_weight",
    "source_max",
    "seeds",
    "CEN",
    "DEC",
    "COO(a)",
    "COO(b)",
    "COO(a) std",
    "COO(b) std",
    "err_CEN",
    "err_DEC",
    "err_COO(a)",
    "err_COO(b)",
    "max_abs_err",
    "printed",
    "stage COO(a)",
    "stage COO(b)",
    *(f"claim_{i}" for i in CLAIM_IDS),
)
#: Columns of anchors.csv (stage 0): one row per plant.
ANCHOR_COLUMNS: tuple[str, ...] = (
    "steps",
    "horizon",
    "input_weight",
    "input_max",
    "status",
    "state_weight",
    "source_max",
    "CEN",
    "DEC",
    "claim_1",
    "runs",
)
_INT = {"steps", "horizon", "bargaining_period", "coalition_lifetime", "seeds", "runs", "stage"}
_STR = {"pairing", "standing_chi", "table_cost", "status", "plant"}
_BOOL = {"printed"}


def format_value(value: Any) -> str:
    """Return a CSV cell: floats at DIGITS significant digits, ``None`` and NaN empty."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return ""
        v = precision.rounded(value, precision.DIGITS)
        return repr(float(f"{v:.{precision.DIGITS}g}"))
    return str(value)


def _parse(col: str, text: str) -> Any:
    if text == "":
        return None if col == "input_max" or col in _STR else math.nan
    if col in _STR:
        return text
    if col in _BOOL:
        return text == "true"
    if col in _INT:
        return int(text)
    return float(text)


def write_rows(
    path: str | Path, rows: Iterable[Mapping[str, Any]], columns: Sequence[str] = COLUMNS
) -> None:
    """Write ``rows`` atomically (a killed job leaves no file that looks finished)."""
    atomic_write_text(path, precision.csv_text(rows, columns, format_value))


def read_rows(path: str | Path, columns: Sequence[str] = COLUMNS) -> list[dict[str, Any]]:
    """Read a file written by :func:`write_rows`; refuse one with other columns."""
    with Path(path).open(newline="") as fh:
        r = csv.reader(fh)
        header = next(r)
        if tuple(header) != tuple(columns):
            raise ValueError(f"{path}: columns {header} are not {list(columns)}")
        return [{c: _parse(c, v) for c, v in zip(columns, line, strict=True)} for line in r]


def _sort_key(row: Mapping[str, Any], columns: Sequence[str]) -> tuple[Any, ...]:
    key: list[Any] = []
    for c in columns:
        if c in ("status",) or c not in (*CELL_AXES, "table_cost", "stage"):
            continue
        v = row[c]
        key.append((0, -1.0) if v is None else (1, v))
    return tuple(key)


def merge(
    chunks: Sequence[str | Path], out: str | Path, columns: Sequence[str] = COLUMNS
) -> list[dict[str, Any]]:
    """Concatenate chunk files into ``out``, rows sorted by cell; refuse duplicate cells."""
    rows = [row for p in chunks for row in read_rows(p, columns)]
    rows.sort(key=lambda r: _sort_key(r, columns))
    keys = [_sort_key(r, columns) for r in rows]
    if len(set(keys)) != len(keys):
        raise ValueError(f"{out}: the chunks hold a cell twice")
    # rows round-tripped through the text: the merged file is the chunks' bytes, re-sorted
    write_rows(out, rows, columns)
    return rows
