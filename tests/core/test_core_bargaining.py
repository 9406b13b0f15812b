"""Coalitions, cooperation costs, the Shapley split and the COO / CIR rules (Sec. III-IV)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from coal.bargaining import (
    IMBALANCE_RESOLUTION,
    bargain,
    chi_merger,
    chi_standing,
    pair_players,
    shapley,
)
from coal.coalitions import (
    Coalition,
    Structure,
    dissolve_expired,
    merge,
    player_links,
    singletons,
    spanning_tree,
)
from coal.mpc import MPCSolution, PlayerMPC
from coal.network import FlowNetwork, grid_network

# -- helpers -----------------------------------------------------------------------------------


def is_connected(nodes: frozenset[int], links: frozenset[tuple[int, int]]) -> bool:
    """Whether ``links`` connect all of ``nodes`` (depth-first search)."""
    start = min(nodes)
    seen, todo = {start}, [start]
    while todo:
        i = todo.pop()
        for a, b in links:
            for u, v in ((a, b), (b, a)):
                if u == i and v not in seen:
                    seen.add(v)
                    todo.append(v)
    return seen == set(nodes)


def check_structure(structure: Structure, net: FlowNetwork) -> None:
    """Players partition the nodes; each is connected by |P| - 1 enabled network links."""
    all_nodes = [i for p in structure for i in p.nodes]
    assert sorted(all_nodes) == list(range(net.n_nodes)), "players do not partition the nodes"
    network_links = set(net.links)
    for p in structure:
        assert p.links <= network_links
        assert all(i in p.nodes and j in p.nodes for i, j in p.links)
        assert p.n_links == p.size - 1
        assert is_connected(p.nodes, p.links)
        assert (p.formed_at is None) == (p.size == 1)


@st.composite
def structures(draw: st.DrawFn, max_grid: int = 4) -> tuple[FlowNetwork, Structure, int]:
    """A grid and a structure reached by random mergers and dissolutions."""
    G = draw(st.integers(2, max_grid))
    net = grid_network(G)
    structure = singletons(net.n_nodes)
    lifetime = draw(st.integers(1, 6))
    step = 0
    for _ in range(draw(st.integers(0, 3 * G * G))):
        step += draw(st.integers(0, 2))
        structure = dissolve_expired(structure, step, lifetime)
        check_structure(structure, net)
        candidates = player_links(structure, net.links)
        if not candidates:
            break
        a, b, link = candidates[draw(st.integers(0, len(candidates) - 1))]
        p1, p2 = structure[a], structure[b]
        before = p1.n_links + p2.n_links
        structure = merge(structure, p1, p2, link, step)
        merged = next(p for p in structure if p.nodes == p1.nodes | p2.nodes)
        # index (b) charges exactly the links the merger has enabled: n_l1 + n_l2 + 1
        assert merged.n_links == before + 1 == chi_merger("b", p1, p2)
        assert chi_merger("a", p1, p2) == merged.size**2
        assert merged.formed_at == step
        check_structure(structure, net)
    return net, structure, step


def _solution(nodes: tuple[int, ...], node_cost: np.ndarray) -> MPCSolution:
    return MPCSolution(
        nodes=nodes,
        flows=np.zeros(0, dtype=np.int64),
        x=np.zeros((len(nodes), 2)),
        u=np.zeros((0, 1)),
        cost=float(node_cost.sum()),
        node_cost=node_cost,
        iterations=0,
        polished=True,
    )


# -- coalitions --------------------------------------------------------------------------------


@given(structures())
def test_structures_partition_and_stay_connected(case: tuple[FlowNetwork, Structure, int]) -> None:
    net, structure, _ = case
    check_structure(structure, net)
    assert [min(p.nodes) for p in structure] == sorted(min(p.nodes) for p in structure)


@given(structures(), st.integers(1, 6), st.integers(0, 10))
def test_dissolve_after_exactly_lifetime_steps(
    case: tuple[FlowNetwork, Structure, int], lifetime: int, later: int
) -> None:
    net, structure, step = case
    now = step + later
    out = dissolve_expired(structure, now, lifetime)
    check_structure(out, net)
    for p in structure:
        expired = p.formed_at is not None and now - p.formed_at >= lifetime
        if expired:
            assert all(Coalition(frozenset({i})) in out for i in p.nodes)
        else:
            assert p in out


def test_merge_needs_a_link_between_the_players() -> None:
    s = singletons(4)
    with pytest.raises(ValueError, match="does not join"):
        merge(s, s[0], s[1], (2, 3), step=0)


@given(G=st.integers(2, 5), seed=st.integers(0, 2**31))
def test_spanning_tree(G: int, seed: int) -> None:
    net = grid_network(G)
    rng = np.random.default_rng(seed)
    members = {int(rng.integers(G * G))}
    for _ in range(int(rng.integers(0, G * G))):
        members.add(int(rng.choice(sorted({j for i in members for j in net.neighbours[i]}))))
    tree = spanning_tree(members, net.links)
    assert len(tree) == len(members) - 1 and tree <= set(net.links)
    assert is_connected(frozenset(members), tree)


def test_spanning_tree_refuses_disconnected_nodes() -> None:
    with pytest.raises(ValueError, match="not connected"):
        spanning_tree({0, 8}, grid_network(3).links)


# -- cooperation costs -------------------------------------------------------------------------


def test_cost_indices_of_sec_v() -> None:
    net = grid_network(3)
    a = Coalition(frozenset({0, 1, 2}), spanning_tree({0, 1, 2}, net.links), formed_at=0)
    b = Coalition(frozenset({5}))
    assert chi_merger("a", a, b) == 16.0  # (|P1| + |P2|)^2
    assert chi_merger("b", a, b) == 3.0  # n_l1 + n_l2 + 1
    assert chi_merger("b", b, Coalition(frozenset({4}))) == 1.0
    # eq. (8): chi_i of a standing player, 'index' (the default) or 'zero'
    assert chi_standing("a", a) == 9.0 and chi_standing("b", a) == 2.0
    assert chi_standing("a", b) == chi_standing("b", b) == 0.0  # no internal links
    assert chi_standing("a", a, "zero") == chi_standing("b", a, "zero") == 0.0
    with pytest.raises(ValueError, match="cost index"):
        chi_merger("c", a, b)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="cost index"):
        chi_standing("c", a)  # type: ignore[arg-type]


# -- the Shapley value, eq. (13) ---------------------------------------------------------------

costs = st.floats(min_value=0.0, max_value=1e6, allow_nan=False)
#: Multiples of 1/8 below 2^20: every sum and half of them is exact in binary floating point.
dyadic = st.integers(0, 2**23).map(lambda k: k / 8)


@given(costs, costs, costs)
def test_shapley_efficiency(J1: float, J2: float, J12: float) -> None:
    phi1, phi2 = shapley(J1, J2, J12)
    assert phi1 + phi2 == pytest.approx(J12, rel=1e-12, abs=1e-9)


@given(dyadic, dyadic, dyadic)
def test_shapley_axioms_exact(J1: float, J2: float, J12: float) -> None:
    phi1, phi2 = shapley(J1, J2, J12)
    assert phi1 + phi2 == J12  # efficiency
    assert (phi1, phi2) == (J1 / 2 + (J12 - J2) / 2, J2 / 2 + (J12 - J1) / 2)  # eq. (13)
    assert shapley(J2, J1, J12) == (phi2, phi1)  # anonymity: swapping players swaps shares
    if J1 == J2:
        assert phi1 == phi2  # symmetry
    if J12 == J1 + J2:
        assert (phi1, phi2) == (J1, J2)  # no synergy: each bears its own cost
    # eq. (14): individually rational iff eq. (12) holds (the paper's remark after (14))
    assert (phi1 <= J1 and phi2 <= J2) == (J12 <= J1 + J2)
    # and the surplus J1 + J2 - J12 is shared equally
    assert J1 - phi1 == J2 - phi2 == (J1 + J2 - J12) / 2


@given(
    J1=costs,
    J2=costs,
    J12=costs,
    chi=st.tuples(costs, costs, costs),
    split=st.floats(0.0, 1.0),
)
def test_cir_and_coo_decide_alike(
    J1: float, J2: float, J12: float, chi: tuple[float, float, float], split: float
) -> None:
    p1, p2 = Coalition(frozenset({0})), Coalition(frozenset({1}))
    s1, s2 = _solution((0,), np.array([J1])), _solution((1,), np.array([J2]))
    s12 = _solution((0, 1), np.array([split * J12, (1 - split) * J12]))
    coo = bargain("coo", 3, p1, p2, (0, 1), s1, s2, s12, *chi)
    cir = bargain("cir", 3, p1, p2, (0, 1), s1, s2, s12, *chi)
    assert cir.merged == coo.merged
    # eq. (8) and (5): the J* include their chi
    assert (coo.J1, coo.J2, coo.J12) == (chi[0] + s1.cost, chi[1] + s2.cost, chi[2] + s12.cost)
    assert coo.merged == (coo.J12 <= coo.J1 + coo.J2)  # eq. (12)
    assert coo.phi1 is None and cir.phi1 is not None and cir.phi2 is not None
    assert (cir.phi1, cir.phi2) == shapley(cir.J1, cir.J2, cir.J12)
    assert cir.phi1 + cir.phi2 == pytest.approx(cir.J12, rel=1e-12, abs=1e-9)
    # side payments move money between the two players only
    assert cir.side_payment1 is not None and cir.side_payment2 is not None
    scale = 1.0 + abs(cir.J12)
    assert abs(cir.side_payment1 + cir.side_payment2) <= 1e-9 * scale


@pytest.mark.parametrize(
    ("J1", "J2"), [(409.73523936194687, 165.27635528529095), (8158.535541215321, 27.38500170148095)]
)
def test_cir_and_coo_decide_alike_at_a_tie(J1: float, J2: float) -> None:
    p1, p2 = Coalition(frozenset({0})), Coalition(frozenset({1}))
    J12 = J1 + J2
    s1, s2 = _solution((0,), np.array([J1])), _solution((1,), np.array([J2]))
    s12 = _solution((0, 1), np.array([0.5 * J12, 0.5 * J12]))
    assert s12.cost == s1.cost + s2.cost
    coo = bargain("coo", 0, p1, p2, (0, 1), s1, s2, s12, 0.0, 0.0, 0.0)
    cir = bargain("cir", 0, p1, p2, (0, 1), s1, s2, s12, 0.0, 0.0, 0.0)
    assert coo.merged  # eq. (12) holds with equality
    assert cir.merged == coo.merged


def test_bargain_refuses_unknown_rule() -> None:
    p1, p2 = Coalition(frozenset({0})), Coalition(frozenset({1}))
    s = _solution((0,), np.array([1.0]))
    with pytest.raises(ValueError, match="rule"):
        bargain("xyz", 0, p1, p2, (0, 1), s, s, s, 0.0, 0.0, 1.0)  # type: ignore[arg-type]


# -- pairing -----------------------------------------------------------------------------------


@given(
    structures(),
    st.sampled_from(["random", "sequential", "imbalance"]),
    st.integers(0, 2**31),
)
def test_pairing_is_a_maximal_matching_over_links(
    case: tuple[FlowNetwork, Structure, int], pairing: str, seed: int
) -> None:
    net, structure, _ = case
    x = np.random.default_rng(seed).uniform(0, 1, net.n_nodes)

    def pairs() -> list[tuple[Coalition, Coalition, tuple[int, int]]]:
        rng = np.random.default_rng(seed)
        return pair_players(structure, net.links, pairing, rng=rng, x=x, setpoint=0.5)

    out = pairs()
    used = [p for p1, p2, _ in out for p in (p1, p2)]
    assert len(used) == len(set(used)), "a player is in two pairs"
    assert all(p in structure for p in used)
    for p1, p2, (i, j) in out:
        assert (i, j) in net.links
        assert (i in p1.nodes and j in p2.nodes) or (i in p2.nodes and j in p1.nodes)
        assert min(p1.nodes) < min(p2.nodes)
    # maximal: no two unpaired players are still joined by a link
    free = [k for k, p in enumerate(structure) if p not in used]
    for a, b, _ in player_links(structure, net.links):
        assert not (a in free and b in free)
    assert pairs() == out  # deterministic for a given seed and state


def test_imbalance_pairs_the_largest_gap_first() -> None:
    net = grid_network(2)  # links (0,1), (0,2), (1,3), (2,3)
    x = np.array([0.5, 0.45, 0.1, 0.5])
    out = pair_players(singletons(4), net.links, "imbalance", x=x, setpoint=0.5)
    assert [link for *_, link in out] == [(0, 2), (1, 3)]
    out = pair_players(singletons(4), net.links, "sequential")
    assert [link for *_, link in out] == [(0, 1), (2, 3)]


def test_imbalance_breaks_an_exact_tie_by_link_order_not_by_rounding_noise() -> None:
    # A line 0-1-2 with node 1 at the set-point and the ends a quarter off: the gaps of
    # (0,1) and (1,2) tie, and whichever is visited first takes node 1. A QP returns such
    # states a few 1e-12 apart; the tie must still go to the first link.
    net = FlowNetwork.from_links(3, [(0, 1), (1, 2)], sources=[(0, None)])
    for noise in (0.0, 3e-12, -3e-12, 5e-10):
        x = np.array([0.25, 0.5, 0.75 + noise])
        out = pair_players(singletons(3), net.links, "imbalance", x=x, setpoint=0.5)
        assert [link for *_, link in out] == [(0, 1)], noise
    # a real difference, 100 times the resolution, still orders the pairs
    x = np.array([0.25, 0.5, 0.75 + 100 * IMBALANCE_RESOLUTION])
    out = pair_players(singletons(3), net.links, "imbalance", x=x, setpoint=0.5)
    assert [link for *_, link in out] == [(1, 2)]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.integers(0, 16), min_size=9, max_size=9),
    st.lists(st.floats(-1e-9, 1e-9), min_size=9, max_size=9),
)
def test_imbalance_matching_is_blind_to_solver_noise(levels: list[int], noise: list[float]) -> None:
    # States on the sixteenths (where the grid's ties live), moved by less than the polish's
    # 1e-9: the same pairs in the same order.
    net = grid_network(3)
    x = np.array(levels) / 16.0

    def links(state: np.ndarray) -> list[tuple[int, int]]:
        out = pair_players(singletons(9), net.links, "imbalance", x=state, setpoint=0.5)
        return [link for *_, link in out]

    assert links(x + np.array(noise)) == links(x)


def test_pairing_refuses_unknown_strategy_and_missing_inputs() -> None:
    net = grid_network(2)
    with pytest.raises(ValueError, match="unknown pairing"):
        pair_players(singletons(4), net.links, "greedy")
    with pytest.raises(ValueError, match="rng"):
        pair_players(singletons(4), net.links, "random")
    with pytest.raises(ValueError, match="state"):
        pair_players(singletons(4), net.links, "imbalance")


# -- a merger without coupling gains nothing ---------------------------------------------------


@st.composite
def unlinked_players(draw: st.DrawFn) -> tuple[FlowNetwork, list[int], list[int]]:
    """A grid and two non-empty node sets that share no link."""
    G = draw(st.integers(2, 4))
    net = grid_network(
        G,
        sampling_time=draw(st.floats(0.2, 2.0)),
        input_max=draw(st.one_of(st.none(), st.floats(0.05, 1.0))),
        source_max=draw(st.one_of(st.none(), st.floats(0.05, 1.0))),
    )
    nodes = list(range(net.n_nodes))
    P1 = draw(st.lists(st.sampled_from(nodes), min_size=1, max_size=4, unique=True))
    blocked = set(P1) | {j for i in P1 for j in net.neighbours[i]}
    rest = [i for i in nodes if i not in blocked]
    assume(rest)
    P2 = draw(st.lists(st.sampled_from(rest), min_size=1, max_size=4, unique=True))
    return net, P1, P2


@settings(max_examples=60)
@given(
    case=unlinked_players(),
    seed=st.integers(0, 2**31),
    horizon=st.integers(1, 6),
    q=st.floats(0.1, 1000.0),
    r=st.floats(0.1, 10.0),
    setpoint=st.floats(0.0, 1.0),
)
def test_merger_of_unlinked_players_costs_the_sum(
    case: tuple[FlowNetwork, list[int], list[int]],
    seed: int,
    horizon: int,
    q: float,
    r: float,
    setpoint: float,
) -> None:
    """No shared link: Upsilon^(12) = Upsilon^(21) = 0, eq. (9) separates, J12* = J1* + J2*."""
    net, P1, P2 = case
    x = np.random.default_rng(seed).uniform(0, 1, net.n_nodes)
    sols = []
    for P in (P1, P2, P1 + P2):
        mpc = PlayerMPC(net, set(P), horizon, q, r, setpoint)
        sols.append(mpc.solve(x[sorted(P)]))
    s1, s2, s12 = sols
    assert s12.cost == pytest.approx(s1.cost + s2.cost, rel=1e-9, abs=1e-10)
    # and the merger's plan is the two separate plans side by side
    col = {int(k): c for c, k in enumerate(s12.flows)}
    for s in (s1, s2):
        rows = [col[int(k)] for k in s.flows]
        np.testing.assert_allclose(s12.u[rows], s.u, rtol=0, atol=1e-6)
