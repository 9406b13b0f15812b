"""One player's MPC, eq. (3)-(4) and (9)-(11): model, DPP structure, optimality.

The reference solver is independent of cvxpy and Clarabel: the states are
eliminated (condensed form ``x = Phi u + const``) and the resulting bounded
least-squares problem is solved by scipy's BVLS active-set method.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import lsq_linear

from coal.mpc import MPCSolution, PlayerMPC, SolverError
from coal.network import FlowNetwork, grid_network

Q, R, XBAR = 1000.0, 1.0, 0.5


# -- independent reference: condensed QP solved by BVLS ----------------------------------------


def condensed_form(mpc: PlayerMPC, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The player's QP with the states eliminated: ``cost(U) = ||M U - d||^2 + c0``.

    ``x(t) = A^t x0 + sum_{s<t} A^(t-1-s) B u(s)`` (eq. (10)) with
    ``U = [u(0); ...; u(Np-1)]``; the cost is eq. (3) and the bounds of eq. (4) are
    ``0 <= U <= upper``.
    """
    A, B = mpc.A_p, mpc.B_p
    n, m, Np = A.shape[0], B.shape[1], mpc.horizon
    q, r, xbar = mpc.state_weight, mpc.input_weight, mpc.setpoint
    powers = [np.linalg.matrix_power(A, t) for t in range(Np + 1)]
    Phi = np.zeros((Np * n, Np * m))
    free = np.zeros(Np * n)
    for t in range(1, Np + 1):
        rows = slice((t - 1) * n, t * n)
        free[rows] = powers[t] @ x0
        for s in range(t):
            Phi[rows, s * m : (s + 1) * m] = powers[t - 1 - s] @ B
    M = np.vstack([np.sqrt(q) * Phi, np.sqrt(r) * np.eye(Np * m)])
    d = np.concatenate([-np.sqrt(q) * (free - xbar), np.zeros(Np * m)])
    return M, d, q * float(np.sum((x0 - xbar) ** 2))


def condensed_reference(mpc: PlayerMPC, x0: np.ndarray) -> tuple[np.ndarray, float]:
    """Solve the condensed QP with BVLS; return ``(u, cost)``, ``u`` shaped like a plan."""
    M, d, c0 = condensed_form(mpc, x0)
    m, Np = len(mpc.flows), mpc.horizon
    upper = np.tile(mpc.network.upper[mpc.flows], Np)
    res = lsq_linear(M, d, bounds=(np.zeros(Np * m), upper), method="bvls", tol=1e-14)
    assert res.status > 0, res.message
    U = res.x
    return U.reshape(Np, m).T, float(np.sum((M @ U - d) ** 2) + c0)


def kkt_residual(mpc: PlayerMPC, x0: np.ndarray, u: np.ndarray) -> float:
    """Largest violation of the box-QP optimality conditions at ``u``, scaled.

    A convex QP's point is optimal iff the cost gradient ``g = H U - 2 M'd``
    vanishes on free components, is >= 0 where ``u = 0`` and <= 0 where
    ``u = upper``. The scale is ``1 + max(||H||, |2 M'd|)``, the gradient a unit
    change of ``U`` causes: any solver leaves rounding errors of ``eps |x0|`` in
    ``U``, and ``||H||`` reaches 1e4 here.
    """
    M, d, _ = condensed_form(mpc, x0)
    U = u.T.ravel()
    upper = np.tile(mpc.network.upper[mpc.flows], mpc.horizon)
    HU, q = 2 * M.T @ (M @ U), -2 * M.T @ d
    g = HU + q
    at_lower, at_upper = U <= 1e-12, U >= upper - 1e-12
    viol = np.where(at_lower, np.maximum(-g, 0), np.where(at_upper, np.maximum(g, 0), np.abs(g)))
    H_norm = float(np.abs(2 * M.T @ M).sum(axis=1).max(initial=0.0))
    scale = 1.0 + max(H_norm, np.abs(q).max(initial=0.0))
    return float(viol.max(initial=0.0) / scale)


def assert_matches_reference(mpc: PlayerMPC, sol: MPCSolution, x0: np.ndarray) -> None:
    """Agreement with BVLS, and a KKT certificate in the condensed variables.

    scipy's BVLS stops on a relative cost change, so its point is suboptimal by
    up to ~1e-12 relative (measured); strong convexity (Hessian >= 2r) then
    bounds how far it can lie from the optimum: ``|u - u*|^2 <= (J(u) - J*) / r``.
    The KKT residual certifies the solution itself far more tightly.
    """
    u_ref, cost_ref = condensed_reference(mpc, x0)
    assert sol.cost == pytest.approx(cost_ref, rel=1e-10, abs=1e-10)
    assert sol.cost <= cost_ref * (1 + 1e-11) + 1e-12  # no worse than the reference
    assert kkt_residual(mpc, x0, sol.u) <= 1e-9
    gap = max(cost_ref - sol.cost, 0.0) + 1e-12 * (1.0 + cost_ref)
    np.testing.assert_allclose(sol.u, u_ref, rtol=0, atol=1e-8 + np.sqrt(gap / mpc.input_weight))


def assert_consistent(mpc: PlayerMPC, sol: MPCSolution, x0: np.ndarray) -> None:
    """The plan satisfies eq. (10) and (4), and its cost is eq. (3) evaluated on it."""
    np.testing.assert_allclose(sol.x[:, 0], x0, atol=1e-12)
    np.testing.assert_allclose(
        sol.x[:, 1:], mpc.A_p @ sol.x[:, :-1] + mpc.B_p @ sol.u, rtol=0, atol=1e-9
    )
    # Bounds hold to rounding of the polish's KKT solve, relative to the largest flow.
    tol = 1e-10 * (1.0 + np.abs(sol.u).max(initial=0.0))
    assert sol.u.min(initial=0.0) >= -tol
    upper = mpc.network.upper[mpc.flows][:, None]
    assert np.all(sol.u <= upper + tol)
    cost = mpc.state_weight * np.sum((sol.x - mpc.setpoint) ** 2) + mpc.input_weight * np.sum(
        sol.u**2
    )
    assert sol.cost == pytest.approx(cost, rel=1e-12)
    assert sol.node_cost.sum() == pytest.approx(sol.cost, rel=1e-12)
    assert sol.u.shape == (len(mpc.flows), mpc.horizon)
    assert sol.x.shape == (len(mpc.nodes), mpc.horizon + 1)


def _mpc(net: FlowNetwork, nodes: Sequence[int], horizon: int = 5, **kw: object) -> PlayerMPC:
    return PlayerMPC(net, set(nodes), horizon, kw.pop("q", Q), kw.pop("r", R), XBAR, **kw)  # type: ignore[arg-type]


# -- agreement with the independent solver -----------------------------------------------------

PLAYERS_3x3 = [
    (0,),  # owns the pump
    (8,),  # owns the sink
    (4,),  # interior node, four outflows
    (0, 1),
    (1, 2, 5),  # an L
    (0, 8),  # not connected: the merger of two players that share no link
    (3, 4, 5, 6, 7),
    tuple(range(9)),  # CEN
]


@pytest.fixture(scope="module")
def bounded3() -> FlowNetwork:
    return grid_network(3, sampling_time=1.0, input_max=0.15, source_max=0.1)


@pytest.mark.parametrize("nodes", PLAYERS_3x3, ids=str)
@pytest.mark.parametrize("state", ["start", "random0", "random1", "full", "setpoint"])
def test_player_qp_agrees_with_bvls(
    bounded3: FlowNetwork, nodes: tuple[int, ...], state: str
) -> None:
    mpc = _mpc(bounded3, nodes)
    n = len(nodes)
    x0 = {
        "start": np.full(n, 0.25),
        "random0": np.random.default_rng(0).uniform(0, 1, n),
        "random1": np.random.default_rng(1).uniform(0.3, 0.9, n),
        "full": np.full(n, 0.9),  # upper bounds become active
        "setpoint": np.full(n, XBAR),
    }[state]
    sol = mpc.solve(x0)
    assert sol.polished
    assert_consistent(mpc, sol, x0)
    assert_matches_reference(mpc, sol, x0)


def _connected_subset(G: int, seed: int, size: int) -> list[int]:
    """A connected set of grid nodes, grown from a random node."""
    net = grid_network(G)
    rng = np.random.default_rng(seed)
    members = {int(rng.integers(G * G))}
    while len(members) < min(size, G * G):
        frontier = sorted({j for i in members for j in net.neighbours[i]} - members)
        members.add(int(rng.choice(frontier)))
    return sorted(members)


@settings(max_examples=60)
@given(
    G=st.integers(2, 4),
    seed=st.integers(0, 2**31),
    size=st.integers(1, 6),
    horizon=st.integers(1, 6),
    Ts=st.floats(0.2, 2.0),
    q=st.floats(0.1, 1000.0),
    r=st.floats(0.1, 10.0),
    input_max=st.one_of(st.none(), st.floats(0.05, 1.0)),
    a=st.floats(0.8, 1.1),
)
def test_random_player_agrees_with_bvls(
    G: int,
    seed: int,
    size: int,
    horizon: int,
    Ts: float,
    q: float,
    r: float,
    input_max: float | None,
    a: float,
) -> None:
    base = grid_network(G, sampling_time=Ts, input_max=input_max, source_max=input_max)
    # A non-integrator diagonal exercises A_p^t in eq. (10).
    net = FlowNetwork(base.n_nodes, base.flows, base.links, Ts, a=(a,) * base.n_nodes)
    nodes = _connected_subset(G, seed, size)
    mpc = PlayerMPC(net, set(nodes), horizon, q, r, XBAR)
    x0 = np.random.default_rng(seed + 1).uniform(0, 1, len(nodes))
    sol = mpc.solve(x0)
    assert_consistent(mpc, sol, x0)
    assert_matches_reference(mpc, sol, x0)


def test_cvxpy_route_agrees(bounded3: FlowNetwork) -> None:
    mpc = _mpc(bounded3, (1, 2, 5))
    x0 = np.array([0.3, 0.8, 0.6])
    fast, ref = mpc.solve(x0), mpc.solve_cvxpy(x0)
    # cvxpy's answer is an unpolished interior point: equal cost to Clarabel's gap
    # tolerance (1e-8 on the conic objective, which omits the constant term), never
    # better than the polished point, and flows only to ~sqrt(tol).
    assert fast.cost == pytest.approx(ref.cost, rel=1e-6)
    assert fast.cost <= ref.cost * (1 + 1e-11)
    np.testing.assert_allclose(fast.u, ref.u, atol=1e-3)


def test_re_solving_does_not_depend_on_history(bounded3: FlowNetwork) -> None:
    """The persistent solver only has its right-hand side updated: order does not matter."""
    mpc = _mpc(bounded3, (0, 1, 3, 4))
    xa, xb = np.array([0.2, 0.9, 0.4, 0.7]), np.array([0.5, 0.5, 0.1, 0.3])
    first = mpc.solve(xa)
    mpc.solve(xb)
    again = mpc.solve(xa)
    np.testing.assert_array_equal(first.u, again.u)
    assert mpc.n_solves == 3


# -- the construction of eq. (10)-(11) ---------------------------------------------------------


def _paper_block(net: FlowNetwork, i: int, j: int, flows_j: list[int]) -> np.ndarray:
    """``B^(ij)`` of eq. (10): effect on x_i of the flows agent j owns.

    ``B^(ii)``: node i's own outflows (-Ts) and, for the top-left node, the pump (+Ts).
    ``B^(ij)``, ``j != i``: +Ts on the flow u_ij from j into i, zero elsewhere.
    """
    Ts = net.sampling_time
    row = np.zeros(len(flows_j))
    for c, k in enumerate(flows_j):
        f = net.flows[k]
        assert f.owner == j
        if i == j:
            row[c] = Ts if f.src is None else -Ts
        else:
            row[c] = Ts if f.dst == i else 0.0
    return row[None, :]


def _flows_by_owner(mpc: PlayerMPC) -> dict[int, list[int]]:
    groups: dict[int, list[int]] = {}
    for k in mpc.flows:
        groups.setdefault(mpc.network.flows[k].owner, []).append(int(k))
    return groups


@pytest.mark.parametrize("nodes", [(0,), (4,), (8,), (0, 1), (1, 2, 5), (0, 4, 8), (3, 4, 6, 7)])
def test_player_matrices_are_eq_10(nodes: tuple[int, ...]) -> None:
    net = grid_network(3, sampling_time=0.7)
    mpc = _mpc(net, nodes)
    groups = _flows_by_owner(mpc)
    # u_p = {u_i}_{i in P}: stacked agent by agent, and only the flows P owns (inflows
    # from outside P are an unmodelled disturbance).
    owners = [net.flows[k].owner for k in mpc.flows]
    assert owners == sorted(owners)
    assert set(owners) <= set(nodes)
    assert sum(len(g) for g in groups.values()) == sum(
        len(net.neighbours[i]) + (i == 0) + (i == 8) for i in nodes
    )
    expected = np.block([[_paper_block(net, i, j, groups[j]) for j in nodes] for i in nodes])
    np.testing.assert_array_equal(mpc.B_p, expected)
    np.testing.assert_array_equal(mpc.A_p, np.eye(len(nodes)))  # A_p = diag(A_i)
    # B^(ij) != 0 iff j in P cap N_i.
    for i in nodes:
        for j in nodes:
            if j != i:
                block = _paper_block(net, i, j, groups[j])
                assert block.any() == (j in net.neighbours[i])


@pytest.mark.parametrize(
    ("P1", "P2"),
    [((0,), (1,)), ((0, 1), (2, 5)), ((1, 2, 5), (4,)), ((0,), (8,)), ((0, 3), (4, 7))],
)
def test_merger_matrices_are_eq_11(P1: tuple[int, ...], P2: tuple[int, ...]) -> None:
    """Xi = diag(A_p1, A_p2), Upsilon = [[B_p1, Y12], [Y21, B_p2]]."""
    a = tuple(0.9 + 0.01 * i for i in range(9))
    base = grid_network(3, sampling_time=0.5)
    net = FlowNetwork(9, base.flows, base.links, 0.5, a=a)
    m1, m2, m12 = _mpc(net, P1), _mpc(net, P2), _mpc(net, P1 + P2)
    # Reorder the merger's rows to xi = [x_p1; x_p2] and columns to nu = [u_p1; u_p2].
    rows = [m12.nodes.index(i) for i in (*m1.nodes, *m2.nodes)]
    col_of = {int(k): c for c, k in enumerate(m12.flows)}
    cols = [col_of[int(k)] for k in (*m1.flows, *m2.flows)]
    Xi = m12.A_p[np.ix_(rows, rows)]
    Ups = m12.B_p[np.ix_(rows, cols)]
    n1, k1 = len(P1), len(m1.flows)
    np.testing.assert_array_equal(Xi[:n1, :n1], m1.A_p)
    np.testing.assert_array_equal(Xi[n1:, n1:], m2.A_p)
    assert not Xi[:n1, n1:].any() and not Xi[n1:, :n1].any()
    np.testing.assert_array_equal(np.diag(m1.A_p), [a[i] for i in m1.nodes])
    np.testing.assert_array_equal(Ups[:n1, :k1], m1.B_p)
    np.testing.assert_array_equal(Ups[n1:, k1:], m2.B_p)
    g1, g2 = _flows_by_owner(m1), _flows_by_owner(m2)
    Y12 = np.block([[_paper_block(net, i, j, g2[j]) for j in m2.nodes] for i in m1.nodes])
    Y21 = np.block([[_paper_block(net, i, j, g1[j]) for j in m1.nodes] for i in m2.nodes])
    np.testing.assert_array_equal(Ups[:n1, k1:], Y12)
    np.testing.assert_array_equal(Ups[n1:, :k1], Y21)
    coupled = any(j in net.neighbours[i] for i in P1 for j in P2)
    assert Y12.any() == coupled and Y21.any() == coupled


# -- DPP, status checks, polish ----------------------------------------------------------------


@pytest.mark.parametrize("nodes", [(0,), (4,), (0, 1, 2), tuple(range(9))], ids=str)
def test_problem_is_dpp(bounded3: FlowNetwork, nodes: tuple[int, ...]) -> None:
    mpc = _mpc(bounded3, nodes)
    assert mpc.problem.is_dpp()
    assert [p.name() for p in mpc.problem.parameters()] == ["x0"]


def test_not_optimal_raises_solver_error(grid3: FlowNetwork) -> None:
    mpc = _mpc(grid3, (1, 2), solver_settings={"max_iter": 1}, active_set=False)
    with pytest.raises(SolverError) as info:
        mpc.solve(np.array([0.25, 0.9]))
    err = info.value
    assert err.nodes == (1, 2) and err.status == "MaxIterations"
    assert "[1, 2]" in str(err) and "MaxIterations" in str(err)


def test_unknown_solver_setting_is_refused(grid3: FlowNetwork) -> None:
    with pytest.raises(ValueError, match="no_such_setting"):
        _mpc(grid3, (0,), solver_settings={"no_such_setting": 1})


@pytest.mark.parametrize("bad", [{"horizon": 0}, {"nodes": ()}])
def test_player_refuses_bad_arguments(grid3: FlowNetwork, bad: dict[str, object]) -> None:
    args = {"nodes": (0,), "horizon": 3, **bad}
    with pytest.raises(ValueError):
        PlayerMPC(grid3, args["nodes"], args["horizon"], Q, R, XBAR)  # type: ignore[arg-type]


def test_polish_gives_exact_zeros_at_the_setpoint(grid3: FlowNetwork) -> None:
    """A node at its set-point must keep its outflows exactly shut (the sqrt(tol) leak)."""
    x0 = np.array([XBAR])
    polished = _mpc(grid3, (4,), horizon=10).solve(x0)
    raw = _mpc(grid3, (4,), horizon=10, polish=False).solve(x0)
    assert polished.polished and not raw.polished
    assert np.abs(polished.u).max() <= 1e-15
    # The test has teeth: without polishing the interior-point point leaks.
    assert np.abs(raw.u).max() > 1e-10


def test_node_cost_splits_cost_by_node(grid3: FlowNetwork) -> None:
    mpc = _mpc(grid3, (0, 1))
    sol = mpc.solve(np.array([0.25, 0.8]))
    for a, i in enumerate(sol.nodes):
        own = [c for c, k in enumerate(sol.flows) if grid3.flows[k].owner == i]
        want = Q * np.sum((sol.x[a] - XBAR) ** 2) + R * np.sum(sol.u[own] ** 2)
        assert sol.node_cost[a] == pytest.approx(want, rel=1e-12)
