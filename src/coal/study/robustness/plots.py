"""The robustness study's figures, drawn from its summary (:mod:`.summary`).

* :func:`plot_consistent_set`: where the space comes close to Table I, and
  each parameter's points with Table I's verdict on it (the summary table's);
* :func:`plot_claims`: each claim's share of points, with Wilson intervals, by set;
* :func:`plot_sensitivity`: the sensitivity indices, outputs × parameters.

:func:`save_png` writes a figure byte-reproducibly.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from coal.results import atomic_write_bytes
from coal.study.robustness.points import CLAIMS, Points
from coal.study.robustness.sets import RELATIVE_TOL, SEED
from coal.study.robustness.summary import SET_NAMES, SETS, pinning_basis
from coal.study.robustness.verdicts import fmt_level, level_name
from coal.study.stats import level_codes

__all__ = ["heatmap_x", "plot_claims", "plot_consistent_set", "plot_sensitivity", "save_png"]


def save_png(fig: Figure, path: str | Path, dpi: int = 150) -> None:
    """Save ``fig`` as a byte-reproducible PNG (no software stamp), atomically; close it."""
    try:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
        atomic_write_bytes(path, buf.getvalue())
    finally:
        plt.close(fig)


def plot_consistent_set(
    points: Points,
    masks: Mapping[str, NDArray[np.bool_]],
    summary: Mapping[str, Any],
    x: str | None = None,
    y: str = "coalition_lifetime",
    by: str = "pairing",
) -> Figure:
    """Where the space comes close to Table I, and where the consistent set lies.

    Top: heat maps of ``x`` × ``y``, one per level of ``by``; a cell's colour is
    the smallest ``max_abs_err`` (the largest relative miss of the four Table I
    entries) among the design's points there, on a log scale, so the figure is
    informative even when few points reproduce Table I; its text is the number
    within 1 % / at the printed precision, and in total. ``x`` defaults to
    ``horizon`` if the design varies it, else to its first other varying
    numeric parameter (:func:`heatmap_x`).
    Bottom: every varying parameter's points on the parameter's rank scale
    (levels in order, equally spaced: the scale on which the KS distance is
    measured), coloured by the same miss; the 1 % set is ringed in black, the
    printed-precision set in red, the near set (when the table's pinning is on
    it) in orange; above each parameter, the distance and verdict of the
    summary's pinning table (:func:`~coal.study.robustness.summary.pinning_basis`):
    the figure and the table draw the same numbers. Each verdict's text carries
    the gid ``verdict:<parameter>``.
    """
    from matplotlib.colors import LogNorm

    x = heatmap_x(points, summary, exclude=(y, by)) if x is None else x
    basis = pinning_basis(summary)
    xs, ys = points[x].astype(float), points[y].astype(float)
    groups = sorted(set(points[by].tolist()), key=str)
    xl, yl = np.unique(xs), np.unique(ys)
    one, printed = masks["within_1pct"], masks["printed"]
    miss = np.where(points.ok, points.numeric("max_abs_err"), np.nan)
    finite = miss[np.isfinite(miss) & (miss > 0)]
    low = min(float(finite.min()) if finite.size else 1e-3, RELATIVE_TOL / 10)
    high = max(float(finite.max()) if finite.size else 1.0, RELATIVE_TOL * 10)
    norm = LogNorm(vmin=low, vmax=high)
    cmap = "viridis_r"
    fig = plt.figure(figsize=(max(4.2 * len(groups) + 1.2, 9.0), 7.6))
    grid = fig.add_gridspec(2, len(groups), height_ratios=[1.0, 0.9], hspace=0.55)
    top = [fig.add_subplot(grid[0, k]) for k in range(len(groups))]
    for ax, g in zip(top, groups, strict=True):
        in_g = points[by] == g
        best = np.full((yl.size, xl.size), np.nan)
        for i, yv in enumerate(yl):
            for j, xv in enumerate(xl):
                cell = in_g & (xs == xv) & (ys == yv)
                n = int(cell.sum())
                if not n:
                    continue
                n1, n2 = int((cell & one).sum()), int((cell & printed).sum())
                m = miss[cell]
                if np.isfinite(m).any():
                    best[i, j] = max(float(np.nanmin(m)), low)
                ax.text(j, i, f"{n1}/{n2}\n{n}", ha="center", va="center", fontsize=6, color="w")
        ax.imshow(best, origin="lower", cmap=cmap, norm=norm, aspect="auto")
        ax.set_xticks(range(xl.size), [fmt_level(v) for v in xl], fontsize=7)
        ax.set_yticks(range(yl.size), [fmt_level(v) for v in yl], fontsize=7)
        ax.set_xlabel(x, fontsize=8)
        ax.set_ylabel(y, fontsize=8)
        ax.set_title(f"{by} = {level_name(g)}  (n = {int(in_g.sum())})", fontsize=8)
    ax = fig.add_subplot(grid[1, :])
    pins = summary["pinning"][basis]
    near = masks[basis] if basis != "within_1pct" else None
    rng = np.random.default_rng(SEED)  # deterministic jitter
    image = None
    for k, pin in enumerate(pins):
        codes, levels = level_codes(points[pin["parameter"]])
        pos = codes / max(len(levels) - 1, 1)
        px = k + rng.uniform(-0.2, 0.2, size=pos.size)
        nan = ~np.isfinite(miss)
        ax.scatter(px[nan], pos[nan], s=6, marker="x", color="0.6", lw=0.6)
        image = ax.scatter(
            px[~nan], pos[~nan], c=np.maximum(miss[~nan], low), s=7, cmap=cmap, norm=norm, lw=0
        )
        ax.scatter(px[one], pos[one], s=22, facecolor="none", edgecolor="black", lw=0.7)
        ax.scatter(px[printed], pos[printed], s=40, facecolor="none", edgecolor="tab:red", lw=0.8)
        if near is not None:
            ax.scatter(px[near], pos[near], s=30, facecolor="none", edgecolor="tab:orange", lw=0.7)
        stat = "" if pin["statistic"] is None else f"{pin['statistic']:.2f}\n"
        ax.text(
            k,
            1.08,
            f"{stat}{pin['verdict']}",
            ha="center",
            va="bottom",
            fontsize=6,
            gid=f"verdict:{pin['parameter']}",
        )
    ax.set_xticks(
        range(len(pins)), [p["parameter"] for p in pins], rotation=30, ha="right", fontsize=7
    )
    ax.set_yticks([0, 1], ["lowest level", "highest"], fontsize=7)
    ax.set_ylim(-0.08, 1.3)
    ax.set_xlim(-0.6, len(pins) - 0.4)
    drawn = any(p["statistic"] is not None for p in pins)
    ringed = "within 1 % (black), at printed precision (red)"
    if near is not None:
        ringed += ", within 5 % (orange)"
    on = {"within_1pct": "the 1 % set", "within_5pct": "the near set (within 5 %)"}[basis]
    ax.set_title(
        "Each parameter's points, coloured by their miss (failed runs: x)\n"
        f"ringed: {ringed}\n"
        f"above: {'KS/TV distance and ' if drawn else ''}Table I's verdict on {on}, "
        f"{summary['consistent_set'][basis]['n']} points, as in the summary's table",
        fontsize=7,
    )
    if image is not None:
        bar = fig.colorbar(image, ax=[*top, ax], shrink=0.6, pad=0.02)
        bar.set_label("largest relative miss of a Table I entry (max |err|)", fontsize=7)
        bar.ax.axhline(RELATIVE_TOL, color="black", lw=1)
    fig.suptitle(
        f"Consistent set: {int(one.sum())} of {len(points)} points within 1 % of Table I, "
        f"{int(printed.sum())} at printed precision (cell text: 1 %/printed, total; "
        "colour: the cell's smallest miss)",
        fontsize=9,
    )
    return fig


def heatmap_x(points: Points, summary: Mapping[str, Any], exclude: tuple[str, ...] = ()) -> str:
    """Return the heat maps' x axis: ``horizon`` if the design varies it, else its first other one.

    Among the design's varying parameters (``summary["parameters"]``, in file
    order) that are numeric and not in ``exclude``; ``horizon`` when none is.
    """
    varying = [p for p in summary["parameters"] if p not in exclude and points.is_ordered(p)]
    if "horizon" in varying or not varying:
        return "horizon"
    return str(varying[0])


def plot_claims(summary: Mapping[str, Any]) -> Figure:
    """Per-claim fraction of points where it holds, with Wilson intervals, by set."""
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    sets = SETS
    width = 0.2
    for k, name in enumerate(sets):
        xs, fr, lo, hi = [], [], [], []
        for i, c in enumerate(CLAIMS):
            f = summary["claims"][c][name]
            if not f["n_evaluated"]:
                continue
            xs.append(i + (k - 1.5) * width)
            fr.append(f["fraction"])
            lo.append(f["fraction"] - f["low"])
            hi.append(f["high"] - f["fraction"])
        n = summary["consistent_set"][name]["n"] if name != "whole_space" else summary["n_points"]
        ax.errorbar(
            xs, fr, yerr=[lo, hi], fmt="o", ms=4, capsize=3, label=f"{SET_NAMES[name]} (n = {n})"
        )
    ax.axhline(summary["thresholds"]["robust_lower"], color="0.5", ls=":", lw=1)
    ax.set_xticks(range(len(CLAIMS)), [c.replace("claim_", "claim ") for c in CLAIMS])
    ax.set_ylim(-0.03, 1.03)
    ax.set_ylabel("fraction of points where it holds")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title(
        "Claims of Sec. V: 95 % Wilson intervals (dotted: robustness threshold)", fontsize=9
    )
    fig.tight_layout()
    return fig


def plot_sensitivity(summary: Mapping[str, Any]) -> Figure:
    """Heat maps of the sensitivity indices, outputs × parameters.

    Morris: mu* and sigma, each divided by the output's largest mu* (so every
    row reads as shares of its most influential parameter). Sobol: S1 and ST.
    """
    sens = summary["sensitivity"]
    if sens is None:
        fig, ax = plt.subplots(figsize=(6, 1.5))
        ax.axis("off")
        ax.text(
            0.5,
            0.5,
            f"The {summary['method']} design supports no sensitivity analysis.",
            ha="center",
            va="center",
        )
        return fig
    outputs = list(sens)
    first = sens[outputs[0]]
    params = first["parameters"]
    morris = first["method"] == "morris"
    keys = ("mu_star", "sigma") if morris else ("S1", "ST")
    mats = {k: np.full((len(outputs), len(params)), np.nan) for k in keys}
    for i, o in enumerate(outputs):
        idx = sens[o]["indices"]
        if not idx:
            continue
        scale = 1.0
        if morris:
            top = max((v for v in idx["mu_star"] if v is not None), default=0.0)
            scale = top if top else 1.0
        for k in keys:
            mats[k][i] = [np.nan if v is None else v / scale for v in idx[k]]
    fig, axes = plt.subplots(
        1, 2, figsize=(2.2 + 0.75 * len(params) * 2, 0.35 * len(outputs) + 2.2)
    )
    for ax, k in zip(axes, keys, strict=True):
        vmax = max(1.0, float(np.nanmax(mats[k]))) if np.isfinite(mats[k]).any() else 1.0
        im = ax.imshow(mats[k], cmap="magma_r", vmin=0, vmax=vmax, aspect="auto")
        for (i, j), v in np.ndenumerate(mats[k]):
            if np.isfinite(v):
                ax.text(
                    j,
                    i,
                    f"{v:.2f}",
                    ha="center",
                    va="center",
                    fontsize=6,
                    color="white" if v > 0.6 * vmax else "black",
                )
        ax.set_xticks(range(len(params)), params, rotation=60, ha="right", fontsize=7)
        ax.set_yticks(range(len(outputs)), outputs, fontsize=7)
        label = {
            "mu_star": "Morris mu* / max mu*",
            "sigma": "Morris sigma / max mu*",
            "S1": "Sobol S1",
            "ST": "Sobol ST",
        }[k]
        ax.set_title(label, fontsize=9)
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.tight_layout()
    return fig
