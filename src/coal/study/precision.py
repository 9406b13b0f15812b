"""The precision at which committed text artifacts carry their floats.

Floating-point results differ between machines in their last digits: OpenBLAS
picks its kernels by CPU (emulated here with ``OPENBLAS_CORETYPE``), and the
closed-loop states of the same run then differ by up to about 4e-12 relative.
A committed artifact printed with every digit (``repr``) would change on every
machine, and a real change would be lost among them.

Every float in a committed text artifact (Table I as JSON and CSV, the check,
the claims, a run's configuration record) is therefore written at
:data:`DIGITS` significant digits. Measured by running the whole workflow under
``OPENBLAS_CORETYPE`` = Haswell, SkylakeX, Sandybridge and Prescott against the
native kernels: the simulations differ by up to 3.6e-12 (absolute, levels of
order 0.5); the accumulated costs by up to 9e-14 relative; Table I's relative
differences to the paper by up to 7e-11 relative; the claims' margins by up to
1.5e-11 and their evidence by up to 5.2e-10 relative (averages of small errors).
Rounded to 9 significant digits, up to 3 numbers still changed; at 8, none.
6 digits round at 5e-7 to 5e-6 relative, three decades and more above the largest
measured difference, so the committed bytes stay the same on another machine,
while every tolerance of the study (0.5 % for Table I, 1e-6 of the gap for a tie
in the claims) stays far above the rounding. (Rank statistics in the claims' evidence
rank errors at the resolution of 1e-6 of the gap for the same reason.) The per-run intermediates
(``results/sim``, ``results/seeds``) keep every digit and are not committed.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

__all__ = ["DIGITS", "ZERO", "csv_text", "rounded", "stable_json"]

#: Significant digits of a float in a committed text artifact (see the module docstring).
DIGITS = 6

#: Magnitudes below this are rounding, not results, and are written as 0.0 (see the
#: module docstring): every float of these artifacts is a cost (>= 1), a fraction, a
#: margin or a tolerance (>= 1e-9), or a quantity that is exactly zero in exact
#: arithmetic and comes out at ~1e-16 (the CIR allocation violation, CEN's final error).
ZERO = 1e-12


def rounded(value: Any, digits: int = DIGITS) -> Any:
    """Return ``value`` with every float rounded to ``digits`` significant digits.

    Mappings, lists and tuples are rounded element by element (tuples become
    lists, as in JSON); a float of magnitude below :data:`ZERO` becomes ``0.0``
    (also ``-0.0``: zero has one spelling); integers, booleans, text and
    non-finite floats are kept.
    """
    if isinstance(value, bool) or isinstance(value, int):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            return value
        if abs(value) < ZERO:
            return 0.0
        return float(f"{value:.{digits}g}")
    if isinstance(value, Mapping):
        return {k: rounded(v, digits) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [rounded(v, digits) for v in value]
    return value


def stable_json(value: Any, digits: int = DIGITS) -> str:
    """JSON text of ``value`` with floats at ``digits`` significant digits, ending in a newline."""
    return json.dumps(rounded(value, digits), indent=1) + "\n"


def csv_text(
    rows: Iterable[Mapping[str, Any]], columns: Sequence[str], cell: Callable[[Any], str]
) -> str:
    """CSV text of ``rows``: a header of ``columns``, each value written by ``cell``."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([cell(r.get(c)) for c in columns])
    return buf.getvalue()
