"""Invariants behind the fast solve route (issue 5). Timing-free: benchmarks/ measures speed.

* every distinct player costs at most one QP build (direct, or a cvxpy compilation
  counted at cvxpy itself);
* no QP is solved twice in a step, and each step solves exactly the minimum;
* the interior-point route (persistent Clarabel, ``update(b)``, polish) agrees with a fresh
  Clarabel call on the identical QP, with cvxpy's own route, and with itself
  whatever the compiled QP is shared with or what its caches held before;
* the polished point does not depend on the interior-point answer it started from;
* DEC keeps the 15 non-source nodes at 0.25 to 1e-9 over the paper's 50 steps.
"""

from __future__ import annotations

from collections import Counter, OrderedDict
from collections.abc import Callable, Iterator
from typing import Any

import clarabel
import cvxpy as cp
import numpy as np
import pytest

import coal.mpc
import coal.qp
from coal import Config, SimulationResult, simulate
from coal.mpc import PlayerMPC, clarabel_settings
from coal.network import FlowNetwork, grid_network
from coal.simulate import ControllerBank, network_from_config

Run = Callable[[Config, str, str | None], SimulationResult]
WEIGHTS = {"horizon": 6, "state_weight": 300.0, "input_weight": 1.0, "setpoint": 0.5}


@pytest.fixture(scope="module")
def net() -> FlowNetwork:
    """A 4x4 grid with a bounded pump and bounded links (both bound rows present)."""
    return grid_network(4, 1.0, input_max=0.3, source_max=0.1)


def _mpc(net: FlowNetwork, nodes: tuple[int, ...], **kw: Any) -> PlayerMPC:
    """A player on the interior-point route (Clarabel + polish), whose invariants these are;
    ``tests/core/test_activeset.py`` holds the active-set route's."""
    return PlayerMPC(net, nodes, **{**WEIGHTS, "active_set": False, **kw})


def _states(n: int, count: int = 6, seed: int = 5) -> Iterator[np.ndarray]:
    rng = np.random.default_rng(seed)
    yield np.full(n, 0.5)  # at the set-point: the degenerate, leaky case
    yield np.full(n, 0.25)
    for _ in range(count):
        yield rng.uniform(0.0, 1.0, n)


PLAYERS = [(0,), (5,), (15,), (0, 1), (5, 6), (0, 1, 4, 5), tuple(range(8)), tuple(range(16))]


# -- compilations and solves -------------------------------------------------------------------


class CompileCounter:
    """Counts QP builds: ``cvxpy.Problem.get_problem_data`` (cvxpy's compilation) and
    :func:`coal.qp.build_qp` as the MPC calls it."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.calls = 0
        original = cp.Problem.get_problem_data
        build = coal.qp.build_qp

        def counted(problem: cp.Problem, *args: Any, **kwargs: Any) -> Any:
            self.calls += 1
            return original(problem, *args, **kwargs)

        def built(*args: Any, **kwargs: Any) -> Any:
            self.calls += 1
            return build(*args, **kwargs)

        monkeypatch.setattr(cp.Problem, "get_problem_data", counted)
        monkeypatch.setattr(coal.mpc, "build_qp", built)


@pytest.mark.parametrize("backend", ["direct", "cvxpy"])
@pytest.mark.parametrize(("scheme", "cost"), [("dec", None), ("coo", "b"), ("cir", "a")])
def test_each_distinct_player_compiles_at_most_once(
    small: Config, scheme: str, cost: str | None, backend: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    counter = CompileCounter(monkeypatch)
    small = small.replace(qp_backend=backend)
    bank = ControllerBank(network_from_config(small), small)
    r = simulate(small, scheme, cost, bank=bank)
    assert counter.calls == bank.n_compilations == r.solver["compilations"]
    assert r.solver["compilations"] <= r.solver["players"] == len(bank.controllers)
    # the distinct players are exactly the node sets that solved
    solved = {p.key for k in range(small.steps) for p in _players_at(r, k)}
    assert solved <= set(bank.controllers)
    # a second run with other pairings compiles only players it has not met
    before = counter.calls
    new_players = len(bank.controllers)
    simulate(small.replace(seed=small.seed + 1), scheme, cost, bank=bank)
    assert counter.calls - before <= len(bank.controllers) - new_players
    again = counter.calls
    simulate(small.replace(seed=small.seed + 1), scheme, cost, bank=bank)
    assert counter.calls == again == bank.n_compilations  # the same run again: nothing compiles


def test_dec_compiles_one_qp_per_kind_of_node(paper_config: Config, run: Run) -> None:
    """On the 4x4 grid the 16 nodes have 4 kinds of QP: 2, 3 or 4 outflows, plus the pump."""
    r = run(paper_config, "dec", None)
    assert r.solver["players"] == 16
    assert r.solver["compilations"] == 4


class _Player:
    def __init__(self, key: tuple[int, ...]) -> None:
        self.key = key


def _players_at(r: SimulationResult, k: int) -> list[_Player]:
    groups: dict[int, list[int]] = {}
    for node, leader in enumerate(r.players[k]):
        groups.setdefault(int(leader), []).append(node)
    return [_Player(tuple(sorted(g))) for g in groups.values()]


@pytest.mark.parametrize(("scheme", "cost"), [("cen", None), ("dec", None), ("coo", "a")])
def test_no_qp_solved_twice_and_exactly_the_minimum_per_step(
    small: Config, scheme: str, cost: str | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    log: list[tuple[int, tuple[int, ...]]] = []
    step = {"k": -1}
    begin, solve = ControllerBank.begin_step, PlayerMPC.solve

    def begin_step(self: ControllerBank, k: int) -> None:
        step["k"] = k
        begin(self, k)

    def logged(self: PlayerMPC, x0: Any) -> Any:
        log.append((step["k"], self.nodes))
        return solve(self, x0)

    monkeypatch.setattr(ControllerBank, "begin_step", begin_step)
    monkeypatch.setattr(PlayerMPC, "solve", logged)
    r = simulate(small, scheme, cost)
    assert max(Counter(log).values()) == 1  # no (step, player) twice
    per_step = Counter(k for k, _ in log)
    for k in range(small.steps):
        events = [e for e in r.events if e.step == k]
        players_before = len(_players_at(r, k)) + sum(e.merged for e in events)
        assert per_step[k] == players_before + len(events)  # each player once, one merger per pair
    assert r.solver["qp_solves"] == len(log)


# -- the fast route against the references -----------------------------------------------------


@pytest.mark.parametrize("nodes", PLAYERS)
def test_fast_route_agrees_with_direct_clarabel(net: FlowNetwork, nodes: tuple[int, ...]) -> None:
    """Same QP data through a fresh solver: the same interior point to 1e-8, polish alike."""
    fast, raw = _mpc(net, nodes), _mpc(net, nodes, polish=False)
    qp, settings = fast.qp, clarabel_settings()
    polisher = fast._compiled.polisher
    assert polisher is not None
    for x0 in _states(len(nodes)):
        b = qp.b(x0)
        direct = clarabel.DefaultSolver(qp.P, qp.c, qp.A, b, qp.cones, settings).solve()
        assert str(direct.status) == "Solved"
        z = np.asarray(direct.x)
        mine = raw.solve(x0)
        ref = raw._unpack(z, 0, False)
        np.testing.assert_allclose(mine.x, ref.x, rtol=0, atol=1e-8)
        np.testing.assert_allclose(mine.u, ref.u, rtol=0, atol=1e-8)
        zp = polisher.polish(b, np.asarray(direct.s), np.asarray(direct.z))
        assert zp is not None
        polished, ref_p = fast.solve(x0), fast._unpack(zp, 0, True)
        assert polished.polished
        np.testing.assert_allclose(polished.u, ref_p.u, rtol=0, atol=1e-12)
        assert polished.cost == pytest.approx(ref_p.cost, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("nodes", [(0,), (5, 6), (0, 1, 4, 5)])
def test_fast_route_agrees_with_cvxpy_route(net: FlowNetwork, nodes: tuple[int, ...]) -> None:
    """cvxpy's route gives Clarabel's interior point: the same as ours unpolished (1e-8).

    Polished, the cost moves by the interior-point leak only: at most ~1e-5 absolute
    on these QPs (the leak is O(sqrt(tol)) in the flows, O(tol) in the cost), and the
    polished cost is never the higher one.
    """
    fast, raw = _mpc(net, nodes), _mpc(net, nodes, polish=False)
    for x0 in _states(len(nodes), count=3):
        ref, mine = raw.solve_cvxpy(x0), raw.solve(x0)
        np.testing.assert_allclose(mine.u, ref.u, rtol=0, atol=1e-8)
        assert mine.cost == pytest.approx(ref.cost, rel=1e-9, abs=1e-9)
        polished = fast.solve(x0)
        assert polished.cost == pytest.approx(ref.cost, rel=1e-7, abs=1e-5)
        assert polished.cost <= ref.cost + 1e-9 * max(1.0, ref.cost)


def test_b_from_the_parameter_tensor_matches_cvxpy(net: FlowNetwork) -> None:
    """``b(x0) = b0 + Bx x0`` read off the tensor equals cvxpy's own data at any x0."""
    mpc = _mpc(net, (0, 1, 4, 5))
    for x0 in _states(4, count=3):
        mpc.x0.value = x0
        data, _, _ = mpc.problem.get_problem_data(cp.CLARABEL)
        np.testing.assert_allclose(mpc.qp.b(x0), data["b"], rtol=0, atol=1e-14)
    assert mpc.problem.is_dpp()


# -- history, sharing and the interior-point guess do not change a bit -------------------------


def test_shared_compilation_gives_identical_plans(net: FlowNetwork) -> None:
    """Twins (identical A_p, B_p, bounds) share one QP; their plans equal separate ones."""
    shared: dict[Any, Any] = {}
    a = _mpc(net, (5,), shared=shared)
    b = _mpc(net, (6,), shared=shared)  # interior node like 5: same QP
    c = _mpc(net, (0,), shared=shared)  # the pump: another QP
    assert a.compiled_here and not b.compiled_here and c.compiled_here
    assert len(shared) == 2 and a.qp is b.qp
    alone = _mpc(net, (6,))
    for x0 in _states(1):
        a.solve(x0 + 0.1)  # someone else used the shared solver and caches first
        np.testing.assert_array_equal(b.solve(x0).u, alone.solve(x0).u)


def test_merger_twins_in_a_bank_are_identical_to_separate_players(small: Config) -> None:
    bank = ControllerBank(network_from_config(small), small)
    r_bank = simulate(small, "coo", "b", bank=bank)
    assert bank.n_compilations < bank.n_players  # some players did share
    alone = ControllerBank(network_from_config(small), small)
    alone._compiled = _NoSharing()
    r_alone = simulate(small, "coo", "b", bank=alone)
    np.testing.assert_array_equal(r_bank.states, r_alone.states)
    assert [e.to_dict() for e in r_bank.events] == [e.to_dict() for e in r_alone.events]


class _NoSharing(OrderedDict):  # type: ignore[type-arg]
    """A compiled-QP cache that never hits."""

    def get(self, key: Any, default: Any = None) -> Any:
        return default


def test_polish_does_not_depend_on_the_interior_point_guess(net: FlowNetwork) -> None:
    """Polished from a loose and from a tight interior point: the same optimum to 1e-12."""
    loose = _mpc(net, (0, 1, 4, 5))
    tight = _mpc(net, (0, 1, 4, 5), solver_settings={"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11})
    for x0 in _states(4):
        a, b = loose.solve(x0), tight.solve(x0)
        assert a.polished and b.polished
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)


def test_polished_point_is_a_kkt_point(net: FlowNetwork) -> None:
    """Primal feasible, dual feasible, stationary and complementary to rounding."""
    mpc = _mpc(net, (0, 1, 2, 4, 5, 6))
    qp = mpc.qp
    Pu = qp.P.toarray()
    P = Pu + Pu.T - np.diag(Pu.diagonal())
    A = qp.A.toarray()
    polisher = mpc._compiled.polisher
    assert polisher is not None
    for x0 in _states(6):
        b = qp.b(x0)
        mpc._compiled.solver.update(b=b)
        ip = mpc._compiled.solver.solve()
        z = polisher.polish(b, np.asarray(ip.s), np.asarray(ip.z))
        assert z is not None
        slack = b - A @ z
        ineq = slice(qp.n_zero, None)
        assert np.abs(slack[: qp.n_zero]).max() <= 1e-12
        assert slack[ineq].min() >= -1e-12
        # multipliers of the active rows by least squares on stationarity
        active = np.flatnonzero(np.abs(slack) <= 1e-12)
        y, *_ = np.linalg.lstsq(A[active].T, -(P @ z + qp.c), rcond=None)
        assert np.abs(A[active].T @ y + P @ z + qp.c).max() <= 1e-8 * (1 + np.abs(qp.c).max())
        is_ineq = active >= qp.n_zero
        assert y[is_ineq].min(initial=0.0) >= -1e-8 * (1 + np.abs(qp.c).max())


def test_caches_do_not_change_a_bit(net: FlowNetwork) -> None:
    """A warm polisher (cached working sets) gives the bits of a cold one."""
    warm, states = _mpc(net, (0, 1)), list(_states(2, count=8))
    for x0 in states:
        warm.solve(x0)
    for x0 in states:
        cold = _mpc(net, (0, 1))
        np.testing.assert_array_equal(warm.solve(x0).u, cold.solve(x0).u)


# -- the leak ----------------------------------------------------------------------------------


def test_dec_has_no_leak(paper_config: Config, run: Run) -> None:
    """Issue 2: under DEC the 15 nodes other than the pump's stay at 0.25 to 1e-9 (50 steps)."""
    r = run(paper_config, "dec", None)
    assert r.states.shape[0] == paper_config.steps + 1 == 51
    drift = np.abs(r.states[:, 1:] - paper_config.initial_state).max()
    assert drift < 1e-9
    assert r.solver["polish_rejected"] == 0


# -- the bounded bank --------------------------------------------------------------------------


@pytest.mark.parametrize(("scheme", "cost"), [("coo", "b"), ("cir", "a")])
def test_a_bank_bounded_to_two_players_evicts_and_gives_the_same_results(
    small: Config, scheme: str, cost: str | None
) -> None:
    """Under an LRU bound of 2 players are evicted and rebuilt; the run does not change."""
    free = ControllerBank(network_from_config(small), small, max_players=None)
    tight = ControllerBank(network_from_config(small), small, max_players=2)
    a = simulate(small, scheme, cost, bank=free)
    b = simulate(small, scheme, cost, bank=tight)
    assert len(tight.controllers) <= 2 and len(tight._compiled) <= 2
    assert tight.n_players > free.n_players  # evicted players were rebuilt...
    assert tight.n_compilations > free.n_compilations  # ...and recompiled
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-12)
    assert [(e.step, e.p1, e.p2, e.merged) for e in b.events] == [
        (e.step, e.p1, e.p2, e.merged) for e in a.events
    ]
    assert b.accumulated_cost == pytest.approx(a.accumulated_cost, rel=1e-12)


def test_a_bank_bound_below_one_is_refused(small: Config) -> None:
    with pytest.raises(ValueError, match="max_players = 0 is not allowed"):
        ControllerBank(network_from_config(small), small, max_players=0)
