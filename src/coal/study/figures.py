"""The paper's two figures, drawn from simulation results: the drawing API.

* :func:`plot_states` is Fig. 1: the 16 state trajectories under each scheme.
* :func:`plot_coalitions` is Fig. 2: snapshots of the grid under COO(b) with
  the enabled links and the coalitions, and the number of enabled links per step.
* :func:`save_figure` writes a figure as PNG and PDF, byte-reproducibly;
  :func:`snapshot_steps` picks the snapshots' steps.

Plotting is part of the study, not of the core (``import coal`` never loads
matplotlib), so these are imported from here::

    from coal.study.figures import plot_coalitions, plot_states, save_figure, snapshot_steps

Both figures work on any network, your own included: nodes are coloured by
their hop distance from the sources (computed on the graph) and drawn at the
network's positions (the grid layout for the paper's grid, layers by hop
distance otherwise). Sources (a triangle) and sinks (a square) each have their
own marker, in the legend, drawn just outside their node, on the side facing
away from the network's centre (:func:`terminal_positions`), so that on a ring
each marker sits by its own node.
Importing this module does not choose a matplotlib backend; the workflow runs
with ``MPLBACKEND=Agg``. Figures are saved by :func:`save_figure` with the
metadata that carries a date or a version removed, so that a rerun writes
byte-identical PNG and PDF files; each file is written to a temporary name and
renamed, so an interrupted run never leaves a truncated figure.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from numpy.typing import NDArray

from coal.network import FlowNetwork
from coal.results import SimulationResult, atomic_write_bytes

__all__ = [
    "coalitions_at",
    "describe_coalitions",
    "describe_states",
    "plot_coalitions",
    "plot_states",
    "save_figure",
    "snapshot_steps",
    "terminal_positions",
]

#: Levels are drawn on a binary grid of 2^-20 (about 1e-6 of a level, a thousandth of
#: a pixel): the same run on another CPU differs by up to ~4e-12 (BLAS kernels), and
#: unrounded, such a difference moves a few antialiased pixels and the PDF's path
#: coordinates, so the committed figures would change from machine to machine. A
#: binary grid, not a decimal one: the levels of these runs are often exact decimals
#: (0.25 + k * 0.0986 / 16), which sit on the half-way points of a decimal grid.
PLOT_GRID = 2.0**-20

#: Final errors below this fraction of the initial gap |x-bar - x0| are rounding
#: (CEN ends within ~1e-13 of the set-point) and are reported as 0, so that the
#: sentences of :func:`describe_states` do not change with the machine either.
ERROR_NOISE = 1e-9

#: Distance, in layout units, from a node to the marker of its source or sink: outside
#: the node's disc, and less than half the grid's spacing of 1.
TERMINAL_OFFSET = 0.64

#: Marker, colour, size and legend label of the external flows (see :func:`plot_coalitions`):
#: black, since the coalitions take the colour cycle.
_TERMINAL_STYLE: dict[str, tuple[str, str, float, str]] = {
    "source": ("^", "k", 34.0, "source (inflow)"),
    "sink": ("s", "k", 22.0, "sink (outflow)"),
}

#: Metadata that would otherwise embed a version string or a creation date.
_METADATA = {
    "png": {"Software": None},
    "pdf": {"Creator": None, "Producer": None, "CreationDate": None},
}


def plot_states(results: Sequence[SimulationResult]) -> Figure:
    """Fig. 1: the evolution of every node's level under each scheme, one panel per scheme.

    Lines are coloured by the node's distance (in hops) from the source, the
    quantity the paper relates to the steady-state error.

    Parameters
    ----------
    results
        The runs to show, in panel order (the paper: CEN, DEC, COO(a), COO(b)).

    Returns
    -------
    Figure
        One axis per result; time in units of ``k * Ts``.

    """
    if not results:
        raise ValueError("plot_states needs at least one result")
    fig, axes = plt.subplots(
        1,
        len(results),
        figsize=(3.2 * len(results), 3.2),
        sharey=True,
        squeeze=False,
        layout="constrained",
    )
    net = results[0].network
    hops = net.hop_distance
    cmap = plt.get_cmap("viridis")
    norm = matplotlib.colors.Normalize(vmin=0, vmax=max(int(hops.max()), 1))
    for ax, res in zip(axes[0], results, strict=True):
        if res.network != net:
            raise ValueError("plot_states: all results must share one network")
        t = np.arange(res.states.shape[0]) * float(res.config["sampling_time"])
        states = np.round(res.states / PLOT_GRID) * PLOT_GRID
        for i in range(states.shape[1]):
            ax.plot(t, states[:, i], color=cmap(norm(hops[i])), lw=1.0)
        ax.axhline(float(res.config["setpoint"]), color="k", ls="--", lw=0.8, label="setpoint")
        ax.set_title(res.label)
        ax.set_xlabel("time (k·Ts)")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("level $x_i$")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=axes[0].tolist(), label="hops from the source", shrink=0.9)
    return fig


def describe_states(results: Sequence[SimulationResult], tol: float = 0.01) -> str:
    """Return one sentence per run: nodes that end near the set-point, and the error vs distance.

    Parameters
    ----------
    results
        Runs as given to :func:`plot_states`.
    tol
        A node "reaches" the set-point when ``|x_i(T) - x-bar| <= tol``.

    Errors below :data:`ERROR_NOISE` of the initial gap count as 0; when every
    error is 0 the correlation is undefined (``nan``).

    """
    lines = []
    for res in results:
        hops = res.network.hop_distance.astype(float)
        setpoint = float(res.config["setpoint"])
        err = np.abs(res.states[-1] - setpoint)
        gap = abs(setpoint - float(res.config["initial_state"]))
        err[err <= ERROR_NOISE * gap] = 0.0
        near = [i for i in range(len(err)) if err[i] <= tol]
        corr = float(np.corrcoef(hops, err)[0, 1]) if np.ptp(err) > 0 else float("nan")
        lines.append(
            f"{res.label}: {len(near)} of {len(err)} nodes end within {tol} of the set-point "
            f"(nodes {near}); final error max {err.max():.3g}, mean {err.mean():.3g}; "
            f"correlation of the final error with the hops from the source {corr:+.2f}."
        )
    return "\n".join(lines)


def describe_coalitions(result: SimulationResult) -> str:
    """Return a sentence on how the number of enabled links evolves (the paper: it fades)."""
    n = result.n_enabled_links
    peak = int(n.argmax())
    sizes = [np.bincount(row).max() for row in result.players]
    merged = sum(e.merged for e in result.events)
    return (
        f"{result.label}: {len(result.events)} bargaining events, {merged} mergers; "
        f"enabled links {int(n[0])} at k = 0, peak {int(n[peak])} at k = {peak}, "
        f"{int(n[-1])} at the last step k = {len(n) - 1}; largest coalition "
        f"{int(max(sizes))} nodes, at the last step {int(sizes[-1])}."
    )


def snapshot_steps(n_steps: int, n_snapshots: int) -> list[int]:
    """Evenly spaced steps ``0 ... n_steps - 1`` for the coalition snapshots, without repeats."""
    if n_steps < 1 or n_snapshots < 1:
        raise ValueError(f"need n_steps >= 1 and n_snapshots >= 1, got {n_steps}, {n_snapshots}")
    steps = np.unique(np.round(np.linspace(0, n_steps - 1, n_snapshots)).astype(int))
    return [int(s) for s in steps]


def coalitions_at(result: SimulationResult, step: int) -> dict[int, list[int]]:
    """Return the players at ``step``: label (smallest node) -> sorted nodes."""
    out: dict[int, list[int]] = {}
    for node, label in enumerate(result.players[step]):
        out.setdefault(int(label), []).append(node)
    return out


def plot_coalitions(result: SimulationResult, steps: Sequence[int]) -> Figure:
    """Fig. 2: grid snapshots of the coalitions, and the number of enabled links per step.

    Parameters
    ----------
    result
        A coalitional run (the paper: COO(b)).
    steps
        Steps to draw, each in ``0 ... T - 1``.

    Returns
    -------
    Figure
        A row (or two) of grid snapshots, then the enabled-link count over time.

    """
    T = result.players.shape[0]
    bad = [s for s in steps if not 0 <= s < T]
    if bad or not steps:
        raise ValueError(f"snapshot steps {list(steps)} must be non-empty and within 0..{T - 1}")
    net = result.network
    pos = net.layout
    nrows = -(-len(steps) // 6)  # at most 6 snapshots per row, rows filled evenly
    ncols = -(-len(steps) // nrows)
    fig = plt.figure(figsize=(2.1 * ncols, 2.1 * nrows + 2.2), layout="constrained")
    gs = fig.add_gridspec(nrows + 1, ncols, height_ratios=[1.0] * nrows + [0.9])
    colours = plt.get_cmap("tab10")
    for idx, k in enumerate(steps):
        ax = fig.add_subplot(gs[idx // ncols, idx % ncols])
        _draw_snapshot(ax, result, int(k), pos, net, colours)
    ax = fig.add_subplot(gs[nrows, :])
    n_links = result.n_enabled_links
    t = np.arange(T)
    ax.step(t, n_links, where="post", color="C0", label="enabled links")
    ax.plot(list(steps), n_links[list(steps)], "o", color="C3", ms=4, label="snapshots")
    ax.set_xlabel("step k")
    ax.set_ylabel("enabled links")
    ax.set_xlim(0, T)  # step k holds its value on [k, k + 1)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    handles = [
        Line2D([], [], ls="", marker=marker, color=colour, label=label)
        for kind, (marker, colour, _, label) in _TERMINAL_STYLE.items()
        if getattr(net, f"{kind}s")
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8)
    fig.suptitle(f"Coalitions under {result.label}")
    return fig


def terminal_positions(net: FlowNetwork) -> dict[str, NDArray[np.float64]]:
    """Return where to draw each source and sink: ``{'source': (n, 2), 'sink': (n, 2)}``.

    Each marker sits :data:`TERMINAL_OFFSET` from its node (rows in the order of
    ``net.sources`` and ``net.sinks``), in the direction from the centre of the
    layout to the node, so that it falls outside the network on a grid, a ring or
    a line. A node at the centre takes the upper left (source) or lower right
    (sink); a node with both turns its sink a quarter turn clockwise from its source.
    """
    pos = net.layout
    centre = pos.mean(axis=0)
    out: dict[str, NDArray[np.float64]] = {}
    for kind, nodes, fallback in (
        ("source", net.sources, (-1.0, 1.0)),
        ("sink", net.sinks, (1.0, -1.0)),
    ):
        xy = np.zeros((len(nodes), 2))
        for r, node in enumerate(nodes):
            d = pos[node] - centre
            if np.hypot(*d) < 1e-9:
                d = np.asarray(fallback)
            if kind == "sink" and node in net.sources:
                d = np.array([d[1], -d[0]])  # clockwise, off its source's marker
            xy[r] = pos[node] + TERMINAL_OFFSET * d / np.hypot(*d)
        out[kind] = xy
    return out


def _draw_snapshot(
    ax: Axes,
    result: SimulationResult,
    k: int,
    pos: NDArray[np.float64],
    net: FlowNetwork,
    colours: matplotlib.colors.Colormap,
) -> None:
    enabled = set(map(tuple, result.links[k]))
    label = result.players[k]
    for i, j in net.links:
        on = (i, j) in enabled
        ax.plot(
            pos[[i, j], 0],
            pos[[i, j], 1],
            color=colours(int(label[i]) % 10) if on else "0.85",
            lw=3.0 if on else 0.8,
            zorder=1,
        )
    sizes = np.bincount(label, minlength=len(label))
    for i, (x, y) in enumerate(pos):
        alone = sizes[label[i]] == 1
        ax.scatter(
            x,
            y,
            s=90,
            zorder=2,
            edgecolors="0.3",
            c="white" if alone else [colours(int(label[i]) % 10)],
        )
    for kind, xy in terminal_positions(net).items():
        if len(xy):
            marker, colour, size, _ = _TERMINAL_STYLE[kind]
            ax.scatter(xy[:, 0], xy[:, 1], marker=marker, s=size, c=colour, zorder=3)
    ax.set_title(f"k = {k}: {len(enabled)} links", fontsize=9)
    pad = TERMINAL_OFFSET + 0.25
    ax.set_xlim(pos[:, 0].min() - pad, pos[:, 0].max() + pad)
    ax.set_ylim(pos[:, 1].min() - pad, pos[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.axis("off")


def save_figure(
    fig: Figure,
    png: str | Path,
    pdf: str | Path,
    dpi: int = 150,
    *,
    description: str | None = None,
) -> None:
    """Save ``fig`` as PNG and PDF, atomically and byte-reproducibly, then close it.

    ``description`` (e.g. :func:`coal.study.notebook.run_description`) is stored in
    the files' metadata (PNG ``Description``, PDF ``Subject``), so that a figure says
    which configuration produced it.
    """
    try:
        for path, fmt in ((Path(png), "png"), (Path(pdf), "pdf")):
            metadata: dict[str, str | None] = dict(_METADATA[fmt])
            if description is not None:
                metadata["Description" if fmt == "png" else "Subject"] = description
            buf = io.BytesIO()
            fig.savefig(buf, format=fmt, dpi=dpi, metadata=metadata)
            atomic_write_bytes(path, buf.getvalue())
    finally:
        plt.close(fig)
