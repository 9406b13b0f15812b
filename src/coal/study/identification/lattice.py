"""The space of readings: every choice the paper leaves open, each bound with its reason.

A *reading* is one value of every key Sec. V does not state. The census walks a
lattice of readings, in two stages:

* **stage 1**: every cell of ``pairing x standing_chi x bargaining_period x
  coalition_lifetime x horizon x steps`` at a reference ``input_weight`` and
  ``input_max``, each evaluated under both ``table_cost`` readings from the same runs;
* **stage 2**: the cells within :attr:`Preset.refine_within` of Table I, again over
  ``input_weight x input_max``.

q and the pump bound are not axes: they are solved per plant so that CEN and DEC equal
Table I (:mod:`~coal.study.identification.anchors`). :data:`BOUNDS` is the space a
careful reader could choose from, with the reason for each bound; a preset
(``config/identification/<name>.yaml``) picks a lattice inside it, and
:func:`load_preset` refuses a preset that leaves it, naming the key and the value.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

__all__ = [
    "ANCHOR_AXES",
    "BOUNDS",
    "CELL_AXES",
    "Bound",
    "Cell",
    "Preset",
    "PresetError",
    "iter_chunks",
    "load_preset",
    "value_order",
]


class PresetError(ValueError):
    """A preset value that is not allowed; the message names key, value and what is allowed."""


@dataclass(frozen=True)
class Bound:
    """The range of one key, and why it ends where it does.

    ``opinion`` marks a bound that is a modelling choice rather than a reading of the
    paper or a property of the run's dynamics: the docs show what lies beyond it.
    """

    values: tuple[Any, ...] | tuple[float, float]
    reason: str
    opinion: bool = False
    continuous: bool = False

    def allows(self, v: Any) -> bool:
        """Whether ``v`` lies in this bound."""
        if self.continuous:
            lo, hi = self.values
            return v is None or (isinstance(v, int | float) and float(lo) <= v <= float(hi))
        return v in self.values


#: Every reading a reader could choose, with the reason for each bound.
BOUNDS: Mapping[str, Bound] = {
    "pairing": Bound(
        ("sequential", "imbalance", "random"),
        "the paper does not say how players are paired for bargaining: every rule the code has",
    ),
    "standing_chi": Bound(
        ("zero", "index"),
        "chi of a standing player in eq. (8): both readings of the text",
    ),
    "table_cost": Bound(
        ("stage", "stage_plus_chi"),
        "whether Table I's accumulated cost includes the chi paid: both readings",
    ),
    "bargaining_period": Bound(
        tuple(range(1, 7)),
        "'in general multiple of the sample time': 1 (every step) to 6; at 6 the 50-step run "
        "has 8 bargaining rounds, fewer than the 15 mergers the grand coalition needs",
    ),
    "coalition_lifetime": Bound(
        tuple(range(1, 16)),
        "1 (a coalition acts only at the step it forms) to 15; at the default T = 50 the grid "
        "fills by step ~41, and from 10 on coalitions already last to the end of the run",
    ),
    "horizon": Bound(
        tuple(range(2, 31)),
        "Np = 2 (the shortest horizon in which a flow changes a level that the cost then "
        "weighs) to 30; Np below the grid's diameter (6 hops) is a reading too (issue 17), "
        "and past ~25 the horizon covers the whole fill and stops mattering",
    ),
    "steps": Bound(
        tuple(range(20, 151)),
        "T = 20 (half the ~41 steps the pump needs to bring the missing water in at the "
        "anchored rate: shorter runs end mid-fill) to 150 (three times the fill: the run is "
        "long past steady state)",
        opinion=True,
    ),
    "input_weight": Bound(
        (0.01, 100.0),
        "R on a log range of four decades around the calibrated 1: R/q from 1e-5 to 0.1",
        continuous=True,
    ),
    "input_max": Bound(
        (0.05, 10.0),
        "bound of every neighbour flow, or none (null): 0.05 (a fifth of the initial gap per "
        "step) up to 10, far above any flow the runs use",
        continuous=True,
    ),
}
#: The stage-1 axes of a cell, in the lattice's order.
CELL_AXES: tuple[str, ...] = (
    "steps",
    "horizon",
    "input_weight",
    "input_max",
    "pairing",
    "standing_chi",
    "bargaining_period",
    "coalition_lifetime",
)
#: Keys that CEN and DEC read: a plant, with its own anchor.
ANCHOR_AXES: tuple[str, ...] = ("steps", "horizon", "input_weight", "input_max")


@dataclass(frozen=True, order=True)
class Cell:
    """One cell of the lattice: a value of every :data:`CELL_AXES` key.

    ``table_cost`` is not a cell key: both readings come from the cell's runs.
    """

    steps: int
    horizon: int
    input_weight: float
    input_max: float | None
    pairing: str
    standing_chi: str
    bargaining_period: int
    coalition_lifetime: int

    @property
    def plant(self) -> tuple[Any, ...]:
        """The anchor group: the keys CEN and DEC read."""
        return (self.steps, self.horizon, self.input_weight, self.input_max)

    def overrides(self) -> dict[str, Any]:
        """Config overrides of the cell (q and the pump bound come from its anchor)."""
        return {k: getattr(self, k) for k in CELL_AXES}

    def key(self) -> str:
        """Return a stable text id."""
        return ";".join(f"{k}={getattr(self, k)}" for k in CELL_AXES)


def value_order(v: Any) -> tuple[int, Any]:
    """Sort key for a parameter's values: numbers in order, then strings, then ``None``."""
    if v is None:
        return (2, 0)
    if isinstance(v, str):
        return (1, v)
    return (0, float(v))


def _plant_sort(v: float | None) -> float:
    return -1.0 if v is None else float(v)


@dataclass(frozen=True)
class Preset:
    """One lattice and its staging (``config/identification/<name>.yaml``).

    Attributes
    ----------
    name, description
        As in the file.
    axes
        Stage-1 values of every :data:`CELL_AXES` key (``input_weight`` and ``input_max``
        at their reference value).
    refine
        Stage-2 values of ``input_weight`` and ``input_max``.
    seeds
        Random-pairing seed counts, e.g. ``(3, 10, 30)``.
    extend_within
        Relative errors below which a random cell goes on to the next seed count.
    reject_above
        Early rejection: a cell whose first COO entry misses by more than this under both
        readings skips the other entry.
    refine_within
        Stage-1 cells within this enter stage 2.
    consistent
        The consistent set's tolerance (1 %).
    chunk_size
        Plants per chunk of stage 1 (a chunk holds whole plants, so an anchor is solved once).
    stage2_parts
        Jobs that share stage 2's plants (round robin).

    """

    name: str
    description: str
    axes: dict[str, tuple[Any, ...]]
    refine: dict[str, tuple[Any, ...]]
    seeds: tuple[int, ...] = (3, 10, 30)
    extend_within: tuple[float, ...] = (0.03, 0.015)
    reject_above: float = 0.05
    refine_within: float = 0.02
    consistent: float = 0.01
    chunk_size: int = 4
    stage2_parts: int = 1
    path: str = field(default="", compare=False)

    def stage1(self) -> list[Cell]:
        """Every stage-1 cell, in lattice order (plants first, so a chunk shares banks)."""
        values = [self.axes[k] for k in CELL_AXES]
        cells = [Cell(*combo) for combo in itertools.product(*values)]
        return sorted(cells, key=_cell_sort)

    def stage2(self, near: Sequence[Cell]) -> list[Cell]:
        """Return the new cells that refine ``near`` over ``input_weight x input_max``."""
        seen = set(near)
        out = set()
        for c in near:
            for r, m in itertools.product(self.refine["input_weight"], self.refine["input_max"]):
                d = dict(c.overrides(), input_weight=r, input_max=m)
                cell = Cell(**d)
                if cell not in seen:
                    out.add(cell)
        return sorted(out, key=_cell_sort)

    def plants(self, cells: Sequence[Cell]) -> list[tuple[Any, ...]]:
        """Return the distinct anchor groups of ``cells``, in order."""
        return sorted({c.plant for c in cells}, key=lambda p: (p[0], p[1], p[2], _plant_sort(p[3])))


def _cell_sort(c: Cell) -> tuple[Any, ...]:
    return (
        c.steps,
        c.horizon,
        c.input_weight,
        _plant_sort(c.input_max),
        c.pairing,
        c.standing_chi,
        c.bargaining_period,
        c.coalition_lifetime,
    )


def iter_chunks(n: int, size: int) -> Iterator[tuple[int, int]]:
    """Consecutive ``(start, stop)`` ranges of ``size`` covering ``range(n)``."""
    for start in range(0, n, size):
        yield start, min(start + size, n)


_TOP = {
    "preset": str,
    "description": str,
    "axes": dict,
    "refine": dict,
    "seeds": list,
    "extend_within": list,
    "reject_above": float,
    "refine_within": float,
    "consistent": float,
    "chunk_size": int,
    "stage2_parts": int,
}


def load_preset(path: str | Path) -> Preset:
    """Read and check a preset; one-line errors name the key, the value and what is allowed."""
    p = Path(path)
    with p.open() as fh:
        d = yaml.safe_load(fh)
    if not isinstance(d, dict):
        raise PresetError(f"{p}: a preset is a mapping, got {type(d).__name__}")
    extra = sorted(set(d) - set(_TOP))
    if extra:
        raise PresetError(f"{p}: key {extra[0]!r} is not allowed: must be one of {sorted(_TOP)}")
    for k in ("preset", "description", "axes", "refine"):
        if k not in d:
            raise PresetError(f"{p}: key {k!r} is required")
    axes: dict[str, tuple[Any, ...]] = {}
    for k in CELL_AXES:
        vals = d["axes"].get(k)
        if not isinstance(vals, list) or not vals:
            raise PresetError(f"{p}: axes.{k} = {vals!r} is not allowed: must be a non-empty list")
        for v in vals:
            if not BOUNDS[k].allows(v):
                raise PresetError(
                    f"{p}: axes.{k} value {v!r} is not allowed: must lie in {BOUNDS[k].values} "
                    f"({BOUNDS[k].reason})"
                )
        if len(set(vals)) != len(vals):
            raise PresetError(f"{p}: axes.{k} = {vals!r} is not allowed: values must be distinct")
        axes[k] = tuple(vals)
    extra_axes = sorted(set(d["axes"]) - set(CELL_AXES))
    if extra_axes:
        raise PresetError(f"{p}: axes.{extra_axes[0]} is not allowed: axes are {list(CELL_AXES)}")
    refine: dict[str, tuple[Any, ...]] = {}
    for k in ("input_weight", "input_max"):
        vals = d["refine"].get(k, list(axes[k]))
        for v in vals:
            if not BOUNDS[k].allows(v):
                raise PresetError(
                    f"{p}: refine.{k} value {v!r} is not allowed: must lie in {BOUNDS[k].values}"
                )
        refine[k] = tuple(vals)
    seeds = tuple(int(s) for s in d.get("seeds", (3, 10, 30)))
    if not seeds or any(s < 1 for s in seeds) or list(seeds) != sorted(set(seeds)):
        raise PresetError(
            f"{p}: seeds = {list(seeds)} is not allowed: must be increasing counts >= 1"
        )
    within = tuple(float(x) for x in d.get("extend_within", (0.03, 0.015)))
    if len(within) != len(seeds) - 1:
        raise PresetError(
            f"{p}: extend_within = {list(within)} is not allowed: needs one tolerance per seed "
            f"step ({len(seeds) - 1})"
        )
    chunk = d.get("chunk_size", 4)
    parts = d.get("stage2_parts", 1)
    for k, v in (("chunk_size", chunk), ("stage2_parts", parts)):
        if not isinstance(v, int) or isinstance(v, bool) or v < 1:
            raise PresetError(f"{p}: {k} = {v!r} is not allowed: must be an integer >= 1")
    for k in ("reject_above", "refine_within", "consistent"):
        v = d.get(k)
        if v is not None and not (isinstance(v, int | float) and 0 < v < 1):
            raise PresetError(f"{p}: {k} = {v!r} is not allowed: must be a fraction in (0, 1)")
    return Preset(
        name=str(d["preset"]),
        description=str(d["description"]),
        axes=axes,
        refine=refine,
        seeds=seeds,
        extend_within=within,
        reject_above=float(d.get("reject_above", 0.05)),
        refine_within=float(d.get("refine_within", 0.02)),
        consistent=float(d.get("consistent", 0.01)),
        chunk_size=chunk,
        stage2_parts=parts,
        path=str(p),
    )
