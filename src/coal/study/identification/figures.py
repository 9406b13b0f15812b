"""The census's figures: the specification curve and the island maps.

* ``identification_curve.png``: a specification curve (Simonsohn, Simmons & Nelson 2020,
  *Nature Human Behaviour* 4, 1208): every consistent reading, sorted by its informative
  claims' margins, with the reading's choices as a dot matrix below.
* ``identification_islands.png``: per (pairing, chi reading, bargaining period), the
  Np x lifetime map of the best misfit over T, input_weight, input_max and table_cost,
  consistent cells marked.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("agg")
import matplotlib.pyplot as plt
import numpy as np

from coal.study.identification.lattice import value_order

__all__ = ["CHOICE_AXES", "islands", "specification_curve"]

CHOICE_AXES: tuple[str, ...] = (
    "pairing",
    "standing_chi",
    "table_cost",
    "bargaining_period",
    "coalition_lifetime",
    "horizon",
    "steps",
    "input_weight",
    "input_max",
)
_META = {"Software": None, "Creation Time": None}  # no timestamps: byte-stable PNGs


def _save(fig: Any, path: str | Path) -> None:
    p = Path(path)
    tmp = p.with_name(f".{p.name}.tmp")
    fig.savefig(tmp, dpi=110, metadata=_META, format="png")
    plt.close(fig)
    tmp.replace(p)


def specification_curve(
    rows: Sequence[Mapping[str, Any]], claims: Sequence[int], path: str | Path, title: str
) -> None:
    """Draw the specification curve of ``rows`` (the consistent readings)."""
    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(10, 7), height_ratios=[1, 2], sharex=True, constrained_layout=True
    )
    if not rows:
        top.text(0.5, 0.5, "the consistent set is empty", ha="center", transform=top.transAxes)
        bottom.set_axis_off()
        top.set_title(title)
        _save(fig, path)
        return
    order = sorted(range(len(rows)), key=lambda i: tuple(rows[i][f"claim_{c}"] for c in claims))
    x = np.arange(len(rows))
    for c in claims:
        m = np.asarray([rows[i][f"claim_{c}"] for i in order], dtype=float)
        top.plot(x, m, "o-", ms=3, lw=0.8, label=f"claim {c}")
    top.axhline(0.0, color="k", lw=0.6)
    top.set_ylabel("margin (> 0: holds)")
    top.legend(fontsize=8, ncol=len(claims))
    top.set_title(title)
    labels, y = [], 0
    for axis in CHOICE_AXES:
        values = sorted({rows[i][axis] for i in order}, key=value_order)
        for v in values:
            hit = [j for j, i in enumerate(order) if rows[i][axis] == v]
            bottom.plot(hit, [y] * len(hit), "s", ms=3, color="k")
            labels.append(f"{axis} = {v}")
            y += 1
    bottom.set_yticks(range(len(labels)), labels, fontsize=6)
    bottom.invert_yaxis()
    bottom.set_xlabel("consistent reading (sorted by margin)")
    _save(fig, path)


def islands(rows: Sequence[Mapping[str, Any]], tol: float, path: str | Path, title: str) -> None:
    """Draw the Np x lifetime maps of the best misfit, one panel per (pairing, chi, period)."""
    ok = [
        r
        for r in rows
        if isinstance(r.get("max_abs_err"), float) and not math.isnan(r["max_abs_err"])
    ]
    panels = sorted({(r["pairing"], r["standing_chi"], r["bargaining_period"]) for r in rows})
    nps = sorted({r["horizon"] for r in rows})
    lts = sorted({r["coalition_lifetime"] for r in rows})
    n = max(len(panels), 1)
    cols = min(n, 4)
    nrows = math.ceil(n / cols)
    fig, axes = plt.subplots(
        nrows, cols, figsize=(3.2 * cols, 2.8 * nrows), squeeze=False, constrained_layout=True
    )
    im = None
    for ax, panel in zip(axes.ravel(), panels, strict=False):
        grid = np.full((len(lts), len(nps)), np.nan)
        for r in ok:
            if (r["pairing"], r["standing_chi"], r["bargaining_period"]) != panel:
                continue
            i, j = lts.index(r["coalition_lifetime"]), nps.index(r["horizon"])
            e = 100.0 * r["max_abs_err"]
            grid[i, j] = e if math.isnan(grid[i, j]) else min(grid[i, j], e)
        im = ax.imshow(grid, origin="lower", cmap="viridis_r", vmin=0, vmax=10, aspect="auto")
        for i, j in zip(*np.nonzero(grid <= 100.0 * tol), strict=True):
            ax.plot(j, i, "r*", ms=8)
        ax.set_xticks(range(len(nps)), [str(v) for v in nps], fontsize=6)
        ax.set_yticks(range(len(lts)), [str(v) for v in lts], fontsize=6)
        ax.set_title(f"{panel[0]}, chi {panel[1]}, period {panel[2]}", fontsize=8)
        ax.set_xlabel("Np", fontsize=7)
        ax.set_ylabel("lifetime", fontsize=7)
    for ax in axes.ravel()[len(panels) :]:
        ax.set_axis_off()
    if im is not None:
        fig.colorbar(im, ax=axes, shrink=0.6, label="best max |error| (%)")
    fig.suptitle(
        title + f": best max |error| over T, R, input_max and table_cost (red star: within "
        f"{100 * tol:g} %)",
        fontsize=9,
    )
    _save(fig, path)
