"""The claims on Table I's numbers: 2 (COO between CEN and DEC, close to CEN), 3, 7.

Costs enter as fractions of the DEC-CEN gap, ``f = (J - CEN) / (DEC - CEN)``, so the
margins are scale-free. Which cost each claim reads:

* claim 2 and claim 7 are statements about the table as printed: they read the
  ``table`` cost (eq. (16) summed, plus chi under ``table_cost: stage_plus_chi``);
* claim 3 (the link-count index "costs less performance") is about performance:
  it reads the ``stage`` cost, eq. (16) alone, whatever the table reports. Under
  ``stage_plus_chi`` the chi bookkeeping could otherwise order (a) and (b) while
  their performance is equal to the last digit.
"""

from __future__ import annotations

import itertools
from typing import Any

from coal.study.claims.base import CEN, COO, DEC, ClaimSpec, SeedView
from coal.study.tables import REFERENCES_PATH, load_references

__all__ = [
    "CLAIM_2",
    "CLAIM_3",
    "CLAIM_7",
    "CLOSE_TO_CEN",
    "LOOSEST_TOLERANCE",
    "TABLE_RESOLUTION",
    "box_extremes",
    "gap_fraction",
]

_REF = {k: v.value for k, v in load_references(REFERENCES_PATH).items()}
#: Two Table I costs closer than this fraction of the DEC-CEN gap are tied: one printed
#: unit of Table I (0.01e4) over its gap (4.68e4 - 1.40e4 = 3.28e4): 0.0030.
TABLE_RESOLUTION = 0.01e4 / (_REF["DEC"] - _REF["CEN"])
#: The loosest relative tolerance the project accepts for a Table I entry
#: (coal.study.tables.MAX_TOLERANCE).
LOOSEST_TOLERANCE = 0.02


def gap_fraction(j: float, cen: float, dec: float) -> float:
    """``(J - CEN) / (DEC - CEN)``; NaN if DEC does not cost more than CEN."""
    return (j - cen) / (dec - cen) if dec > cen else float("nan")


def box_extremes(entries: dict[str, float], rel: float, fn: Any) -> tuple[float, float]:
    """Min and max of ``fn(cen, dec, coo_a, coo_b)`` over the vertices of a relative box.

    Every margin here is a minimum of linear-fractional functions of the four entries,
    which are monotone along each edge of the box, so the extremes over the box are at
    its 16 vertices.
    """
    keys = ("CEN", "DEC", "COO(a)", "COO(b)")
    vals = [
        fn(*(entries[k] * (1.0 + s * rel) for k, s in zip(keys, signs, strict=True)))
        for signs in itertools.product((-1.0, 1.0), repeat=4)
    ]
    return float(min(vals)), float(max(vals))


#: "Performing comparably to the CEN controller", derived from the paper's own numbers:
#: the largest gap fraction COO(a) can have with Table I's four entries read to the
#: loosest tolerance the project accepts (2 %): 0.053. Table I itself gives 0.034 (a)
#: and 0.018 (b); the earlier F = 0.1 accepted COO up to 24 % over CEN.
CLOSE_TO_CEN = box_extremes(_REF, LOOSEST_TOLERANCE, lambda c, d, a, b: gap_fraction(a, c, d))[1]


def _between(cen: float, dec: float, a: float, b: float) -> float:
    F, delta = CLOSE_TO_CEN, TABLE_RESOLUTION
    if not dec > cen:
        return -1.0
    return min(
        min((F - f) / F, (f + delta) / delta) for f in (gap_fraction(x, cen, dec) for x in (a, b))
    )


def _b_below_a(cen: float, dec: float, a: float, b: float) -> float:
    if not dec > cen:
        return -1.0
    return ((a - b) / (dec - cen) - TABLE_RESOLUTION) / TABLE_RESOLUTION


def _ordering(cen: float, dec: float, a: float, b: float) -> float:
    if not dec > cen:
        return -1.0
    fa, fb = gap_fraction(a, cen, dec), gap_fraction(b, cen, dec)
    d = TABLE_RESOLUTION
    return min(fb - d, fa - fb - d, 1.0 - fa - d) / d


def _table(v: SeedView) -> tuple[float, float, float, float]:
    return v.table[CEN], v.table[DEC], v.table[COO["a"]], v.table[COO["b"]]


def _margin_2(v: SeedView) -> tuple[float, dict[str, Any]]:
    cen, dec, a, b = _table(v)
    return _between(cen, dec, a, b), {
        "CEN": cen,
        "DEC": dec,
        "COO(a)": a,
        "COO(b)": b,
        "COO(a) gap fraction": gap_fraction(a, cen, dec),
        "COO(b) gap fraction": gap_fraction(b, cen, dec),
    }


def _margin_3(v: SeedView) -> tuple[float, dict[str, Any]]:
    cen, dec = v.stage[CEN], v.stage[DEC]
    a, b = v.stage[COO["a"]], v.stage[COO["b"]]
    return _b_below_a(cen, dec, a, b), {
        "COO(a) stage cost": a,
        "COO(b) stage cost": b,
        "gap fraction d": (a - b) / (dec - cen) if dec > cen else float("nan"),
    }


def _margin_7(v: SeedView) -> tuple[float, dict[str, Any]]:
    cen, dec, a, b = _table(v)
    return _ordering(cen, dec, a, b), {
        "CEN": cen,
        "COO(b)": b,
        "COO(a)": a,
        "DEC": dec,
    }


_NEEDS = (CEN, DEC, COO["a"], COO["b"])

CLAIM_2 = ClaimSpec(
    id=2,
    statement="COO lies between CEN and DEC and is close to CEN.",
    quote="Notice that the overall results achieved through autonomous coalition formation are "
    "in between those relative to CEN and DEC. Indeed, they show a sensible improvement "
    "w.r.t. the DEC controller, by actually performing comparably to the CEN controller.",
    needs=_NEEDS,
    reads="costs",
    tolerance={"close_to_cen": CLOSE_TO_CEN, "table_resolution": TABLE_RESOLUTION},
    criterion=(
        "f = (COO - CEN) / (DEC - CEN) of the table cost, per seed; margin = mean over seeds of "
        f"min over (a), (b) of min((F - f) / F, (f + delta) / delta), F = {CLOSE_TO_CEN:.4g} "
        "(the largest f of COO(a) with Table I read to 2 %), "
        f"delta = {TABLE_RESOLUTION:.4g} (one printed unit of Table I over its gap)"
    ),
    margin=_margin_2,
    cls="implied",
    box=lambda c, d, a, b, reading: _between(c, d, a, b),
)

CLAIM_3 = ClaimSpec(
    id=3,
    statement="COO(b) < COO(a) in stage cost: the link-count index costs less performance.",
    quote="Table I: COO (a) 1.51, COO (b) 1.46 (x 10^4).",
    needs=_NEEDS,
    reads="costs",
    tolerance={"table_resolution": TABLE_RESOLUTION},
    criterion=(
        "d = (stage COO(a) - stage COO(b)) / (DEC - CEN), eq. (16) summed without chi; "
        f"margin = mean over seeds of (d - delta) / delta, delta = {TABLE_RESOLUTION:.4g}"
    ),
    margin=_margin_3,
    cls="implied",
    # the table forces it only where the table reports the stage cost
    box=lambda c, d, a, b, reading: _b_below_a(c, d, a, b) if reading == "stage" else None,
)

CLAIM_7 = ClaimSpec(
    id=7,
    statement="Table I's ordering CEN < COO(b) < COO(a) < DEC holds (table cost as read).",
    quote="Table I: CEN 1.40, DEC 4.68, COO (a) 1.51, COO (b) 1.46 (x 10^4).",
    needs=_NEEDS,
    reads="costs",
    tolerance={"table_resolution": TABLE_RESOLUTION},
    criterion=(
        "f = (J - CEN) / (DEC - CEN) of the table cost (table_cost), per seed; margin = mean "
        "over seeds of min(f_b - delta, f_a - f_b - delta, 1 - f_a - delta) / delta, "
        f"delta = {TABLE_RESOLUTION:.4g}"
    ),
    margin=_margin_7,
    cls="implied",
    box=lambda c, d, a, b, reading: _ordering(c, d, a, b),
)
