"""Players and the coalition structure (Sec. III).

A *player* is a coalition: a set of nodes whose agents act as one entity,
with the data links enabled between them. Links are kept as a spanning tree,
the fewest that keep every member reachable by multi-hop communication, so a
player of ``|P|`` nodes has ``n_l = |P| - 1`` enabled links; a merger enables
exactly one more link, between the two players (index (b)).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

__all__ = [
    "Coalition",
    "Structure",
    "dissolve_expired",
    "merge",
    "player_links",
    "singletons",
    "spanning_tree",
    "validate_structure",
]

Link = tuple[int, int]


@dataclass(frozen=True)
class Coalition:
    """One player.

    Attributes
    ----------
    nodes
        The agents ``P`` of the player.
    links
        Enabled data links ``(i, j)``, ``i < j``, connecting ``nodes``.
    formed_at
        Step of the player's last merger; ``None`` for a singleton.

    """

    nodes: frozenset[int]
    links: frozenset[Link] = frozenset()
    formed_at: int | None = None

    @property
    def size(self) -> int:
        """``|P|``."""
        return len(self.nodes)

    @property
    def n_links(self) -> int:
        """``n_l``, the number of enabled links (index (b))."""
        return len(self.links)

    @property
    def key(self) -> tuple[int, ...]:
        """Sorted node tuple: identifies the player's MPC."""
        return tuple(sorted(self.nodes))


Structure = tuple[Coalition, ...]


def singletons(n_nodes: int) -> Structure:
    """Return the decentralized structure: every agent its own player."""
    return tuple(Coalition(frozenset({i})) for i in range(n_nodes))


def _canonical(players: Iterable[Coalition]) -> Structure:
    return tuple(sorted(players, key=lambda p: min(p.nodes)))


def merge(structure: Structure, p1: Coalition, p2: Coalition, link: Link, step: int) -> Structure:
    """Replace ``p1`` and ``p2`` by their merger ``P1 u P2``, connected through ``link``.

    The merger's clock starts at ``step`` (a merger restarts the lifetime).
    """
    i, j = link
    if not ((i in p1.nodes and j in p2.nodes) or (i in p2.nodes and j in p1.nodes)):
        raise ValueError(f"link {link} does not join players {p1.key} and {p2.key}")
    merged = Coalition(
        nodes=p1.nodes | p2.nodes,
        links=p1.links | p2.links | {(min(i, j), max(i, j))},
        formed_at=step,
    )
    return _canonical([p for p in structure if p not in (p1, p2)] + [merged])


def dissolve_expired(structure: Structure, step: int, lifetime: int) -> Structure:
    """Split every coalition whose last merger is ``lifetime`` or more steps old into singletons."""
    out: list[Coalition] = []
    for p in structure:
        if p.formed_at is not None and step - p.formed_at >= lifetime:
            out.extend(Coalition(frozenset({i})) for i in sorted(p.nodes))
        else:
            out.append(p)
    return _canonical(out)


def player_links(
    structure: Sequence[Coalition], links: Iterable[Link]
) -> list[tuple[int, int, Link]]:
    """Network links that join two different players, as ``(player_a, player_b, link)``.

    Player indices refer to positions in ``structure``; ``player_a < player_b``.
    """
    owner = {i: k for k, p in enumerate(structure) for i in p.nodes}
    out = []
    for i, j in links:
        a, b = owner[i], owner[j]
        if a != b:
            out.append((min(a, b), max(a, b), (i, j)))
    return out


def spanning_tree(nodes: Iterable[int], links: Iterable[Link]) -> frozenset[Link]:
    """Return a breadth-first spanning tree of ``nodes`` over ``links``.

    Raises
    ------
    ValueError
        If ``nodes`` are not connected by ``links``.

    """
    members = set(nodes)
    adj: dict[int, list[int]] = {i: [] for i in members}
    for i, j in sorted(links):
        if i in members and j in members:
            adj[i].append(j)
            adj[j].append(i)
    root = min(members)
    seen, frontier, tree = {root}, [root], set()
    while frontier:
        nxt = []
        for i in frontier:
            for j in adj[i]:
                if j not in seen:
                    seen.add(j)
                    tree.add((min(i, j), max(i, j)))
                    nxt.append(j)
        frontier = nxt
    if seen != members:
        raise ValueError(f"nodes {sorted(members)} are not connected by the given links")
    return frozenset(tree)


def validate_structure(structure: Iterable[Coalition], n_nodes: int, links: Iterable[Link]) -> None:
    """Check that ``structure`` is a valid set of players for a network.

    The players must partition ``0 .. n_nodes-1``, and each player's enabled
    links must be network links inside the player forming a spanning tree of it
    (``|P| - 1`` links, connected).

    Raises
    ------
    ValueError
        Naming the first offending player.
    """
    network_links = {(min(i, j), max(i, j)) for i, j in links}
    seen: set[int] = set()
    for p in structure:
        if not p.nodes:
            raise ValueError("a player has no nodes")
        if p.nodes & seen:
            raise ValueError(
                f"player {p.key} overlaps another player in nodes {sorted(p.nodes & seen)}"
            )
        seen |= p.nodes
        bad = [link for link in p.links if link not in network_links or not set(link) <= p.nodes]
        if bad:
            raise ValueError(f"player {p.key} enables {sorted(bad)}, not network links inside it")
        if len(p.links) != p.size - 1:
            raise ValueError(
                f"player {p.key} has {len(p.links)} links; a spanning tree has {p.size - 1}"
            )
        try:
            spanning_tree(p.nodes, p.links)
        except ValueError:
            raise ValueError(f"player {p.key} is not connected by its enabled links") from None
    if seen != set(range(n_nodes)):
        missing = sorted(set(range(n_nodes)) - seen)
        raise ValueError(
            f"players do not cover the nodes: missing {missing[:10]}"
            if missing
            else f"players hold nodes outside 0..{n_nodes - 1}"
        )
