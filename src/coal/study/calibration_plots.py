"""The calibration's figures: each stage of :mod:`coal.study.calibration`'s search, drawn.

The notebook ``calibration.ipynb`` shows them; every function returns its figure
(the caller shows or saves it) and none chooses a matplotlib backend.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from coal.study.calibration import LABELS, Kind, PointEvaluation

__all__ = ["plot_coo_stage", "plot_plant_stage", "plot_seed_spread", "plot_sensitivity"]


def plot_plant_stage(
    stage1: Sequence[PointEvaluation], axes: Mapping[str, Sequence[Any]], kind: Kind
) -> Figure:
    """Stage 1's misfit over the q x ``source_max`` grid (``calibration.plant_axes``)."""
    q_axis, s_axis = axes["state_weight"], axes["source_max"]
    score = {(p.overrides["state_weight"], p.overrides["source_max"]): p for p in stage1}
    E1 = np.array([[score[(q, s)].score(kind) for s in s_axis] for q in q_axis])
    fig, ax = plt.subplots(figsize=(5, 3.6))
    im = ax.imshow(100 * E1, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(s_axis)), [f"{s:.4f}" for s in s_axis], rotation=45)
    ax.set_yticks(range(len(q_axis)), [f"{q:.1f}" for q in q_axis])
    ax.set_xlabel("source_max (Ts = 1)")
    ax.set_ylabel("q = state_weight")
    ax.set_title(f"stage 1: {kind} |error| of CEN, DEC (%)")
    fig.colorbar(im)
    fig.tight_layout()
    return fig


def plot_coo_stage(
    stage2: Sequence[PointEvaluation], axes: Mapping[str, Sequence[Any]], kind: Kind
) -> Figure:
    """Stage 2's misfit over horizon x lifetime, a panel per ``standing_chi`` (x: a claim fails)."""
    h_axis, l_axis, chi_axis = axes["horizon"], axes["coalition_lifetime"], axes["standing_chi"]
    fig, panels = plt.subplots(1, len(chi_axis), figsize=(5 * len(chi_axis), 3.8), squeeze=False)
    for ax, chi in zip(panels[0], chi_axis, strict=True):
        sub = {
            (p.overrides["horizon"], p.overrides["coalition_lifetime"]): p
            for p in stage2
            if p.overrides["standing_chi"] == chi
        }
        E = np.array([[100 * sub[(h, L)].score(kind) for L in l_axis] for h in h_axis])
        im = ax.imshow(np.minimum(E, 10), origin="lower", aspect="auto", cmap="viridis")
        for i, h in enumerate(h_axis):
            for j, L in enumerate(l_axis):
                mark = "" if sub[(h, L)].feasible else "×"
                ax.text(j, i, f"{E[i, j]:.1f}{mark}", ha="center", va="center", c="w", fontsize=8)
        ax.set_xticks(range(len(l_axis)), l_axis)
        ax.set_yticks(range(len(h_axis)), h_axis)
        ax.set_xlabel("coalition_lifetime")
        ax.set_ylabel("horizon Np")
        ax.set_title(f"standing_chi = {chi}: {kind} |error| (%)")
        fig.colorbar(im, ax=ax)
    fig.suptitle("stage 2 (× = a claim of Sec. V fails)")
    fig.tight_layout()
    return fig


def plot_seed_spread(
    random: PointEvaluation, sequential: PointEvaluation, reference: Mapping[str, float]
) -> Figure:
    """Each pairing seed's COO errors under random pairing, their mean, and sequential's."""
    fig, ax = plt.subplots(figsize=(5, 3))
    for k, e in enumerate(("COO(a)", "COO(b)")):
        v = np.asarray(random.per_seed[e]) / reference[e] - 1
        ax.plot(100 * v, np.full(len(v), k), "o", alpha=0.6, label=f"{e}, random, per seed")
        ax.plot(100 * random.errors[e], k, "k|", ms=20)
        ax.plot(100 * sequential.errors[e], k, "r*", ms=12, label=None if k else "sequential")
    ax.axvspan(-1, 1, color="g", alpha=0.1)
    ax.set_yticks([0, 1], ["COO(a)", "COO(b)"])
    ax.set_xlabel("error vs Table I (%)")
    ax.set_title("seed spread of random pairing (| = mean)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_sensitivity(
    sens: Mapping[str, Sequence[PointEvaluation]], best: PointEvaluation
) -> Figure:
    """Each entry's error as one variable moves alone around ``best`` (one panel per variable)."""
    fig, panels = plt.subplots(1, len(sens), figsize=(3.2 * len(sens), 3), squeeze=False)
    for ax, (key, evs) in zip(panels[0], sens.items(), strict=True):
        allp = sorted([*evs, best], key=lambda e: e.overrides[key])
        xs = [e.overrides[key] for e in allp]
        for entry in LABELS:
            ax.plot(xs, [100 * e.errors[entry] for e in allp], "o-", label=entry)
        ax.axvline(best.overrides[key], color="k", lw=0.5)
        ax.axhspan(-1, 1, color="g", alpha=0.1)
        ax.set_xlabel(key)
        ax.set_ylabel("error (%)")
    panels[0][0].legend(fontsize=7)
    fig.tight_layout()
    return fig
