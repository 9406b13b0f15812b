"""The plant: a flow network of coupled integrators, eq. (1) and (15).

Each node ``i`` is a storage level ``x_i``. Water moves along *flows*; a flow
is an input ``u`` with an owner (the node whose agent manipulates it), a node
it leaves (``src``) and a node it enters (``dst``). External flows have
``src`` or ``dst`` equal to ``None``: the pump from the source and the sink.
Node ``i`` owns its outflows ``u_ji >= 0`` (Sec. V), so an agent can only
lower its own level; inflows are manipulated by the neighbours.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

__all__ = ["Flow", "FlowNetwork", "grid_network"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Flow:
    """One manipulated flow.

    Attributes
    ----------
    owner
        Node whose agent chooses this flow.
    src
        Node the water leaves, or ``None`` for the external source.
    dst
        Node the water enters, or ``None`` for the external sink.
    upper
        Upper bound on the flow (``inf`` for none); the lower bound is 0.

    """

    owner: int
    src: int | None
    dst: int | None
    upper: float = float("inf")

    def label(self) -> str:
        """Return a short human-readable name, e.g. ``'u(0->1)'`` or ``'u(src->0)'``."""
        a = "src" if self.src is None else str(self.src)
        b = "sink" if self.dst is None else str(self.dst)
        return f"u({a}->{b})"


@dataclass(frozen=True)
class FlowNetwork:
    """A network of integrator nodes coupled through their flows.

    The dynamics are eq. (15): ``x_i(k+1) = a_i x_i(k) + Ts (sum of inflows - sum of
    outflows)``, with ``a_i = 1`` for the paper's pure integrators.

    Attributes
    ----------
    n_nodes
        M, the number of nodes.
    flows
        The manipulated inputs, in a fixed global order.
    links
        Undirected coupling/communication links ``(i, j)``, ``i < j``: the graph
        in which players are neighbours and over which coalitions stay connected.
    sampling_time
        Ts.
    a
        Diagonal of the state matrix (``A_i`` of eq. (1)); ones for integrators.
    positions
        Optional ``(row, col)`` drawing position of each node, for plots.

    """

    n_nodes: int
    flows: tuple[Flow, ...]
    links: tuple[tuple[int, int], ...]
    sampling_time: float
    a: tuple[float, ...] = field(default=())
    positions: tuple[tuple[int, int], ...] = field(default=())

    def __post_init__(self) -> None:
        if self.n_nodes < 1:
            raise ValueError(f"n_nodes must be >= 1, got {self.n_nodes}")
        if not self.sampling_time > 0:
            raise ValueError(f"sampling_time must be > 0, got {self.sampling_time}")
        if not self.a:
            object.__setattr__(self, "a", (1.0,) * self.n_nodes)
        if len(self.a) != self.n_nodes:
            raise ValueError(f"a has {len(self.a)} entries, expected n_nodes = {self.n_nodes}")
        nodes = range(self.n_nodes)
        for f in self.flows:
            if (
                f.owner not in nodes
                or (f.src is not None and f.src not in nodes)
                or (f.dst is not None and f.dst not in nodes)
            ):
                raise ValueError(f"flow {f} refers to a node outside 0..{self.n_nodes - 1}")
            if f.src is not None and f.src != f.owner:
                # Sec. V: each agent manipulates its own outflows only.
                raise ValueError(f"flow {f.label()} leaves node {f.src} but is owned by {f.owner}")
            if not f.upper > 0:
                raise ValueError(f"flow {f.label()} has upper bound {f.upper}; it must be > 0")
        for i, j in self.links:
            if not (0 <= i < j < self.n_nodes):
                raise ValueError(f"link {(i, j)} must satisfy 0 <= i < j < n_nodes")

    @property
    def n_flows(self) -> int:
        """Number of manipulated inputs."""
        return len(self.flows)

    @cached_property
    def B(self) -> FloatArray:
        """Input matrix (M x n_flows): ``+Ts`` where a flow enters, ``-Ts`` where it leaves."""
        B = np.zeros((self.n_nodes, self.n_flows))
        for k, f in enumerate(self.flows):
            if f.dst is not None:
                B[f.dst, k] += self.sampling_time
            if f.src is not None:
                B[f.src, k] -= self.sampling_time
        return B

    @cached_property
    def A(self) -> FloatArray:
        """State matrix (M x M), ``diag(a)``."""
        return np.diag(np.asarray(self.a, dtype=float))

    @cached_property
    def owner(self) -> NDArray[np.int64]:
        """Owner node of every flow."""
        return np.array([f.owner for f in self.flows], dtype=np.int64)

    @cached_property
    def upper(self) -> FloatArray:
        """Upper bound of every flow (``inf`` where unbounded)."""
        return np.array([f.upper for f in self.flows], dtype=float)

    @cached_property
    def neighbours(self) -> tuple[frozenset[int], ...]:
        """``N_i`` of eq. (1): the nodes linked to each node."""
        nb: list[set[int]] = [set() for _ in range(self.n_nodes)]
        for i, j in self.links:
            nb[i].add(j)
            nb[j].add(i)
        return tuple(frozenset(s) for s in nb)

    def flows_of(self, nodes: frozenset[int] | set[int]) -> NDArray[np.int64]:
        """Return the indices of the flows owned by ``nodes`` (``u_p``, Sec. III)."""
        return np.flatnonzero(np.isin(self.owner, sorted(nodes)))

    def step(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """Advance the true plant one step, eq. (15), applying every flow."""
        return np.asarray(self.A @ x + self.B @ u, dtype=float)


def grid_network(
    grid_size: int = 4,
    sampling_time: float = 1.0,
    input_max: float | None = None,
    source_max: float | None = None,
) -> FlowNetwork:
    """Build the paper's G x G storage grid (Sec. V, Fig. 2).

    Nodes are numbered row-major from the top-left. Each node owns one outflow to
    each up/down/left/right neighbour; the top-left node also owns the pump from
    the source, the bottom-right node the outflow to the sink.

    Parameters
    ----------
    grid_size
        G >= 2.
    sampling_time
        Ts > 0.
    input_max
        Common upper bound of the neighbour flows and the sink, or ``None``.
    source_max
        Upper bound of the pump, or ``None``.

    Returns
    -------
    FlowNetwork
        The grid, with ``G*G`` nodes, ``4G(G-1) + 2`` flows and ``2G(G-1)`` links.

    """
    if not isinstance(grid_size, int | np.integer) or grid_size < 2:
        raise ValueError(f"grid_size must be an integer >= 2, got {grid_size!r}")
    G = int(grid_size)
    link_ub = float("inf") if input_max is None else float(input_max)
    pump_ub = float("inf") if source_max is None else float(source_max)

    def node(r: int, c: int) -> int:
        return r * G + c

    flows: list[Flow] = [Flow(owner=0, src=None, dst=0, upper=pump_ub)]
    links: list[tuple[int, int]] = []
    for r in range(G):
        for c in range(G):
            i = node(r, c)
            for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):  # up, down, left, right
                rr, cc = r + dr, c + dc
                if 0 <= rr < G and 0 <= cc < G:
                    j = node(rr, cc)
                    flows.append(Flow(owner=i, src=i, dst=j, upper=link_ub))
                    if i < j:
                        links.append((i, j))
    last = G * G - 1
    flows.append(Flow(owner=last, src=last, dst=None, upper=link_ub))
    return FlowNetwork(
        n_nodes=G * G,
        flows=tuple(flows),
        links=tuple(sorted(links)),
        sampling_time=float(sampling_time),
        positions=tuple((r, c) for r in range(G) for c in range(G)),
    )
