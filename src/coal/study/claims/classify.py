"""How each claim stands on the consistent set: identity, implied by Table I, or informative.

A claim is *implied by Table I* under a reading when its margin, computed from the four
Table I numbers alone, is positive at every point of the consistent set's tolerance box
(each entry within ``rel`` of Table I): any reading that reproduces the table then
satisfies it, so its verdict carries no information beyond the fit. The margins of
claims 2, 3 and 7 are minima of linear-fractional functions of the entries, so the box
minimum is the minimum over the box's 16 vertices (:func:`~coal.study.claims.costs.box_extremes`).
Claims 1 and 4 hold by construction of the implementation (DEC's nodes never open
their outflows below the set-point; CIR merges iff COO does): they are checks of the
pipeline. The rest is *informative*.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from coal.study.claims.base import ClaimClass, ClaimSpec
from coal.study.claims.costs import box_extremes
from coal.study.tables import REFERENCES_PATH, load_references

__all__ = ["READINGS", "box_minimum", "classify"]

#: The two readings of Table I's cost (config key ``table_cost``).
READINGS: tuple[str, ...] = ("stage", "stage_plus_chi")
_REF = {k: v.value for k, v in load_references(REFERENCES_PATH).items()}


def box_minimum(
    spec: ClaimSpec, rel: float, reading: str, entries: Mapping[str, float] = _REF
) -> float | None:
    """Return the claim's smallest table-only margin over the box.

    ``None`` if the table does not decide the claim under ``reading``.
    """
    box = spec.box
    if box is None:
        return None
    c, d, a, b = (float(entries[k]) for k in ("CEN", "DEC", "COO(a)", "COO(b)"))
    if box(c, d, a, b, reading) is None:
        return None

    def fn(c: float, d: float, a: float, b: float) -> float:
        m = box(c, d, a, b, reading)
        return float("nan") if m is None else m

    return box_extremes(dict(entries), rel, fn)[0]


def classify(
    spec: ClaimSpec,
    rel: float,
    readings: Iterable[str] = READINGS,
    entries: Mapping[str, float] = _REF,
) -> dict[str, ClaimClass]:
    """Return the claim's class under each ``table_cost`` reading, on a box of size ``rel``."""
    out: dict[str, ClaimClass] = {}
    for reading in readings:
        if spec.cls == "identity":
            out[reading] = "identity"
            continue
        m = box_minimum(spec, rel, reading, entries)
        out[reading] = "implied" if m is not None and m > 0 else "informative"
    return out
