"""Bargaining between pairs of players: cooperation costs, COO and CIR (Sec. III, IV).

At a bargaining instant the players are paired; each pair compares the
optimal costs of acting apart, ``J1*`` and ``J2*``, with the cost of the
merger, ``J12*``. Every cost includes its cooperation cost chi:

* index (a): ``chi12 = (|P1| + |P2|)^2``;
* index (b): ``chi12 = n_l1 + n_l2 + 1`` enabled links.

COO merges iff eq. (12) holds; CIR splits ``J12*`` with the two-player
Shapley value, eq. (13), and merges iff both players gain, eq. (14).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from coal.coalitions import Coalition, Link, player_links

if TYPE_CHECKING:  # only a type: reading results must not load the controllers
    from coal.mpc import MPCSolution

__all__ = [
    "COST_INDICES",
    "PAIRINGS",
    "RULES",
    "BargainingEvent",
    "bargain",
    "chi_merger",
    "chi_standing",
    "pair_players",
    "shapley",
]

CostIndex = Literal["a", "b"]
Rule = Literal["coo", "cir"]
COST_INDICES: tuple[str, ...] = ("a", "b")
RULES: tuple[str, ...] = ("coo", "cir")
PAIRINGS: tuple[str, ...] = ("random", "imbalance", "sequential")


def chi_merger(cost: CostIndex, p1: Coalition, p2: Coalition) -> float:
    """``chi12`` of the merger ``P1 u P2`` under index (a) or (b) (Sec. III and V)."""
    if cost == "a":
        return float((p1.size + p2.size) ** 2)
    if cost == "b":
        return float(p1.n_links + p2.n_links + 1)
    raise ValueError(f"unknown cost index {cost!r}; allowed: 'a', 'b'")


def chi_standing(cost: CostIndex, p: Coalition, rule: Literal["index", "zero"] = "index") -> float:
    """``chi_i`` of eq. (8): the cost of player ``i``'s internal communication.

    ``'index'`` applies the cost index to the player itself, ``|P|^2`` for (a)
    and ``n_l`` for (b); a singleton has no internal communication and pays 0.
    ``'zero'`` charges standing players nothing, so a merger pays its whole chi12.
    """
    if rule == "zero" or p.size == 1:
        return 0.0
    if cost == "a":
        return float(p.size**2)
    if cost == "b":
        return float(p.n_links)
    raise ValueError(f"unknown cost index {cost!r}; allowed: 'a', 'b'")


def shapley(J1: float, J2: float, J12: float) -> tuple[float, float]:
    """Two-player Shapley value of the cost game, eq. (13): ``(phi1, phi2)``.

    ``phi_i = J_i / 2 + (J12 - J_j) / 2``; efficiency gives ``phi1 + phi2 = J12``.
    """
    return 0.5 * J1 + 0.5 * (J12 - J2), 0.5 * J2 + 0.5 * (J12 - J1)


@dataclass(frozen=True)
class BargainingEvent:
    """The outcome of one pair's bargaining.

    Costs ``J1, J2, J12`` are the ``J*`` of eq. (9), chi included.
    ``phi1, phi2`` (CIR only) are the Shapley shares; ``side_payment_i`` is what
    player ``i`` pays the other so that it bears ``phi_i``: ``phi_i`` minus its own
    stage costs in the merger's plan and half of ``chi12``. The two payments sum
    to zero.
    """

    step: int
    rule: str
    p1: tuple[int, ...]
    p2: tuple[int, ...]
    link: Link
    J1: float
    J2: float
    J12: float
    chi1: float
    chi2: float
    chi12: float
    merged: bool
    phi1: float | None = None
    phi2: float | None = None
    side_payment1: float | None = None
    side_payment2: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON."""
        d = asdict(self)
        d["p1"], d["p2"], d["link"] = list(self.p1), list(self.p2), list(self.link)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BargainingEvent:
        """Inverse of :meth:`to_dict`."""
        return cls(**{**d, "p1": tuple(d["p1"]), "p2": tuple(d["p2"]), "link": tuple(d["link"])})


def bargain(
    rule: Rule,
    step: int,
    p1: Coalition,
    p2: Coalition,
    link: Link,
    sol1: MPCSolution,
    sol2: MPCSolution,
    sol12: MPCSolution,
    chi1: float,
    chi2: float,
    chi12: float,
) -> BargainingEvent:
    """Decide whether ``p1`` and ``p2`` merge, by COO (eq. (12)) or CIR (eq. (13)-(14))."""
    J1 = chi1 + sol1.cost  # eq. (9) for i = 1
    J2 = chi2 + sol2.cost
    J12 = chi12 + sol12.cost  # eq. (5)
    apart = J1 + J2
    common = dict(step=step, rule=rule, p1=p1.key, p2=p2.key, link=link, J1=J1, J2=J2, J12=J12,
                  chi1=chi1, chi2=chi2, chi12=chi12)  # fmt: skip
    if rule == "coo":
        # eq. (12): form the coalition iff J12* <= J1* + J2*
        return BargainingEvent(**common, merged=bool(J12 <= apart))  # type: ignore[arg-type]
    if rule == "cir":
        phi1, phi2 = shapley(J1, J2, J12)
        # eq. (14): phi_i <= J_i for both. phi_i - J_i = (J12 - J1 - J2) / 2 exactly, so test
        # that: comparing the rounded phi_i with J_i could decide a tie unlike eq. (12).
        merged = bool(0.5 * (J12 - apart) <= 0.0)
        in_p1 = np.isin(np.array(sol12.nodes), p1.key)
        own1 = float(sol12.node_cost[in_p1].sum()) + 0.5 * chi12
        own2 = float(sol12.node_cost[~in_p1].sum()) + 0.5 * chi12
        return BargainingEvent(
            **common,  # type: ignore[arg-type]
            merged=merged,
            phi1=phi1,
            phi2=phi2,
            side_payment1=phi1 - own1,
            side_payment2=phi2 - own2,
        )
    raise ValueError(f"unknown bargaining rule {rule!r}; allowed: 'coo', 'cir'")


def pair_players(
    structure: Sequence[Coalition],
    links: Sequence[Link],
    pairing: str,
    *,
    rng: np.random.Generator | None = None,
    x: NDArray[np.float64] | None = None,
    setpoint: float = 0.0,
) -> list[tuple[Coalition, Coalition, Link]]:
    """Pair the players for one bargaining instant (Sec. III).

    Each player is in at most one pair, and only players joined by a network
    link are paired. The candidate links are visited in an order set by
    ``pairing`` and accepted greedily, which gives a maximal matching:

    * ``'random'``: uniformly shuffled (needs ``rng``);
    * ``'sequential'``: in the network's link order;
    * ``'imbalance'``: largest difference of mean deviation from the set-point
      first (needs ``x``): in a flow network the benefit of cooperating comes
      from moving water from a full player to an empty one.

    Returns
    -------
    list of (p1, p2, link)
        ``p1`` is the player holding the smaller node; ``link`` the network link
        over which the pair would connect.

    """
    candidates = player_links(structure, links)
    if pairing == "random":
        if rng is None:
            raise ValueError("random pairing needs an rng")
        order = list(rng.permutation(len(candidates)))
    elif pairing == "sequential":
        order = list(range(len(candidates)))
    elif pairing == "imbalance":
        if x is None:
            raise ValueError("imbalance pairing needs the state x")
        dev = [float(np.mean(x[list(p.nodes)]) - setpoint) for p in structure]
        gap = [abs(dev[a] - dev[b]) for a, b, _ in candidates]
        order = sorted(range(len(candidates)), key=lambda k: (-round(gap[k], 12), k))
    else:
        raise ValueError(f"unknown pairing {pairing!r}; allowed: {', '.join(PAIRINGS)}")
    used: set[int] = set()
    pairs = []
    for k in order:
        a, b, link = candidates[k]
        if a in used or b in used:
            continue
        used.update((a, b))
        pairs.append((structure[a], structure[b], link))
    return pairs
