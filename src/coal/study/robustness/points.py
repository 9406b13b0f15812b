"""``points.csv``, the sweep's results: its columns, writer, reader and merge.

The one owner of the file's layout. The sampler (:mod:`.sweep`) writes rows
with :func:`write_rows`, the workflow merges chunks with :func:`merge_chunks`,
and the analysis reads them with :func:`read_points`. The columns
(:data:`COLUMNS`):

* ``point``: the row's index in the space's design (:meth:`.space.Space.unit_design`):
  the analysis matches a row to its design row by this index, never by
  decoding the design again;
* every config key (the point's resolved configuration);
* ``cen, dec, coo_a, coo_b``: Table I's accumulated costs (:data:`ENTRIES`);
* ``coo_a_std, coo_b_std``: the pairing seeds' spread (ddof = 1; 0 for one run);
* ``err_*``: ``(value - paper) / paper`` against ``references.yaml``;
  ``max_abs_err``: the largest ``|err_*|``;
* ``claim_1 ... claim_7``: each claim's signed margin (positive: it holds);
* ``status``: ``ok``, or the reason the point failed;
* ``runtime_s``: the point's wall time, or empty when the times went to a
  separate timings file (:data:`TIMING_COLUMNS`), so that the results are
  byte-identical from run to run.

Floats are written at the committed artifacts' precision
(:mod:`coal.study.precision`: 6 significant digits, magnitudes below 1e-12 as 0).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coal.config import load_schema
from coal.results import atomic_write_text
from coal.study import precision

__all__ = [
    "CLAIMS",
    "CLAIM_IDS",
    "COLUMNS",
    "CONFIG_KEYS",
    "ENTRIES",
    "ERRORS",
    "OUTPUTS",
    "TABLE1_COLUMNS",
    "TIMING_COLUMNS",
    "Points",
    "format_value",
    "merge_chunks",
    "read_points",
    "read_rows",
    "write_rows",
]

CLAIM_IDS: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 7)
CONFIG_KEYS: tuple[str, ...] = tuple(load_schema()["properties"])
#: Table I's entries: column name -> (label in references.yaml, scheme, cost index).
ENTRIES: dict[str, tuple[str, str, str | None]] = {
    "cen": ("CEN", "cen", None),
    "dec": ("DEC", "dec", None),
    "coo_a": ("COO(a)", "coo", "a"),
    "coo_b": ("COO(b)", "coo", "b"),
}
#: Table I label -> cost column.
TABLE1_COLUMNS: dict[str, str] = {label: col for col, (label, _, _) in ENTRIES.items()}
#: The relative errors of the Table I entries, ``(reproduced - paper) / paper``.
ERRORS: tuple[str, ...] = tuple(f"err_{e}" for e in ENTRIES)
#: The claim margins (> 0: the claim holds).
CLAIMS: tuple[str, ...] = tuple(f"claim_{i}" for i in CLAIM_IDS)
#: The outputs of the sensitivity analysis. The *signed* errors: an affine image
#: of the cost itself, so their indices are the Table I entry's own (Sobol
#: indices are invariant under affine maps; Morris mu* is divided by the paper's
#: value, which makes the four comparable). |err| would fold each output at the
#: paper's value and show that kink as spurious nonlinearity (sigma) and
#: interaction. ``max_abs_err`` is added because it defines the consistent set.
OUTPUTS: tuple[str, ...] = (*ERRORS, "max_abs_err", *CLAIMS)
COLUMNS: tuple[str, ...] = (
    "point",
    *CONFIG_KEYS,
    *ENTRIES,
    "coo_a_std",
    "coo_b_std",
    *ERRORS,
    "max_abs_err",
    *CLAIMS,
    "status",
    "runtime_s",
)
#: Columns of a timings file: wall and CPU seconds of each point in its batch.
TIMING_COLUMNS: tuple[str, ...] = ("point", "runtime_s", "cpu_s")
#: Every non-parameter column (the rest are config keys).
_RESULT_COLUMNS = frozenset(
    {"point", "status", "runtime_s", *TABLE1_COLUMNS.values(), "coo_a_std", "coo_b_std", *OUTPUTS}
)
_OK = "ok"


# ---------------------------------------------------------------- writing


def format_value(value: Any) -> str:
    """Return a CSV cell: floats at :data:`coal.study.precision.DIGITS` digits, ``None`` empty."""
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        v = precision.rounded(float(value))  # also: rounding-level values are 0
        if math.isnan(v):
            return "nan"
        return f"{v:.{precision.DIGITS}g}"
    return str(value)


def write_rows(
    rows: Sequence[Mapping[str, Any]], out: str | Path, timings: str | Path | None = None
) -> None:
    """Write the rows as CSV, atomically; with ``timings``, ``runtime_s`` goes there instead."""
    if timings is not None:
        atomic_write_text(timings, precision.csv_text(rows, TIMING_COLUMNS, format_value))
        rows = [{**r, "runtime_s": None} for r in rows]
    atomic_write_text(out, precision.csv_text(rows, COLUMNS, format_value))


def read_rows(path: str | Path) -> list[dict[str, str]]:
    """Return the rows of a sweep CSV as text, with its header checked against :data:`COLUMNS`."""
    with Path(path).open(newline="") as fh:
        reader = csv.DictReader(fh)
        if tuple(reader.fieldnames or ()) != COLUMNS:
            raise ValueError(f"{str(path)!r} is not a sweep CSV: its columns are not {COLUMNS}")
        return list(reader)


def merge_chunks(
    chunks: Sequence[str | Path],
    out: str | Path,
    n_points: int,
    timings: Sequence[str | Path] = (),
    timings_out: str | Path | None = None,
) -> None:
    """Merge chunk CSVs into one, in point order; every point ``0..n_points-1`` exactly once.

    The merged file's bytes depend only on the rows, not on how they were chunked.

    Raises
    ------
    ValueError
        If a point is missing or repeated.

    """
    rows = [r for c in chunks for r in read_rows(c)]
    rows.sort(key=lambda r: int(r["point"]))
    got = [int(r["point"]) for r in rows]
    if got != list(range(n_points)):
        missing = sorted(set(range(n_points)) - set(got))
        raise ValueError(
            f"chunks hold points {len(got)} rows, expected 0..{n_points - 1} once each"
            + (f"; missing {missing[:5]}" if missing else "; some are repeated")
        )
    if timings_out is not None:
        t_rows = []
        for t in timings:
            with Path(t).open(newline="") as fh:
                t_rows += list(csv.DictReader(fh))
        t_rows.sort(key=lambda r: int(r["point"]))
        atomic_write_text(timings_out, precision.csv_text(t_rows, TIMING_COLUMNS, format_value))
    atomic_write_text(out, precision.csv_text(rows, COLUMNS, format_value))


# ---------------------------------------------------------------- reading, by column


@dataclass(frozen=True)
class Points:
    """The rows of a sweep's ``points.csv``, by column.

    Attributes
    ----------
    columns
        Column names in file order.
    data
        Column -> array with one entry per point, in design order. A column
        whose every entry reads as a number is ``float64`` (an empty cell is
        NaN); any other column holds the text of its cells.

    """

    columns: tuple[str, ...]
    data: Mapping[str, NDArray[Any]]

    def __len__(self) -> int:
        """Return the number of points."""
        return len(self.data[self.columns[0]]) if self.columns else 0

    def __getitem__(self, column: str) -> NDArray[Any]:
        """Return one column; a ``KeyError`` names the column and the ones present."""
        if column not in self.data:
            raise KeyError(f"points have no column {column!r}; columns: {', '.join(self.columns)}")
        return self.data[column]

    @property
    def ok(self) -> NDArray[np.bool_]:
        """Boolean mask of the points whose run succeeded (``status == 'ok'``)."""
        return np.asarray(self["status"] == _OK, dtype=bool)

    @property
    def config_keys(self) -> tuple[str, ...]:
        """The config-key columns, in file order."""
        return tuple(c for c in self.columns if c not in _RESULT_COLUMNS)

    @property
    def design_index(self) -> NDArray[np.int64]:
        """Each row's index in the design (the ``point`` column)."""
        return self.numeric("point").astype(np.int64)

    def numeric(self, column: str) -> NDArray[np.float64]:
        """Return a numeric column as floats; ``ValueError`` if it holds text."""
        col = self[column]
        if col.dtype != np.float64:
            raise ValueError(f"column {column!r} is not numeric: e.g. {col[0]!r}")
        return col

    def is_ordered(self, column: str) -> bool:
        """Whether a column is numeric (ordered levels) rather than categorical text."""
        return bool(self[column].dtype == np.float64)

    @classmethod
    def from_rows(cls, rows: Sequence[Mapping[str, Any]]) -> Points:
        """Build from dicts (one per point), as :func:`read_points` does from text."""
        if not rows:
            raise ValueError("no points")
        columns = tuple(rows[0])
        text = {c: ["" if r.get(c) is None else str(r[c]) for r in rows] for c in columns}
        return cls(columns, {c: _column(c, v) for c, v in text.items()})


def _column(name: str, cells: Sequence[str]) -> NDArray[Any]:
    # An output column is always numeric (an empty cell: no value, a failed
    # run); a config column is numeric only when every cell is a number, so that
    # e.g. input_max = "" (unbounded) stays a level of its own, not NaN.
    if name in _RESULT_COLUMNS and name != "status":
        return np.array([float(c) if c.strip() else np.nan for c in cells], dtype=np.float64)
    try:
        return np.array([float(c) for c in cells], dtype=np.float64)
    except ValueError:
        return np.array(list(cells), dtype=object)


def read_points(path: str | Path) -> Points:
    """Read a sweep's ``points.csv``.

    Raises
    ------
    ValueError
        If the file has no rows, lacks a ``point``, ``status`` or output column,
        or its ``point`` column is not ``0, 1, ..., n-1`` (the design order that
        the sensitivity analysis relies on).

    """
    with Path(path).open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{path}: no points")
    pts = Points.from_rows(rows)
    missing = [
        c for c in ("point", "status", *TABLE1_COLUMNS.values(), *OUTPUTS) if c not in rows[0]
    ]
    if missing:
        raise ValueError(f"{path}: missing columns {', '.join(missing)}")
    if not np.array_equal(pts.numeric("point"), np.arange(len(pts))):
        raise ValueError(f"{path}: column 'point' must be 0, 1, ..., {len(pts) - 1} in order")
    return pts
