"""The plant: a flow network of coupled integrators, eq. (1) and (15).

Each node ``i`` is a storage level ``x_i``. Water moves along *flows*; a flow
is an input ``u`` with an owner (the node whose agent manipulates it), a node
it leaves (``src``) and a node it enters (``dst``). External flows have
``src`` or ``dst`` equal to ``None``: the pump from the source and the sink.
Node ``i`` owns its outflows ``u_ji >= 0`` (Sec. V), so an agent can only
lower its own level; inflows are manipulated by the neighbours.

Any network can be built from an undirected edge list with sources and sinks
at any nodes (:meth:`FlowNetwork.from_links`, or a YAML file through
:func:`load_network`); the paper's G x G grid (:func:`grid_network`) is one
such network.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from coal.config import ConfigError

if TYPE_CHECKING:
    from coal.config import Config

__all__ = [
    "Flow",
    "FlowNetwork",
    "NetworkError",
    "grid_network",
    "load_network",
    "network_from_config",
]

FloatArray = NDArray[np.float64]
Link = tuple[int, int]


class NetworkError(ValueError):
    """A network that is not allowed; the message names the node, flow or key."""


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
        Optional ``(x, y)`` drawing position of each node, for plots; empty
        means "lay the graph out by its hop distance from the sources".

    Raises
    ------
    NetworkError
        On construction, if a flow joins two nodes that share no link, a node
        has no flow, or a node cannot be reached from a source; the message
        names the node or the flow.

    """

    n_nodes: int
    flows: tuple[Flow, ...]
    links: tuple[Link, ...]
    sampling_time: float
    a: tuple[float, ...] = field(default=())
    positions: tuple[tuple[float, float], ...] = field(default=())

    def __post_init__(self) -> None:
        if isinstance(self.n_nodes, bool) or not isinstance(self.n_nodes, int | np.integer):
            raise NetworkError(f"n_nodes = {self.n_nodes!r} is not allowed: an integer >= 1")
        if self.n_nodes < 1:
            raise NetworkError(f"n_nodes = {self.n_nodes} is not allowed: an integer >= 1")
        if not _is_number(self.sampling_time) or not self.sampling_time > 0:
            raise NetworkError(
                f"sampling_time = {self.sampling_time!r} is not allowed: a number > 0"
            )
        if not self.a:
            object.__setattr__(self, "a", (1.0,) * self.n_nodes)
        if len(self.a) != self.n_nodes:
            raise NetworkError(f"a has {len(self.a)} entries, expected n_nodes = {self.n_nodes}")
        if self.positions and len(self.positions) != self.n_nodes:
            raise NetworkError(
                f"positions has {len(self.positions)} entries, expected n_nodes = {self.n_nodes}"
            )
        nodes = range(self.n_nodes)
        for i, j in self.links:
            if not (0 <= i < j < self.n_nodes):
                raise NetworkError(f"link {(i, j)} must satisfy 0 <= i < j < n_nodes")
        linked = set(self.links)
        for f in self.flows:
            if (
                f.owner not in nodes
                or (f.src is not None and f.src not in nodes)
                or (f.dst is not None and f.dst not in nodes)
            ):
                raise NetworkError(
                    f"flow {f.label()} (owner {f.owner}) refers to a node outside "
                    f"0..{self.n_nodes - 1}"
                )
            if f.src is not None and f.src != f.owner:
                # Sec. V: each agent manipulates its own outflows only.
                raise NetworkError(
                    f"flow {f.label()} leaves node {f.src} but is owned by {f.owner}"
                )
            if f.src is None and f.dst is None:
                raise NetworkError(f"flow {f.label()} joins no node")
            if not f.upper > 0:  # NaN fails too
                raise NetworkError(
                    f"flow {f.label()} has upper bound {f.upper}: it must be > 0 (inf: none)"
                )
            if f.src is not None and f.dst is not None:
                if f.src == f.dst:
                    raise NetworkError(f"flow {f.label()} leaves and enters the same node")
                if (min(f.src, f.dst), max(f.src, f.dst)) not in linked:
                    raise NetworkError(
                        f"flow {f.label()} joins nodes {f.src} and {f.dst}, which share no link"
                    )
        touched = {n for f in self.flows for n in (f.src, f.dst) if n is not None}
        idle = [i for i in nodes if i not in touched]
        if idle:
            raise NetworkError(f"node {idle[0]} has no flow (nodes without flows: {idle[:10]})")
        if not self.sources:
            raise NetworkError(
                "the network has no source: give at least one node an inflow from outside "
                "(sources: [{node: 0, max: null}])"
            )
        # One pump per node: two would be one pump whose bound is their sum, so refuse
        # the ambiguity rather than guess which the user meant.
        for kind, ends in (("source", self.sources), ("sink", self.sinks)):
            twice = sorted({n for n in ends if ends.count(n) > 1})
            if twice:
                raise NetworkError(
                    f"node {twice[0]} has two {kind}s: give each node at most one {kind} "
                    f"(one {kind} whose max is their sum)"
                )
        unreachable = [i for i in nodes if self.hop_distance[i] < 0]
        if unreachable:
            raise NetworkError(
                f"node {unreachable[0]} cannot be reached from a source "
                f"(unreachable nodes: {unreachable[:10]})"
            )

    # -- construction ---------------------------------------------------------------------------

    @classmethod
    def from_links(
        cls,
        n_nodes: int,
        links: Iterable[Sequence[int]],
        sources: Iterable[tuple[int, float | None]],
        sinks: Iterable[tuple[int, float | None]] = (),
        *,
        sampling_time: float = 1.0,
        input_max: float | None = None,
        a: Sequence[float] = (),
        positions: Sequence[Sequence[float]] = (),
    ) -> FlowNetwork:
        """Build a network from an undirected edge list, as in Sec. V.

        Every link ``(i, j)`` becomes two flows, ``i -> j`` owned by ``i`` and
        ``j -> i`` owned by ``j``, in the order the links are given. Each source
        is a pump into its node, owned by that node; each sink an outflow owned
        by its node. Flow order: sources, then each node's outflows to its
        neighbours in link order, then sinks.

        Parameters
        ----------
        n_nodes
            M >= 1.
        links
            Undirected links ``(i, j)``, ``i != j``, each at most once.
        sources, sinks
            ``(node, max)`` pairs; ``max`` is the flow's upper bound, a number > 0,
            or ``None`` for none. At most one source and one sink per node.
        sampling_time
            Ts > 0.
        input_max
            Upper bound of every neighbour flow, or ``None``.
        a
            Node gains ``a_i`` of eq. (15) (default: ones, pure integrators).
        positions
            Optional ``(x, y)`` per node, for drawing.

        Returns
        -------
        FlowNetwork
            The validated network.

        Raises
        ------
        NetworkError
            Naming the argument and entry at fault, e.g. ``sources[0].max = 'abc' is not
            allowed: a number > 0 or None``.

        """
        n_nodes = _node_count(n_nodes)
        pairs: list[Link] = []
        for k, link in enumerate(links):
            if len(link) != 2:
                raise NetworkError(f"links[{k}] = {list(link)} is not allowed: two nodes [i, j]")
            i, j = (_node(v, f"links[{k}]", n_nodes) for v in link)
            if i == j:
                raise NetworkError(f"link {[i, j]} joins node {i} to itself")
            if (min(i, j), max(i, j)) in {(min(p), max(p)) for p in pairs}:
                raise NetworkError(f"link {[i, j]} is given twice")
            pairs.append((i, j))
        terminals = {
            key: [_terminal(t, f"{key}[{k}]", n_nodes) for k, t in enumerate(rows)]
            for key, rows in (("sources", sources), ("sinks", sinks))
        }
        ub = _bound(_max(input_max, "input_max"))
        out: list[list[Flow]] = [[] for _ in range(n_nodes)]
        for i, j in pairs:
            for s, d in ((i, j), (j, i)):
                out[s].append(Flow(owner=s, src=s, dst=d, upper=ub))
        flows = [Flow(owner=n, src=None, dst=n, upper=m) for n, m in terminals["sources"]]
        flows += [f for node_flows in out for f in node_flows]
        flows += [Flow(owner=n, src=n, dst=None, upper=m) for n, m in terminals["sinks"]]
        return cls(
            n_nodes=n_nodes,
            flows=tuple(flows),
            links=tuple(sorted((min(i, j), max(i, j)) for i, j in pairs)),
            sampling_time=_number(sampling_time, "sampling_time"),
            a=tuple(_number(v, f"a[{k}]") for k, v in enumerate(a)),
            positions=tuple(_position(p, f"positions[{k}]") for k, p in enumerate(positions)),
        )

    def to_dict(self) -> dict[str, Any]:
        """Return the topology as plain data: nodes, flows, links, sources, sinks, positions."""
        return {
            "nodes": self.n_nodes,
            "sampling_time": self.sampling_time,
            "links": [list(link) for link in self.links],
            "flows": [
                {"owner": f.owner, "src": f.src, "dst": f.dst, "max": _finite(f.upper)}
                for f in self.flows
            ],
            "sources": [
                {"node": f.dst, "max": _finite(f.upper)} for f in self.flows if f.src is None
            ],
            "sinks": [
                {"node": f.src, "max": _finite(f.upper)} for f in self.flows if f.dst is None
            ],
            "a": list(self.a),
            "positions": [list(p) for p in self.positions],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FlowNetwork:
        """Inverse of :meth:`to_dict`: the same flows, in the same order."""
        return cls(
            n_nodes=int(d["nodes"]),
            flows=tuple(
                Flow(owner=int(f["owner"]), src=f["src"], dst=f["dst"], upper=_bound(f["max"]))
                for f in d["flows"]
            ),
            links=tuple((int(i), int(j)) for i, j in d["links"]),
            sampling_time=float(d["sampling_time"]),
            a=tuple(float(v) for v in d.get("a", ())),
            positions=tuple((float(x), float(y)) for x, y in d.get("positions", ())),
        )

    # -- structure ------------------------------------------------------------------------------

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

    @cached_property
    def sources(self) -> tuple[int, ...]:
        """Nodes fed by an external source, in flow order."""
        return tuple(f.dst for f in self.flows if f.src is None and f.dst is not None)

    @cached_property
    def sinks(self) -> tuple[int, ...]:
        """Nodes that drain to an external sink, in flow order."""
        return tuple(f.src for f in self.flows if f.dst is None and f.src is not None)

    @cached_property
    def hop_distance(self) -> NDArray[np.int64]:
        """Hops from the nearest source along the flows' directions; -1 where unreachable.

        On the paper's grid this is ``row + column``: the distance the paper relates
        to the steady-state error.
        """
        dist = np.full(self.n_nodes, -1, dtype=np.int64)
        out: list[list[int]] = [[] for _ in range(self.n_nodes)]
        for f in self.flows:
            if f.src is not None and f.dst is not None:
                out[f.src].append(f.dst)
        frontier = sorted(set(self.sources))
        dist[frontier] = 0
        while frontier:
            nxt = []
            for i in frontier:
                for j in out[i]:
                    if dist[j] < 0:
                        dist[j] = dist[i] + 1
                        nxt.append(j)
            frontier = nxt
        return dist

    @cached_property
    def layout(self) -> FloatArray:
        """Drawing coordinates ``(M, 2)``: :attr:`positions`, or layers by hop distance."""
        if self.positions:
            return np.asarray(self.positions, dtype=float)
        pos = np.zeros((self.n_nodes, 2))
        for d in np.unique(self.hop_distance):
            layer = np.flatnonzero(self.hop_distance == d)
            pos[layer, 0] = d
            pos[layer, 1] = -(np.arange(len(layer)) - (len(layer) - 1) / 2)
        return pos

    def flows_of(self, nodes: frozenset[int] | set[int]) -> NDArray[np.int64]:
        """Return the indices of the flows owned by ``nodes`` (``u_p``, Sec. III)."""
        return np.flatnonzero(np.isin(self.owner, sorted(nodes)))

    def step(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """Advance the true plant one step, eq. (15), applying every flow."""
        return np.asarray(self.A @ x + self.B @ u, dtype=float)


def _bound(value: float | None) -> float:
    return math.inf if value is None else float(value)


def _node_count(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise NetworkError(f"n_nodes = {value!r} is not allowed: an integer >= 1")
    return int(value)


def _node(value: object, where: str, n_nodes: int) -> int:
    """Return a node index in ``0..n_nodes-1``; ``where`` names the entry in messages."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise NetworkError(f"{where} node {value!r} is not allowed: an integer node index")
    if not 0 <= value < n_nodes:
        raise NetworkError(f"{where} node {value} is outside 0..{n_nodes - 1}")
    return int(value)


def _max(value: object, where: str) -> float | None:
    """Return an upper bound: a finite number > 0, or ``None`` for none."""
    if value is None:
        return None
    if not _is_number(value) or not float(value) > 0:  # type: ignore[arg-type]
        raise NetworkError(
            f"{where} = {value!r} is not allowed: a finite number > 0, or null for none"
        )
    return float(value)  # type: ignore[arg-type]


def _terminal(entry: object, where: str, n_nodes: int) -> tuple[int, float]:
    """Return a ``(node, max)`` source or sink as a node and a bound (``inf``: none)."""
    if isinstance(entry, str) or not isinstance(entry, Sequence) or len(entry) != 2:
        raise NetworkError(f"{where} = {entry!r} is not allowed: a pair (node, max)")
    node, bound = entry
    return _node(node, where, n_nodes), _bound(_max(bound, f"{where}.max"))


def _number(value: object, where: str) -> float:
    if not _is_number(value):
        raise NetworkError(f"{where} = {value!r} is not allowed: a finite number")
    return float(value)  # type: ignore[arg-type]


def _position(value: object, where: str) -> tuple[float, float]:
    if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != 2:
        raise NetworkError(f"{where} = {value!r} is not allowed: a pair [x, y]")
    return _number(value[0], f"{where}[0]"), _number(value[1], f"{where}[1]")


def _finite(value: float) -> float | None:
    return None if math.isinf(value) else float(value)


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
        The grid, with ``G*G`` nodes, ``4G(G-1) + 2`` flows and ``2G(G-1)`` links,
        drawn at ``(column, -row)``.

    """
    if isinstance(grid_size, bool) or not isinstance(grid_size, int | np.integer) or grid_size < 2:
        raise NetworkError(f"grid_size must be an integer >= 2, got {grid_size!r}")
    G = int(grid_size)

    def node(r: int, c: int) -> int:
        return r * G + c

    # Each node's outflows in the order up, down, left, right: the flow order of the
    # original grid, which fixes the column order of B and so the results to the bit.
    links: list[Link] = []
    for r in range(G):
        for c in range(G):
            for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                rr, cc = r + dr, c + dc
                if 0 <= rr < G and 0 <= cc < G and node(r, c) < node(rr, cc):
                    links.append((node(r, c), node(rr, cc)))
    net = FlowNetwork.from_links(
        G * G,
        links,
        sources=[(0, source_max)],
        sinks=[(G * G - 1, input_max)],
        sampling_time=sampling_time,
        input_max=input_max,
        positions=[(float(c), float(-r)) for r in range(G) for c in range(G)],
    )

    # from_links orders a node's outflows by link order; the grid's are up, down, left, right.
    def direction(f: Flow) -> tuple[int, int]:
        assert f.src is not None
        if f.dst is None:
            return (f.src, 4)
        dr, dc = f.dst // G - f.src // G, f.dst % G - f.src % G
        return (f.src, [(-1, 0), (1, 0), (0, -1), (0, 1)].index((dr, dc)))

    pump, *inner, sink = net.flows
    return FlowNetwork(
        n_nodes=net.n_nodes,
        flows=(pump, *sorted(inner, key=direction), sink),
        links=net.links,
        sampling_time=net.sampling_time,
        positions=net.positions,
    )


#: Keys of a network file, and what each holds (see :func:`load_network`).
NETWORK_KEYS: Mapping[str, str] = {
    "nodes": "number of nodes, an integer >= 1",
    "links": "undirected links [[i, j], ...]; both directions become flows",
    "sources": "[{node: i, max: <number or null>}, ...], at least one",
    "sinks": "[{node: j, max: <number or null>}, ...] (optional)",
    "positions": "[[x, y], ...] per node (optional, for drawing)",
    "a": "node gains a_i of eq. (15) (optional, default 1)",
    "input_max": "upper bound of every neighbour flow, a number or null (optional)",
    "sampling_time": "Ts > 0 (optional, default: the config's sampling_time)",
}


def network_from_config(config: Config) -> FlowNetwork:
    """Return the plant of the experiment: the paper's grid with the configured bounds.

    Reads the config's ``grid`` and ``plant`` keys (:meth:`coal.config.Config.keys_read_by`).

    Raises
    ------
    coal.config.ConfigError
        If ``grid_size`` is null (the network then comes from elsewhere).

    """
    if config.grid_size is None:
        raise ConfigError("grid_size is null: pass the network (simulate(..., network=...))")
    return grid_network(config.grid_size, config.sampling_time, config.input_max, config.source_max)


def load_network(path: str | Path, sampling_time: float = 1.0) -> FlowNetwork:
    """Read a network file (YAML) and validate it.

    The format::

        nodes: <int>
        links: [[i, j], ...]           # undirected: both directions become flows
        sources: [{node: i, max: <number or null>}, ...]
        sinks: [{node: j, max: <number or null>}, ...]
        positions: [[x, y], ...]       # optional, for drawing

    plus the optional keys of :data:`NETWORK_KEYS`. The file's schema is
    ``coal/config/network.schema.yaml``.

    Raises
    ------
    NetworkError
        Naming the file, the key and what is allowed, or the node or flow at fault.

    """
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise NetworkError(f"network file {path}: cannot be read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        reason = f"not UTF-8 ({exc.reason})"
        raise NetworkError(f"network file {path}: cannot be read: {reason}") from None
    except yaml.YAMLError as exc:
        raise NetworkError(f"network file {path}: cannot be read: {_yaml_error(exc)}") from None
    try:
        return network_from_mapping(data, sampling_time)
    except NetworkError as exc:
        raise NetworkError(f"network file {path}: {exc}") from None


def _yaml_error(exc: Exception) -> str:
    """One line for a YAML syntax error: where (line, column) and what."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return f"invalid YAML{where}: {problem}"


def network_from_mapping(data: Any, sampling_time: float = 1.0) -> FlowNetwork:
    """Build a network from the parsed contents of a network file (see :func:`load_network`)."""
    if not isinstance(data, dict):
        raise NetworkError(f"must be a mapping with keys {', '.join(NETWORK_KEYS)}")
    unknown = sorted(str(k) for k in data if k not in NETWORK_KEYS)
    if unknown:
        raise NetworkError(f"unknown key {unknown[0]!r}; allowed keys: {', '.join(NETWORK_KEYS)}")
    for key in ("nodes", "links", "sources"):
        if key not in data:
            raise NetworkError(f"key {key!r} is missing: {NETWORK_KEYS[key]}")
    n = data["nodes"]
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise NetworkError(f"nodes = {n!r} is not allowed: {NETWORK_KEYS['nodes']}")

    def pairs(key: str, width: int, kind: type | tuple[type, ...]) -> list[list[Any]]:
        rows = data.get(key, [])
        if not isinstance(rows, list):
            raise NetworkError(f"{key} = {rows!r} is not allowed: {NETWORK_KEYS[key]}")
        for row in rows:
            if (
                not isinstance(row, list)
                or len(row) != width
                or any(isinstance(v, bool) or not isinstance(v, kind) for v in row)
            ):
                raise NetworkError(f"{key} entry {row!r} is not allowed: {NETWORK_KEYS[key]}")
        return rows

    def terminals(key: str) -> list[tuple[int, float | None]]:
        rows = data.get(key, [])
        if not isinstance(rows, list):
            raise NetworkError(f"{key} = {rows!r} is not allowed: {NETWORK_KEYS[key]}")
        if key == "sources" and not rows:
            raise NetworkError(
                "sources = [] is not allowed: water must enter somewhere, give at least one "
                "source, e.g. sources: [{node: 0, max: null}]"
            )
        out = []
        for k, row in enumerate(rows):
            where = f"{key}[{k}]"
            if not isinstance(row, dict) or "node" not in row:
                allowed = "a mapping {node: i, max: <number or null>}"
                raise NetworkError(f"{where} = {row!r} is not allowed: {allowed}")
            extra = sorted(str(x) for x in row if x not in ("node", "max"))
            if extra:
                raise NetworkError(f"{where} has unknown key {extra[0]!r}: allowed keys node, max")
            node = row["node"]
            if isinstance(node, bool) or not isinstance(node, int):
                raise NetworkError(
                    f"{where}.node = {node!r} is not allowed: an integer in 0..{n - 1}"
                )
            if not 0 <= node < n:
                raise NetworkError(f"{where}.node = {node}: node {node} is outside 0..{n - 1}")
            out.append((node, _max(row.get("max"), f"{where}.max")))
        return out

    links = pairs("links", 2, int)
    positions = pairs("positions", 2, (int, float))
    sources, sinks = terminals("sources"), terminals("sinks")
    a = data.get("a", [])
    if not isinstance(a, list) or not all(_is_number(v) for v in a):
        raise NetworkError(f"a = {a!r} is not allowed: {NETWORK_KEYS['a']}")
    input_max = data.get("input_max")
    if input_max is not None and not (_is_number(input_max) and input_max > 0):
        raise NetworkError(f"input_max = {input_max!r} is not allowed: {NETWORK_KEYS['input_max']}")
    ts = data.get("sampling_time", sampling_time)
    if not (_is_number(ts) and ts > 0):
        allowed = NETWORK_KEYS["sampling_time"]
        raise NetworkError(f"sampling_time = {ts!r} is not allowed: {allowed}")
    return FlowNetwork.from_links(
        n, links, sources, sinks, sampling_time=float(ts), input_max=input_max,
        a=a, positions=positions,
    )  # fmt: skip


def _is_number(v: object) -> bool:
    """Return whether ``v`` is a finite real number (numpy scalars included), not a bool."""
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)
