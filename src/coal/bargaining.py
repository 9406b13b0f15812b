"""Bargaining between pairs of players: cooperation costs, COO and CIR (Sec. III, IV).

At a bargaining instant the players are paired; each pair compares the
optimal costs of acting apart, ``J1*`` and ``J2*``, with the cost of the
merger, ``J12*``. Every cost includes its cooperation cost chi:

* index (a): ``chi12 = (|P1| + |P2|)^2``;
* index (b): ``chi12 = n_l1 + n_l2 + 1`` enabled links.

COO merges iff eq. (12) holds; CIR splits ``J12*`` with the two-player
Shapley value, eq. (13), and merges iff both players gain, eq. (14).

Both the bargaining criterion and the pairing rule are pluggable: a
researcher registers a new one with :func:`register_criterion` or
:func:`register_pairing` (or passes it straight to the controller), and the
closed loop uses it without any change.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from coal.coalitions import Coalition, Link, player_links
from coal.scheme import COST_INDICES, CostIndex

if TYPE_CHECKING:  # only a type: reading results must not load the controllers
    from coal.mpc import MPCSolution

__all__ = [
    "COST_INDICES",
    "CRITERIA",
    "IMBALANCE_RESOLUTION",
    "PAIRINGS",
    "BargainingEvent",
    "Criterion",
    "PairingRule",
    "bargain",
    "chi_merger",
    "chi_standing",
    "pair_players",
    "register_criterion",
    "register_pairing",
    "shapley",
]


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


class Criterion(Protocol):
    """A bargaining criterion: decides whether ``p1`` and ``p2`` merge.

    It receives the pair, the link over which they would connect, the three
    optimal plans (``P1``, ``P2``, ``P1 u P2``) and the three cooperation costs,
    and returns the :class:`BargainingEvent` that records its decision.
    """

    def __call__(
        self,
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
        """Return the event recording whether the pair merges."""
        ...


#: Bargaining criteria by name; COO and CIR are built in.
CRITERIA: dict[str, Criterion] = {}


def register_criterion(name: str) -> Callable[[Criterion], Criterion]:
    """Register a bargaining criterion under ``name`` (a decorator)."""

    def add(fn: Criterion) -> Criterion:
        CRITERIA[name] = fn
        return fn

    return add


def _costs(
    sol1: MPCSolution, sol2: MPCSolution, sol12: MPCSolution, chi1: float, chi2: float, chi12: float
) -> tuple[float, float, float]:
    # eq. (9) for i = 1, 2 and eq. (5) for the merger: every J* includes its chi
    return chi1 + sol1.cost, chi2 + sol2.cost, chi12 + sol12.cost


@register_criterion("coo")
def coo(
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
    """COO, eq. (12): form the coalition iff ``J12* <= J1* + J2*``."""
    J1, J2, J12 = _costs(sol1, sol2, sol12, chi1, chi2, chi12)
    return BargainingEvent(
        step, "coo", p1.key, p2.key, link, J1, J2, J12, chi1, chi2, chi12,
        merged=bool(J12 <= J1 + J2),
    )  # fmt: skip


@register_criterion("cir")
def cir(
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
    """CIR, eq. (13)-(14): split ``J12*`` by the Shapley value; merge iff both gain."""
    J1, J2, J12 = _costs(sol1, sol2, sol12, chi1, chi2, chi12)
    phi1, phi2 = shapley(J1, J2, J12)
    # eq. (14): phi_i <= J_i for both. phi_i - J_i = (J12 - J1 - J2) / 2 exactly, so test
    # that: comparing the rounded phi_i with J_i could decide a tie unlike eq. (12).
    merged = bool(0.5 * (J12 - (J1 + J2)) <= 0.0)
    in_p1 = np.isin(np.array(sol12.nodes), p1.key)
    own1 = float(sol12.node_cost[in_p1].sum()) + 0.5 * chi12
    own2 = float(sol12.node_cost[~in_p1].sum()) + 0.5 * chi12
    return BargainingEvent(
        step, "cir", p1.key, p2.key, link, J1, J2, J12, chi1, chi2, chi12,
        merged=merged, phi1=phi1, phi2=phi2,
        side_payment1=phi1 - own1, side_payment2=phi2 - own2,
    )  # fmt: skip


def bargain(
    rule: str,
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
    """Decide whether ``p1`` and ``p2`` merge by the registered criterion ``rule``."""
    criterion = CRITERIA.get(rule)
    if criterion is None:
        raise ValueError(f"unknown bargaining rule {rule!r}; allowed: {', '.join(CRITERIA)}")
    return criterion(step, p1, p2, link, sol1, sol2, sol12, chi1, chi2, chi12)


@dataclass(frozen=True)
class PairingContext:
    """What a pairing rule may look at: the state, the set-point and the run's generator."""

    x: NDArray[np.float64] | None
    setpoint: float
    rng: np.random.Generator | None


class PairingRule(Protocol):
    """A pairing rule: the order in which candidate pairs are considered.

    ``candidates[k] = (a, b, link)`` joins players ``structure[a]`` and
    ``structure[b]``; the rule returns candidate indices, best first. Pairs are
    then accepted greedily, so every rule gives a maximal matching.
    """

    def __call__(
        self,
        structure: Sequence[Coalition],
        candidates: Sequence[tuple[int, int, Link]],
        context: PairingContext,
    ) -> Sequence[int]:
        """Return candidate indices, best first."""
        ...


#: Pairing rules by name; ``random``, ``imbalance`` and ``sequential`` are built in.
PAIRINGS: dict[str, PairingRule] = {}


def register_pairing(name: str) -> Callable[[PairingRule], PairingRule]:
    """Register a pairing rule under ``name`` (a decorator)."""

    def add(fn: PairingRule) -> PairingRule:
        PAIRINGS[name] = fn
        return fn

    return add


@register_pairing("random")
def _random(
    structure: Sequence[Coalition],
    candidates: Sequence[tuple[int, int, Link]],
    context: PairingContext,
) -> Sequence[int]:
    """Uniformly shuffled."""
    if context.rng is None:
        raise ValueError("random pairing needs an rng")
    return [int(k) for k in context.rng.permutation(len(candidates))]


@register_pairing("sequential")
def _sequential(
    structure: Sequence[Coalition],
    candidates: Sequence[tuple[int, int, Link]],
    context: PairingContext,
) -> Sequence[int]:
    """In the network's link order."""
    return list(range(len(candidates)))


#: The unit (of state) in which imbalance gaps are compared; equal ones go in link order. The
#: grid's exact ties (two pairs each a quarter off) come out of the QPs a few 1e-12 apart,
#: in an order that depends on the solver's path; 1e-6 is 1000 times the polish's KKT
#: tolerance, and 4e-6 of a quarter, so no real imbalance is merged with another.
IMBALANCE_RESOLUTION = 1e-6


@register_pairing("imbalance")
def _imbalance(
    structure: Sequence[Coalition],
    candidates: Sequence[tuple[int, int, Link]],
    context: PairingContext,
) -> Sequence[int]:
    """Largest difference of mean deviation from the set-point first.

    In a flow network the benefit of cooperating comes from moving water from a
    full player to an empty one. Gaps are compared in units of
    :data:`IMBALANCE_RESOLUTION`; equal ones go in link order.
    """
    if context.x is None:
        raise ValueError("imbalance pairing needs the state x")
    x = context.x
    dev = [float(np.mean(x[list(p.nodes)]) - context.setpoint) for p in structure]
    level = [round(abs(dev[a] - dev[b]) / IMBALANCE_RESOLUTION) for a, b, _ in candidates]
    return sorted(range(len(candidates)), key=lambda k: (-level[k], k))


def pair_players(
    structure: Sequence[Coalition],
    links: Sequence[Link],
    pairing: str | PairingRule,
    *,
    rng: np.random.Generator | None = None,
    x: NDArray[np.float64] | None = None,
    setpoint: float = 0.0,
) -> list[tuple[Coalition, Coalition, Link]]:
    """Pair the players for one bargaining instant (Sec. III).

    Each player is in at most one pair, and only players joined by a network
    link are paired. The candidate links are visited in an order set by
    ``pairing`` (a registered name or a :class:`PairingRule`) and accepted
    greedily, which gives a maximal matching. Built in:

    * ``'random'``: uniformly shuffled (needs ``rng``);
    * ``'sequential'``: in the network's link order;
    * ``'imbalance'``: largest difference of mean deviation from the set-point
      first (needs ``x``).

    Returns
    -------
    list of (p1, p2, link)
        ``p1`` is the player holding the smaller node; ``link`` the network link
        over which the pair would connect.

    """
    candidates = player_links(structure, links)
    if isinstance(pairing, str):
        rule = PAIRINGS.get(pairing)
        if rule is None:
            raise ValueError(f"unknown pairing {pairing!r}; allowed: {', '.join(PAIRINGS)}")
    else:
        rule = pairing
    order = rule(structure, candidates, PairingContext(x=x, setpoint=setpoint, rng=rng))
    used: set[int] = set()
    pairs = []
    for k in order:
        a, b, link = candidates[k]
        if a in used or b in used:
            continue
        used.update((a, b))
        pairs.append((structure[a], structure[b], link))
    return pairs
