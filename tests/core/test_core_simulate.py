"""The closed loop: DEC, CEN, COO and CIR runs against theory (Sec. III-V)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coal import Config, ConfigError, SimulationResult, load_config, simulate
from coal.coalitions import Coalition, spanning_tree
from coal.config import load_schema
from coal.mpc import MPCSolution, PlayerMPC
from coal.network import FlowNetwork
from coal.simulate import ControllerBank, network_from_config
from conftest import small_config

Run = Callable[[Config, str, str | None], SimulationResult]


# -- invariants every result must satisfy ------------------------------------------------------


def _groups(r: SimulationResult, k: int) -> dict[int, frozenset[int]]:
    labels = r.players[k]
    return {int(g): frozenset(np.flatnonzero(labels == g).tolist()) for g in np.unique(labels)}


def _connected(nodes: frozenset[int], links: list[tuple[int, int]]) -> bool:
    seen, todo = {min(nodes)}, [min(nodes)]
    while todo:
        i = todo.pop()
        for a, b in links:
            for u, v in ((a, b), (b, a)):
                if u == i and v not in seen:
                    seen.add(v)
                    todo.append(v)
    return seen == set(nodes)


def check_result(
    r: SimulationResult, config: Config, net: FlowNetwork, initial: tuple[Coalition, ...] = ()
) -> None:
    """Bookkeeping, structure and bargaining invariants of one closed-loop record.

    ``initial`` is the structure the run was started from, if not singletons.
    """
    c, M, T = config, net.n_nodes, config.steps
    assert r.states.shape == (T + 1, M) and r.inputs.shape == (T, net.n_flows)
    np.testing.assert_array_equal(r.states[0], np.full(M, c.initial_state))
    # The true plant applied every first move, eq. (15); inputs stay feasible, eq. (4).
    for k in range(T):
        np.testing.assert_allclose(r.states[k + 1], net.step(r.states[k], r.inputs[k]), atol=1e-12)
    # Bounds hold to rounding of the polish's KKT solve, relative to the largest flow.
    tol = 1e-10 * (1.0 + np.abs(r.inputs).max(initial=0.0))
    assert r.inputs.min(initial=0.0) >= -tol
    assert np.all(r.inputs <= net.upper + tol)
    # eq. (16): stage cost per node and step; its sum is the accumulated cost.
    own_u = np.stack([np.bincount(net.owner, weights=u**2, minlength=M) for u in r.inputs])
    stage = c.state_weight * (r.states[:-1] - c.setpoint) ** 2 + c.input_weight * own_u
    np.testing.assert_allclose(r.stage_cost, stage, rtol=1e-12, atol=1e-15)
    assert r.accumulated_cost == pytest.approx(stage.sum(), rel=1e-12)
    assert r.accumulated_cost_with_chi == pytest.approx(
        r.accumulated_cost + r.coop_cost.sum(), rel=1e-12
    )
    network_links = set(net.links)
    if r.scheme.rule in ("cen", "dec"):  # fixed structures that pay no cooperation cost
        labels = np.zeros(M) if r.scheme.rule == "cen" else np.arange(M)
        assert np.all(r.players == labels) and not r.events and r.scheme.cost is None
        assert all(not step for step in r.links) and np.all(r.coop_cost == 0.0)
        return
    for k in range(T):
        groups = _groups(r, k)
        assert sorted(i for g in groups.values() for i in g) == list(range(M))  # a partition
        enabled = r.links[k]
        assert len(set(enabled)) == len(enabled) and set(enabled) <= network_links
        chi_paid = {"a": 0.0, "b": 0.0}
        for label, nodes in groups.items():
            assert label == min(nodes)
            inside = [link for link in enabled if link[0] in nodes]
            assert all(link[1] in nodes for link in inside), "a link crosses two players"
            assert len(inside) == len(nodes) - 1 and _connected(nodes, inside)
            if len(nodes) > 1:
                chi_paid["a"] += len(nodes) ** 2
                chi_paid["b"] += len(inside)
        if c.standing_chi == "index":
            # every coalition pays its internal chi each step; index (b): the enabled links
            assert r.coop_cost[k] == chi_paid[str(r.scheme.cost)]
        else:
            # 'zero': a merger pays its whole chi12 once, at the step it forms
            formed = [e.chi12 for e in r.events if e.step == k and e.merged]
            assert r.coop_cost[k] == pytest.approx(sum(formed), rel=1e-15, abs=0.0)
    for e in r.events:
        assert e.step % c.bargaining_period == 0 and e.rule == r.scheme.rule
        n1, n2 = len(e.p1), len(e.p2)
        i, j = e.link
        assert e.link in network_links and (i in e.p1) != (j in e.p1)
        assert (i in e.p2) != (j in e.p2)
        if r.scheme.cost == "b":
            assert e.chi12 == n1 + n2 - 1  # n_l1 + n_l2 + 1 with n_l = |P| - 1
        else:
            assert e.chi12 == (n1 + n2) ** 2
        if c.standing_chi == "zero":
            assert e.chi1 == e.chi2 == 0.0
        if e.rule == "coo":
            assert e.merged == (e.J12 <= e.J1 + e.J2)  # eq. (12)
        else:
            assert e.phi1 is not None and e.phi2 is not None
            assert e.phi1 + e.phi2 == pytest.approx(e.J12, rel=1e-12)  # efficiency of eq. (13)
            assert e.merged == (e.phi1 <= e.J1 and e.phi2 <= e.J2)  # eq. (14)
        union = frozenset(e.p1) | frozenset(e.p2)
        now = _groups(r, e.step)
        if e.merged:
            assert union in now.values()
            if r.scheme.cost == "b":  # the merger pays for exactly the links it has enabled
                assert sum(1 for a, _ in r.links[e.step] if a in union) == e.chi12
        else:
            assert union not in now.values()
    # each player bargains at most once per instant
    for k in {e.step for e in r.events}:
        members = [frozenset(p) for e in r.events if e.step == k for p in (e.p1, e.p2)]
        assert len(members) == len(set(members))
        assert sum(len(p) for p in members) == len(frozenset().union(*members))
    # a coalition lives at most coalition_lifetime steps after its last merger
    for k in range(T):
        for nodes in _groups(r, k).values():
            if len(nodes) > 1:
                formed = [
                    e.step
                    for e in r.events
                    if e.merged and frozenset(e.p1) | frozenset(e.p2) == nodes and e.step <= k
                ] + [p.formed_at for p in initial if p.nodes == nodes and p.formed_at is not None]
                assert formed and k - max(formed) < c.coalition_lifetime


# -- DEC and the polish ------------------------------------------------------------------------


def test_dec_only_the_top_left_node_reaches_the_setpoint(paper_config: Config, run: Run) -> None:
    """Sec. V: without communication only the node with the pump reaches x-bar = 0.5."""
    r = run(paper_config, "dec", None)
    assert paper_config.grid_size == 4 and paper_config.steps == 50
    assert abs(r.states[-1, 0] - paper_config.setpoint) < 1e-6
    # The other 15 nodes never open an outflow: they stay at 0.25 to 1e-9 (the polish).
    assert np.abs(r.states[:, 1:] - paper_config.initial_state).max() <= 1e-9
    pump = r.flow_labels.index("u(src->0)")
    assert np.abs(np.delete(r.inputs, pump, axis=1)).max() <= 1e-12
    assert r.solver["polish_rejected"] == 0  # every applied plan was the polished one
    check_result(r, paper_config, network_from_config(paper_config))


def test_dec_without_polish_leaks(paper_config: Config, run: Run) -> None:
    """The 1e-9 bound above has teeth: an unpolished interior point leaks water."""
    r = run(paper_config.replace(polish=False), "dec", None)
    assert np.abs(r.states[:, 1:] - paper_config.initial_state).max() > 1e-6


# -- CEN, the grand coalition, CIR -------------------------------------------------------------


@pytest.mark.parametrize("standing", ["index", "zero"])
@pytest.mark.parametrize("rule", ["coo", "cir"])
@pytest.mark.parametrize("cost", ["a", "b"])
def test_forced_grand_coalition_equals_cen(rule: str, cost: str, standing: str, run: Run) -> None:
    config = small_config(coalition_lifetime=100, standing_chi=standing)
    assert config.coalition_lifetime > config.steps
    net = network_from_config(config)
    M = net.n_nodes
    grand = Coalition(frozenset(range(M)), links=spanning_tree(range(M), net.links), formed_at=0)
    r = simulate(config, rule, cost, initial_structure=(grand,))
    cen = run(config, "cen", None)
    np.testing.assert_allclose(r.states, cen.states, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.inputs, cen.inputs, rtol=0, atol=1e-12)
    assert r.accumulated_cost == pytest.approx(cen.accumulated_cost, rel=1e-12)
    assert not r.events  # a single player has nobody to bargain with
    assert np.all(r.players == 0)
    # 'index': the standing grand coalition pays its internal chi every step; 'zero': no
    # merger ever happens, so nothing is paid
    chi = (M - 1 if cost == "b" else M**2) if standing == "index" else 0
    np.testing.assert_array_equal(r.coop_cost, np.full(config.steps, float(chi)))
    check_result(r, config, net, initial=(grand,))


def test_grand_coalition_dissolves_after_its_lifetime() -> None:
    config = small_config(coalition_lifetime=5)
    net = network_from_config(config)
    grand = Coalition(frozenset(range(9)), links=spanning_tree(range(9), net.links), formed_at=0)
    r = simulate(config, "coo", "b", initial_structure=(grand,))
    assert np.all(r.players[:5] == 0)
    # at step 5 it split into singletons; one bargaining round merges pairs at most
    assert max(len(g) for g in _groups(r, 5).values()) <= 2


@pytest.mark.parametrize("pairing", ["random", "imbalance", "sequential"])
@pytest.mark.parametrize("cost", ["a", "b"])
def test_cir_reproduces_the_coo_trajectory(pairing: str, cost: str, run: Run) -> None:
    """The footnote of Sec. V: CIR only redistributes the cost a posteriori."""
    config = small_config(pairing=pairing)
    coo, cir = run(config, "coo", cost), run(config, "cir", cost)
    np.testing.assert_array_equal(cir.states, coo.states)
    np.testing.assert_array_equal(cir.inputs, coo.inputs)
    np.testing.assert_array_equal(cir.players, coo.players)
    assert cir.links == coo.links
    assert [e.merged for e in cir.events] == [e.merged for e in coo.events]
    assert [(e.step, e.p1, e.p2, e.J1, e.J2, e.J12) for e in cir.events] == [
        (e.step, e.p1, e.p2, e.J1, e.J2, e.J12) for e in coo.events
    ]
    # The comparison has teeth: coalitions are both formed and refused.
    merged = [e.merged for e in coo.events]
    assert any(merged) and not all(merged)
    net = network_from_config(config)
    check_result(coo, config, net)
    check_result(cir, config, net)


def test_cost_indices_change_the_outcome(small: Config, run: Run) -> None:
    """With q = 30 index (a) refuses mergers that index (b) accepts."""
    a, b = run(small, "coo", "a"), run(small, "coo", "b")
    assert sum(e.merged for e in a.events) < sum(e.merged for e in b.events)
    assert b.accumulated_cost < a.accumulated_cost


# -- grid sizes --------------------------------------------------------------------------------


def _grid(G: int) -> Config:
    # Unbounded pump so CEN can fill any grid within the run; horizon 8 over 30 steps.
    return load_config(
        overrides={"grid_size": G, "steps": 30, "horizon": 8, "source_max": None, "seed": 1}
    )


@pytest.mark.parametrize("G", [3, 5])
def test_schemes_behave_alike_on_any_grid(G: int, run: Run) -> None:
    config = _grid(G)
    net = network_from_config(config)
    q = config.state_weight
    cen, dec = run(config, "cen", None), run(config, "dec", None)
    coo_a, coo_b = run(config, "coo", "a"), run(config, "coo", "b")
    # DEC: only the top-left node moves; the rest pay q (0.25)^2 at every step.
    assert abs(dec.states[-1, 0] - 0.5) < 1e-6
    assert np.abs(dec.states[:, 1:] - 0.25).max() <= 1e-9
    np.testing.assert_allclose(dec.stage_cost[:, 1:], q * 0.0625, rtol=1e-12)
    # CEN reaches the set-point everywhere.
    assert np.abs(cen.states[-1] - 0.5).max() < 1e-6
    # COO lies between the two bounds (Sec. V, Table I).
    for coo in (coo_a, coo_b):
        assert cen.accumulated_cost <= coo.accumulated_cost <= dec.accumulated_cost
        assert coo.accumulated_cost < dec.accumulated_cost
        check_result(coo, config, net)
    check_result(cen, config, net)
    check_result(dec, config, net)


def test_costs_scale_with_the_grid(run: Run) -> None:
    small_grid, large_grid = _grid(3), _grid(5)
    dec3, dec5 = run(small_grid, "dec", None), run(large_grid, "dec", None)
    # Node 0's DEC problem does not depend on G: the same trajectory and cost.
    np.testing.assert_allclose(dec5.states[:, 0], dec3.states[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(dec5.stage_cost[:, 0], dec3.stage_cost[:, 0], rtol=1e-12)
    # ... so DEC's cost grows by exactly q (0.25)^2 T per extra stuck node.
    T, q = small_grid.steps, small_grid.state_weight
    assert dec5.accumulated_cost - dec3.accumulated_cost == pytest.approx(
        (25 - 9) * T * q * 0.0625, rel=1e-12
    )
    cen3, cen5 = run(small_grid, "cen", None), run(large_grid, "cen", None)
    # CEN pays at least the initial deficit, and a larger grid costs more.
    assert cen3.accumulated_cost >= 9 * q * 0.0625
    assert cen5.accumulated_cost >= 25 * q * 0.0625
    assert cen3.accumulated_cost < cen5.accumulated_cost


# -- random experiments ------------------------------------------------------------------------

experiments = st.fixed_dictionaries(
    {
        "grid_size": st.integers(2, 4),
        "horizon": st.integers(1, 4),
        "steps": st.integers(1, 6),
        "initial_state": st.floats(0.0, 1.0),
        "setpoint": st.floats(0.0, 1.0),
        "state_weight": st.sampled_from([1.0, 30.0, 300.0, 1000.0]),
        "input_weight": st.floats(0.1, 10.0),
        "sampling_time": st.floats(0.3, 2.0),
        "source_max": st.one_of(st.none(), st.floats(0.05, 1.0)),
        "input_max": st.one_of(st.none(), st.floats(0.05, 1.0)),
        "coalition_lifetime": st.integers(1, 5),
        "bargaining_period": st.integers(1, 3),
        "pairing": st.sampled_from(["random", "imbalance", "sequential"]),
        "seed": st.integers(0, 1000),
        "standing_chi": st.sampled_from(["index", "zero"]),
    }
)


@settings(max_examples=40)
@given(values=experiments, rule=st.sampled_from(["coo", "cir"]), cost=st.sampled_from(["a", "b"]))
def test_random_experiments_keep_every_invariant(
    values: dict[str, object], rule: str, cost: str
) -> None:
    config = load_config(overrides=values)
    r = simulate(config, rule, cost)
    check_result(r, config, network_from_config(config))


@settings(max_examples=15)
@given(values=experiments, cost=st.sampled_from(["a", "b"]))
def test_random_cir_runs_reproduce_coo(values: dict[str, object], cost: str) -> None:
    config = load_config(overrides=values)
    bank = ControllerBank(network_from_config(config), config)
    coo = simulate(config, "coo", cost, bank=bank)
    cir = simulate(config, "cir", cost, bank=bank)
    np.testing.assert_array_equal(cir.states, coo.states)
    assert [e.merged for e in cir.events] == [e.merged for e in coo.events]


# -- the result record -------------------------------------------------------------------------


def _assert_same(a: SimulationResult, b: SimulationResult) -> None:
    for name in ("states", "inputs", "stage_cost", "coop_cost", "players"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    for name in (
        "scheme",
        "network",
        "config",
        "flow_labels",
        "links",
        "events",
        "accumulated_cost",
        "accumulated_cost_with_chi",
        "solver",
        "version",
    ):
        assert getattr(a, name) == getattr(b, name), name


@pytest.mark.parametrize(("scheme", "cost"), [("dec", None), ("coo", "b"), ("cir", "a")])
def test_json_round_trip_is_lossless(
    scheme: str, cost: str | None, small: Config, run: Run, tmp_path: Path
) -> None:
    r = run(small, scheme, cost)
    path = tmp_path / "r.json"
    r.to_json(path)
    back = SimulationResult.from_json(path)
    _assert_same(r, back)
    assert back.label == r.label and back.table_cost == r.table_cost
    # The JSON holds the full resolved config: it rebuilds the same Config.
    raw = json.loads(path.read_text())
    assert set(raw["config"]) == set(load_schema()["properties"])
    assert load_config(overrides=raw["config"]) == small
    # Writing the loaded record again gives the same bytes.
    again = tmp_path / "again.json"
    back.to_json(again)
    assert again.read_bytes() == path.read_bytes()
    if scheme == "cir":
        assert any(e.phi1 is not None for e in back.events)
    assert {p.name for p in tmp_path.iterdir()} == {"r.json", "again.json"}  # no temp files


def test_result_of_another_format_is_refused(small: Config, run: Run) -> None:
    d = run(small, "dec", None).to_dict()
    d["format_version"] = 0
    with pytest.raises(ValueError, match="format_version"):
        SimulationResult.from_dict(d)


def test_runs_are_deterministic(small: Config) -> None:
    a = simulate(small, "coo", "b")
    b = simulate(small, "coo", "b")
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())


def test_bargaining_period_and_lifetime() -> None:
    """Bargaining only at step 0: every coalition is gone at step coalition_lifetime."""
    config = small_config(bargaining_period=100, coalition_lifetime=3, steps=6)
    r = simulate(config, "coo", "b")
    assert {e.step for e in r.events} == {0} and any(e.merged for e in r.events)
    for k in range(3):
        np.testing.assert_array_equal(r.players[k], r.players[0])
    assert np.all(r.players[3:] == np.arange(9))
    assert np.all(r.coop_cost[3:] == 0.0)


def test_bank_reuse_gives_the_same_result(small: Config, run: Run) -> None:
    bank = ControllerBank(network_from_config(small), small)
    first = simulate(small, "coo", "a", bank=bank)
    compiled = bank.n_compilations
    second = simulate(small.replace(seed=small.seed), "coo", "a", bank=bank)
    assert bank.n_compilations == compiled  # nothing compiled twice
    np.testing.assert_array_equal(first.states, second.states)
    np.testing.assert_array_equal(first.states, run(small, "coo", "a").states)
    with pytest.raises(ValueError, match="bank"):
        simulate(small.replace(horizon=3), "coo", "a", bank=bank)


@pytest.mark.parametrize(
    ("scheme", "cost", "match"),
    [("xyz", None, "scheme 'xyz'"), ("coo", None, "cost None"), ("cen", "a", "cost 'a'")],
)
def test_simulate_refuses_bad_scheme_or_cost(
    small: Config, scheme: str, cost: str | None, match: str
) -> None:
    with pytest.raises(ConfigError, match=match):
        simulate(small, scheme, cost)


@pytest.mark.parametrize(("rule", "cost"), [("coo", "b"), ("cir", "a")])
def test_plant_applies_each_players_first_move(
    rule: str, cost: str, small: Config, run: Run
) -> None:
    """Receding horizon, replayed with fresh controllers: u(k) is every player's u*(0), and
    each bargaining event's J* are eq. (9) for P1, P2 and P1 u P2 at x(k)."""
    r = run(small, rule, cost)
    net = network_from_config(small)
    mpcs: dict[tuple[int, ...], PlayerMPC] = {}

    def plan(nodes: frozenset[int] | tuple[int, ...], k: int) -> MPCSolution:
        key = tuple(sorted(nodes))
        if key not in mpcs:
            mpcs[key] = PlayerMPC(
                net, key, small.horizon, small.state_weight, small.input_weight, small.setpoint
            )
        return mpcs[key].solve(r.states[k][list(key)])

    for k in range(small.steps):
        for nodes in _groups(r, k).values():
            sol = plan(nodes, k)
            np.testing.assert_allclose(r.inputs[k, sol.flows], sol.first_move, rtol=0, atol=1e-9)
    for e in r.events:
        J1 = plan(e.p1, e.step).cost + e.chi1
        J2 = plan(e.p2, e.step).cost + e.chi2
        J12 = plan(e.p1 + e.p2, e.step).cost + e.chi12
        assert (e.J1, e.J2, e.J12) == pytest.approx((J1, J2, J12), rel=1e-9)
