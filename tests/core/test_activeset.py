"""The hot-started active-set route (DAQP + exact finish) against Clarabel + polish.

* on random MPC QPs (random gains, inputs, bounds, weights and states) both routes
  give the same optimum, and the active-set point passes the KKT certificate to 1e-9;
* on every QP one COO(b) run solves, the same;
* a hot start from a wrong working set still gives the exact answer;
* the certificate fails on a point that is not optimal.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp

from coal import Config, simulate
from coal.activeset import ActiveSetSolver, blocked_matmul, condensable
from coal.mpc import PlayerMPC
from coal.network import FlowNetwork, grid_network
from coal.polish import EXACT_TOL, POLISH_TOL, kkt_violation
from coal.qp import build_qp
from coal.simulate import ControllerBank, network_from_config

#: Agreement of two exact solvers of one strictly convex QP: the optimum is unique, so
#: the plans differ by the rounding of two factorizations, relative to the data.
AGREE = 1e-8


def _random_player(seed: int) -> tuple[Any, ...]:
    """A random MPC: gains a_i, signed sparse inputs, some bounded flows, weights, x0."""
    rng = np.random.default_rng(seed)
    n, m, Np = int(rng.integers(1, 5)), int(rng.integers(1, 7)), int(rng.integers(1, 8))
    A_p = np.diag(rng.uniform(0.8, 1.05, n))
    B_p = rng.choice([0.0, 1.0, -1.0], size=(n, m), p=[0.5, 0.25, 0.25]) * rng.uniform(0.5, 2.0)
    upper = np.where(rng.random(m) < 0.5, rng.uniform(0.05, 0.5, m), np.inf)
    q, r, xbar = float(rng.uniform(1, 1000)), float(rng.uniform(0.1, 10)), float(rng.uniform(0, 1))
    x0 = rng.uniform(0, 1, n)
    return A_p, B_p, upper, Np, q, r, xbar, x0


def _reference(qp: Any, b: np.ndarray) -> np.ndarray:
    """Clarabel + polish on the same data: the interior-point route."""
    import clarabel

    from coal.mpc import clarabel_settings
    from coal.polish import ActiveSetPolisher

    sol = clarabel.DefaultSolver(qp.P, qp.c, qp.A, b, qp.cones, clarabel_settings()).solve()
    assert str(sol.status) == "Solved"
    z = ActiveSetPolisher(qp).polish(b, np.asarray(sol.s), np.asarray(sol.z))
    return np.asarray(sol.x) if z is None else z


def _certificate(qp: Any, z: np.ndarray, b: np.ndarray) -> float:
    """KKT violation of ``z`` with multipliers recovered by least squares on the active rows."""
    Pu = qp.P.toarray()
    P = Pu + Pu.T - np.diag(Pu.diagonal())
    A = qp.A.toarray()
    slack = b - A @ z
    active = np.concatenate(
        [np.arange(qp.n_zero), qp.n_zero + np.flatnonzero(np.abs(slack[qp.n_zero :]) <= 1e-12)]
    )
    y = np.zeros(b.size)
    y[active], *_ = np.linalg.lstsq(A[active].T, -(P @ z + qp.c), rcond=None)
    return kkt_violation(qp, z, y, b)


@pytest.mark.parametrize("seed", range(40))
def test_active_set_equals_clarabel_on_random_qps(seed: int) -> None:
    A_p, B_p, upper, Np, q, r, xbar, x0 = _random_player(seed)
    qp, _, u_col = build_qp(A_p, B_p, upper, Np, q, r, xbar)
    assert u_col is not None and condensable(qp, u_col)
    solver = ActiveSetSolver(qp, u_col)
    b = qp.b(x0)
    out = solver.solve(solver.new_model(), x0, b)
    assert out is not None
    z, ref = out[0], _reference(qp, b)
    scale = 1.0 + np.abs(ref).max()
    np.testing.assert_allclose(z, ref, rtol=0, atol=AGREE * scale)
    assert _certificate(qp, z, b) <= POLISH_TOL
    assert np.all(z[u_col:] >= 0.0)  # bounds hold exactly: a shut flow is exactly zero


@pytest.mark.parametrize("seed", range(10))
def test_a_hot_start_from_a_wrong_working_set_is_still_exact(seed: int) -> None:
    A_p, B_p, upper, Np, q, r, xbar, x0 = _random_player(100 + seed)
    qp, _, u_col = build_qp(A_p, B_p, upper, Np, q, r, xbar)
    assert u_col is not None
    solver = ActiveSetSolver(qp, u_col)
    b = qp.b(x0)
    cold = solver.solve(solver.new_model(), x0, b)
    assert cold is not None
    rng = np.random.default_rng(seed)
    model = solver.new_model()
    wrong = np.where(np.isfinite(solver.hi) & (rng.random(solver.nu) < 0.5), 1, 3)
    wrong[rng.random(solver.nu) < 0.3] = 0
    hot = solver.solve(model, x0, b, start=wrong.astype(np.int32))
    assert hot is not None
    np.testing.assert_allclose(hot[0], cold[0], rtol=0, atol=1e-12 * (1 + np.abs(cold[0]).max()))
    # and again from its own (now right) working set, with another state in between
    solver.solve(model, x0 * 0.5, qp.b(x0 * 0.5))
    again = solver.solve(model, x0, b)
    assert again is not None
    np.testing.assert_array_equal(again[0], hot[0])  # the exact finish forgets the path


def test_every_qp_of_a_coo_b_run_agrees_with_clarabel(small: Config) -> None:
    """Record every (player, state) one COO(b) run solves; re-solve each by both routes."""
    seen: list[tuple[PlayerMPC, np.ndarray]] = []
    bank = ControllerBank(network_from_config(small), small)
    original = PlayerMPC.solve

    def recorded(self: PlayerMPC, x0: np.ndarray) -> Any:
        seen.append((self, np.array(x0)))
        return original(self, x0)

    PlayerMPC.solve = recorded  # type: ignore[method-assign]
    try:
        simulate(small, "coo", "b", bank=bank)
    finally:
        PlayerMPC.solve = original  # type: ignore[method-assign]
    assert len(seen) > 50
    on_path = 0
    for mpc, x0 in seen:
        ref = PlayerMPC(
            mpc.network, mpc.nodes, mpc.horizon, mpc.state_weight, mpc.input_weight,
            mpc.setpoint, active_set=False,
        ).solve(x0)  # fmt: skip
        new = mpc.solve(x0)
        on_path += mpc._compiled.activeset is not None
        scale = 1.0 + np.abs(ref.u).max(initial=0.0)
        np.testing.assert_allclose(new.u, ref.u, rtol=0, atol=AGREE * scale)
        assert new.cost == pytest.approx(ref.cost, rel=1e-9)
        b = mpc.qp.b(x0)
        z = np.concatenate([new.x.ravel(order="F"), new.u.ravel(order="F")])
        assert _certificate(mpc.qp, z, b) <= POLISH_TOL
    assert on_path == len(seen)  # the small config's players are all on the active-set path


def test_the_certificate_fails_off_the_optimum() -> None:
    A_p, B_p, upper, Np, q, r, xbar, x0 = _random_player(7)
    qp, _, u_col = build_qp(A_p, B_p, upper, Np, q, r, xbar)
    assert u_col is not None
    solver = ActiveSetSolver(qp, u_col)
    b = qp.b(x0)
    out = solver.solve(solver.new_model(), x0, b)
    assert out is not None
    z = out[0].copy()
    assert _certificate(qp, z, b) <= POLISH_TOL
    z[u_col] += 1e-3  # a flow moved off the optimum (the states no longer follow)
    assert _certificate(qp, z, b) > POLISH_TOL


def test_a_sets_first_use_is_certified_at_its_point_and_later_ones_by_its_bounds() -> None:
    """The first certified use of a working set evaluates the KKT conditions directly;
    the second builds the set's residual bounds. Both refuse the set where it is wrong,
    and the point's bits do not depend on which of the two certified it.
    """
    net = grid_network(3, 1.0, input_max=0.3, source_max=0.1)
    mpc = PlayerMPC(net, (0, 1), 4, 10.0, 1.0, 0.5)
    solver = mpc._compiled.activeset
    assert solver is not None
    high, near, low = np.array([0.9, 0.8]), np.array([0.9001, 0.7999]), np.array([0.1, 0.1])
    assert solver.solve(solver.new_model(), high, mpc.qp.b(high)) is not None
    (maps,) = [m for m in solver._sets.values() if m is not None and m.uses]
    assert maps.uses == 1 and maps.coef_on is None  # certified at its point, no bounds yet
    points = {}
    for x0 in (near, low, near):
        b = mpc.qp.b(x0)
        ul = maps.UL @ x0 + maps.ul0
        direct = solver._kkt_at(maps, solver._certify(maps, x0, b, ul)[0], ul, b)
        z, margin = solver._certify(maps, x0, b, ul)  # uses >= 2: from the bounds
        assert maps.coef_on is not None
        assert (margin <= POLISH_TOL) == (direct <= POLISH_TOL)
        assert (margin <= POLISH_TOL) == (x0 is near)  # the set is wrong at `low`
        assert direct <= margin + 1e-15  # the bounds bound the direct violation
        points.setdefault(x0.tobytes(), []).append(z)
    for zs in points.values():
        for z in zs[1:]:
            np.testing.assert_array_equal(z, zs[0])


def test_loose_residual_bounds_defer_to_the_direct_check() -> None:
    """A set's residual bounds hold for every ``x0`` and may be loose at one: where they
    fail, the direct KKT check decides, as on the set's first use, so whether a point is
    accepted never depends on how often its set was met.
    """
    net = grid_network(3, 1.0, input_max=0.3, source_max=0.1)
    mpc = PlayerMPC(net, (0, 1), 4, 10.0, 1.0, 0.5)
    solver = mpc._compiled.activeset
    assert solver is not None
    high = np.array([0.9, 0.8])
    b = mpc.qp.b(high)
    assert solver.solve(solver.new_model(), high, b) is not None
    (maps,) = [m for m in solver._sets.values() if m is not None and m.uses]
    ul = maps.UL @ high + maps.ul0
    solver._certify(maps, high, b, ul)  # second use: the bounds are built
    assert maps.coef_on is not None
    maps.stat = (1.0, 1.0)  # bounds far looser than POLISH_TOL
    z, margin = solver._certify(maps, high, b, ul)
    assert margin == solver._kkt_at(maps, z, ul, b) <= POLISH_TOL


def _certified_set(seed: int) -> tuple[ActiveSetSolver, Any, np.ndarray]:
    """A random player solved once, and the map of its certified working set, fully built.

    Odd seeds scale each bound row by a random factor (the same QP, rows with
    coefficients other than +-1). A nonzero complementarity term needs a slack that
    rounds, which these players do not leave (their active rows are mostly ``u >= 0``):
    that case is :func:`test_the_complementarity_bound_holds_where_a_bound_flow_leaves_a_slack`.
    """
    A_p, B_p, upper, Np, q, r, xbar, x0 = _random_player(200 + seed)
    qp, _, u_col = build_qp(A_p, B_p, upper, Np, q, r, xbar)
    assert u_col is not None
    if seed % 2:
        rng = np.random.default_rng(seed)
        row = np.ones(qp.b0.size)
        row[qp.n_zero :] = rng.uniform(0.1, 10.0, qp.n_nonneg)
        qp = dataclasses.replace(
            qp, A=sp.csc_matrix(sp.diags(row) @ qp.A), b0=row * qp.b0, Bx=row[:, None] * qp.Bx
        )
    solver = ActiveSetSolver(qp, u_col)
    ws = solver.new_model()
    assert solver.solve(ws, x0) is not None and ws.last is not None
    solver._full_map(ws.last)
    return solver, ws.last, x0


@pytest.mark.parametrize("seed", range(12))
def test_the_consistency_limits_are_the_violations_test(seed: int) -> None:
    """``low <= [u; lam] <= high`` is :meth:`_violations` at EXACT_TOL, to the last bit.

    Entries are put exactly on each limit and one step of a float either side of it,
    so a strict comparison written as a loose one (or a limit on the wrong side) fails.
    """
    solver, maps, x0 = _certified_set(seed)
    assert maps.low is not None and maps.high is not None
    rng = np.random.default_rng(seed)
    base = maps.UL @ x0 + maps.ul0
    limits = np.concatenate([maps.low, maps.high])
    finite = np.flatnonzero(np.isfinite(limits))
    assert finite.size  # every random player has bound flows
    for _ in range(60):
        ul = base.copy()
        for k in rng.choice(finite, size=min(3, finite.size), replace=False):
            at = limits[k]
            ul[k % ul.size] = rng.choice([at, np.nextafter(at, -np.inf), np.nextafter(at, np.inf)])
        wrong, below, above = solver._violations(maps, ul, EXACT_TOL)
        assert maps.consistent(ul) == (not (wrong.any() or below.any() or above.any()))


@pytest.mark.parametrize("seed", range(12))
def test_the_sign_bounds_bound_the_direct_terms_where_the_set_is_consistent(seed: int) -> None:
    """Where ``[u; lam]`` is consistent with the set, the set's constant bounds hold the
    bound rows' primal, dual and complementarity terms as the certificate computes them,
    and the fast margin bounds the direct KKT check; a free flow pushed below its bound
    (inconsistent) breaks the primal bound, which is why the bound asks for consistency.
    """
    solver, maps, x0 = _certified_set(seed)
    bd, nu = solver.bounds, solver.nu
    rng = np.random.default_rng(seed)
    checked = 0
    for scale in rng.uniform(0.9, 1.1, 40):
        x = x0 * scale
        ul = maps.UL @ x + maps.ul0
        if not maps.consistent(ul):
            continue
        checked += 1
        s_in = solver._b_in - bd.coef * ul[:nu][bd.var]
        y_in = ul[nu:][bd.var] / maps.coef_on
        assert -min(s_in.min(), 0.0) <= maps.primal and -min(y_in.min(), 0.0) <= maps.dual
        x_max = float(np.abs(x).max())
        assert np.abs(s_in * y_in).max() <= maps.comp[0] * x_max + maps.comp[1]
        b = solver.qp.b(x)
        z, margin = solver._certify(maps, x, b, ul, consistent=True)
        assert margin == max(
            maps.stat[0] * x_max + maps.stat[1],
            maps.eq[0] * x_max + maps.eq[1],
            maps.primal,
            maps.dual,
            maps.comp[0] * x_max + maps.comp[1],
        )  # the set's constants decided
        assert solver._kkt_at(maps, z, ul, b) <= margin
        z_old, old = solver._certify(maps, x, b, ul)  # the terms computed at the point
        assert (old <= POLISH_TOL) == (margin <= POLISH_TOL)
        np.testing.assert_array_equal(z, z_old)
    assert checked >= 5
    # The extreme consistent point: every free flow on a limit, every active multiplier
    # at EXACT_TOL of the wrong sign. The bounds must still hold there.
    ul = maps.UL @ x0 + maps.ul0
    edge = np.where(rng.random(ul.size) < 0.5, maps.low, maps.high)
    ul = np.where(np.isfinite(edge), edge, ul)
    assert maps.consistent(ul)
    s_in = solver._b_in - bd.coef * ul[:nu][bd.var]
    y_in = ul[nu:][bd.var] / maps.coef_on
    assert -min(s_in.min(), 0.0) <= maps.primal and -min(y_in.min(), 0.0) <= maps.dual
    free = np.flatnonzero(~(maps.at_lo | maps.at_hi) & (solver.lo > -1e30))  # DAQP's inf
    if free.size:  # a consistent point's bound, broken off the set
        ul = maps.UL @ x0 + maps.ul0
        ul[free[0]] = solver.lo[free[0]] - 1e-6
        s_in = solver._b_in - bd.coef * ul[:nu][bd.var]
        assert -s_in.min() > maps.primal


def test_the_complementarity_bound_holds_where_a_bound_flow_leaves_a_slack() -> None:
    """With its upper-bound rows written ``49 u <= 1`` (``1 - 49 (1 / 49) != 0``), a flow
    on its bound leaves a rounding-level slack, and complementarity on the active rows is
    ``slack * |lam| / 49``: the set's bound must hold it at every consistent state."""
    net = grid_network(3, 1.0, input_max=0.3, source_max=0.1)
    mpc = PlayerMPC(net, (0, 1), 4, 10.0, 1.0, 0.5)
    qp, u_col = mpc.qp, mpc._compiled.u_col
    assert u_col is not None
    upper = np.zeros(qp.b0.size, dtype=bool)
    upper[qp.n_zero :] = qp.b0[qp.n_zero :] > 0  # the rows u <= u_max
    assert 1.0 - 49.0 * (1.0 / 49.0) != 0.0
    scaled = dataclasses.replace(
        qp,
        A=sp.csc_matrix(sp.diags(np.where(upper, 49.0, 1.0)) @ qp.A),
        b0=np.where(upper, 1.0, qp.b0),
    )
    solver = ActiveSetSolver(scaled, u_col)
    ws = solver.new_model()
    high = np.array([0.9, 0.8])
    assert solver.solve(ws, high) is not None and ws.last is not None
    maps = ws.last
    solver._full_map(maps)
    assert maps.comp[0] + maps.comp[1] > 0  # some active row has a nonzero slack
    bd, nu, worst = solver.bounds, solver.nu, 0.0
    for x0 in high * np.linspace(0.98, 1.02, 21)[:, None]:
        ul = maps.UL @ x0 + maps.ul0
        if maps.consistent(ul):
            s_in = solver._b_in - bd.coef * ul[:nu][bd.var]
            comp = np.abs(s_in * (ul[nu:][bd.var] / maps.coef_on)).max()
            assert comp <= maps.comp[0] * np.abs(x0).max() + maps.comp[1]
            worst = max(worst, comp)
    assert worst > 0  # the bound was tested against a nonzero term


def test_a_bound_that_is_not_finite_is_no_bound() -> None:
    """A NaN or infinite sign bound (an infinite right-hand side times a zero) becomes inf,
    so the terms are computed: Python's max would drop a NaN that is not its first
    argument and accept without them."""
    solver, maps, x0 = _certified_set(0)
    bd = solver.bounds
    on = np.where(bd.upper, maps.at_hi[bd.var], maps.at_lo[bd.var])
    Lam = np.full((solver.nu, x0.size + 1), np.nan)
    solver._sign_bounds(maps, on, Lam)
    assert maps.comp == (np.inf, np.inf) or not on.any()
    assert np.isfinite(maps.primal) and np.isfinite(maps.dual)
    ul = maps.UL @ x0 + maps.ul0
    _, margin = solver._certify(maps, x0, None, ul, consistent=True)
    assert np.isfinite(margin) and margin <= POLISH_TOL  # decided by the computed terms


def test_the_right_hand_side_is_optional_and_changes_no_bit() -> None:
    """``solve(ws, x0)`` computes ``b`` only where a check needs it: over a closed loop it
    returns the same points and iterations as with ``b`` given."""
    net = grid_network(3, 1.0, input_max=0.3, source_max=0.1)
    mpc = PlayerMPC(net, (0, 1, 3), 6, 10.0, 1.0, 0.5)
    solver = mpc._compiled.activeset
    assert solver is not None
    lazy, given = solver.new_model(), solver.new_model()
    x0, reused = np.array([0.9, 0.8, 0.2]), 0
    for _ in range(30):
        a, b = solver.solve(lazy, x0), solver.solve(given, x0, mpc.qp.b(x0))
        assert a is not None and b is not None
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
        reused += a[1] == 0
        u_col = mpc._compiled.u_col
        x0 = mpc.A_p @ x0 + mpc.B_p @ a[0][u_col : u_col + len(mpc.flows)]  # the first move
    assert reused >= 10  # most solves came from the last working set


def test_loose_sign_bounds_defer_to_the_computed_terms() -> None:
    """A set's sign bounds that fail defer to the terms computed at the point (and those
    to the direct check), so whether a point is accepted never depends on them."""
    solver, maps, x0 = _certified_set(0)
    ul = maps.UL @ x0 + maps.ul0
    b = solver.qp.b(x0)
    z_fast, fast = solver._certify(maps, x0, b, ul, consistent=True)
    maps.primal = 1.0  # far looser than POLISH_TOL
    z, margin = solver._certify(maps, x0, None, ul, consistent=True)
    assert fast <= POLISH_TOL and margin <= POLISH_TOL and margin != 1.0
    np.testing.assert_array_equal(z, z_fast)


def test_only_box_constrained_mpc_qps_condense() -> None:
    net = grid_network(3, 1.0, input_max=0.3, source_max=0.1)
    mpc = PlayerMPC(net, (0, 1), 4, 10.0, 1.0, 0.5)
    assert condensable(mpc.qp, mpc._compiled.u_col)
    assert mpc._compiled.activeset is not None
    assert not condensable(mpc.qp, None)  # no flows: nothing to condense
    general = PlayerMPC(net, (0, 1), 4, 10.0, 1.0, 0.5, active_set=False)
    assert general._compiled.activeset is None
    with pytest.raises(ValueError, match="not condensable"):
        ActiveSetSolver(mpc.qp, mpc._compiled.u_col + 1)  # type: ignore[operator]


def test_large_players_keep_the_interior_point_route() -> None:
    """Past the measured threshold (coal.mpc.ACTIVE_SET_MAX_FLOWS) Clarabel + polish solves."""
    net: FlowNetwork = grid_network(4, 1.0)
    whole = PlayerMPC(net, tuple(range(16)), 14, 998.4, 1.0, 0.5)
    single = PlayerMPC(net, (5,), 14, 998.4, 1.0, 0.5)
    assert whole._compiled.activeset is None and single._compiled.activeset is not None


def _cen_states(config: Config) -> list[np.ndarray]:
    """The states CEN's one player (above the active-set threshold) solves in closed loop."""
    seen: list[np.ndarray] = []
    original = PlayerMPC.solve

    def recorded(self: PlayerMPC, x0: np.ndarray) -> Any:
        seen.append(np.array(x0))
        return original(self, x0)

    PlayerMPC.solve = recorded  # type: ignore[method-assign]
    try:
        simulate(config, "cen")
    finally:
        PlayerMPC.solve = original  # type: ignore[method-assign]
    return seen


def test_a_large_player_is_hot_started_from_its_last_working_set(paper_config: Config) -> None:
    """On the interior-point route the polish's iterations start from the last working set.

    Along CEN's closed loop most solves are certified that way (0 iterations: Clarabel
    is not called), and every plan is bit-identical to the reference route's (Clarabel,
    polished from its own point): both land on the optimum's canonical working set.
    """
    c = paper_config
    net = network_from_config(c)
    args = (net, tuple(range(16)), c.horizon, c.state_weight, c.input_weight, c.setpoint)
    hot, ref = PlayerMPC(*args), PlayerMPC(*args, active_set=False)
    assert hot._compiled.activeset is None  # the interior-point route
    n_hot = 0
    for x0 in _cen_states(c):
        a, b = hot.solve(x0), ref.solve(x0)
        n_hot += a.iterations == 0
        assert b.iterations > 0 and a.polished and b.polished
        np.testing.assert_array_equal(a.u, b.u)
        np.testing.assert_array_equal(a.x, b.x)
    assert n_hot >= 25  # of 50 solves (measured: 50, the first from the empty set)


@pytest.mark.parametrize("nodes", [tuple(range(16)), (0, 1, 2, 4, 5, 6, 8, 9)])
def test_a_first_solve_on_the_interior_point_route_needs_no_interior_point(
    paper_config: Config, nodes: tuple[int, ...], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A fresh player's first solve starts the iterations from the empty working set.

    They land (0 iterations: Clarabel is not called) on the canonical set, with the
    bits of the reference route's polished Clarabel point; where they decline, the
    player solves with Clarabel and gets the same bits.
    """
    c = paper_config
    net = network_from_config(c)
    args = (net, nodes, c.horizon, c.state_weight, c.input_weight, c.setpoint)
    states = [s[list(nodes)] for s in _cen_states(c)[::10]]
    for x0 in states:
        fresh, ref = PlayerMPC(*args), PlayerMPC(*args, active_set=False)
        assert fresh._compiled.activeset is None  # the interior-point route
        a, b = fresh.solve(x0), ref.solve(x0)
        assert a.iterations == 0 and b.iterations > 0 and a.polished and b.polished
        np.testing.assert_array_equal(a.u, b.u)
        np.testing.assert_array_equal(a.x, b.x)
    declined = PlayerMPC(*args)
    polisher = declined._compiled.polisher
    assert polisher is not None
    iterate = polisher.iterate

    def decline_starts(b: np.ndarray, active: np.ndarray, **kw: Any) -> Any:
        return None if kw.get("canonical_only") else iterate(b, active, **kw)

    monkeypatch.setattr(polisher, "iterate", decline_starts)
    d, b = declined.solve(states[0]), PlayerMPC(*args, active_set=False).solve(states[0])
    assert d.iterations > 0 and d.polished  # Clarabel solved, then the polish
    np.testing.assert_array_equal(d.u, b.u)


@pytest.mark.parametrize("seed", range(5))
def test_a_hot_start_from_a_wrong_last_working_set_is_still_exact(
    paper_config: Config, seed: int
) -> None:
    """A wrong last working set costs iterations or a Clarabel solve, never a bit.

    From a random working set the iterations either land on the optimum's canonical
    set or decline (then Clarabel solves): the plan is bit-identical to a fresh
    player's either way.
    """
    c = paper_config
    net = network_from_config(c)
    args = (net, tuple(range(16)), c.horizon, c.state_weight, c.input_weight, c.setpoint)
    hot, ref = PlayerMPC(*args), PlayerMPC(*args, active_set=False)
    rng = np.random.default_rng(seed)
    states = _cen_states(c)
    hot.solve(states[0])
    assert hot._last_active is not None
    for x0 in states[1::7]:
        hot._last_active = rng.random(hot._last_active.size) < rng.uniform(0.05, 0.6)
        a = hot.solve(x0)
        fresh = PlayerMPC(*args).solve(x0)
        np.testing.assert_array_equal(a.u, fresh.u)
        b = ref.solve(x0)
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=AGREE * (1.0 + np.abs(b.u).max()))


def test_no_hot_start_without_a_unique_optimum(paper_config: Config) -> None:
    """With ``input_weight = 0`` optima may tie: every solve goes through Clarabel."""
    c = paper_config
    net = network_from_config(c)
    mpc = PlayerMPC(net, tuple(range(16)), c.horizon, c.state_weight, 0.0, c.setpoint)
    assert mpc._compiled.polisher is not None and not mpc._compiled.polisher.unique
    for x in (0.2, 0.5, 0.21):
        assert mpc.solve(np.full(16, x)).iterations > 0


def test_blocked_matmul_is_the_product() -> None:
    rng = np.random.default_rng(0)
    L, R = rng.normal(size=(150, 70)), rng.normal(size=(70, 130))
    np.testing.assert_allclose(blocked_matmul(L, R), L @ R, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("scheme", "cost"), [("cen", None), ("dec", None), ("coo", "a"), ("coo", "b"), ("cir", "b")]
)
def test_the_papers_experiment_makes_the_same_decisions_on_both_routes(
    paper_config: Config, scheme: str, cost: str | None
) -> None:
    """Issue 16: every bargaining decision as on the reference route, costs to 1e-9 relative.

    The reference route is the one before issue 16: cvxpy's compiled QP, Clarabel, polish.
    """
    ref_config = paper_config.replace(qp_backend="cvxpy")
    ref_bank = ControllerBank(network_from_config(ref_config), ref_config, active_set=False)
    ref = simulate(ref_config, scheme, cost, bank=ref_bank)
    new = simulate(paper_config, scheme, cost)
    decisions = [(e.step, e.p1, e.p2, e.merged) for e in new.events]
    assert decisions == [(e.step, e.p1, e.p2, e.merged) for e in ref.events]
    assert new.accumulated_cost == pytest.approx(ref.accumulated_cost, rel=1e-9)
    for a, b in zip(new.events, ref.events, strict=True):
        assert a.J12 == pytest.approx(b.J12, rel=1e-9)


def _cached_margin(solver: ActiveSetSolver, key: bytes, x0: np.ndarray) -> tuple[float, float]:
    """The cheap certificate of a cached working set's map at ``x0``, and the full one.

    The cheap one checks the signs of slacks and multipliers and bounds the residuals
    that vanish on the set; the full one recomputes the KKT conditions at the point.
    """
    maps = solver._sets[key]
    assert maps is not None
    if maps.coef_on is None:  # built on a set's second certified use: build it now
        solver._full_map(maps)
    b = solver.qp.b(x0)
    z, cheap = solver._certify(maps, x0, b, maps.UL @ x0 + maps.ul0)
    return cheap, _certificate(solver.qp, z, b)


def test_a_cached_working_set_is_certified_at_every_state_and_refused_where_wrong() -> None:
    """Issue 16: the map of a working set is certified per solve by cheap affine checks.

    Where the cached set is right for a new ``x0`` the cheap certificate holds, and so
    does the full KKT check at its point; where it is wrong (the state moved from above
    the set-point to well below it: other bounds are active) it fails, and the solve
    from that stale hot start finds the right set and is exact.
    """
    net = grid_network(3, 1.0, input_max=0.3, source_max=0.1)
    mpc = PlayerMPC(net, (0, 1), 4, 10.0, 1.0, 0.5)
    solver = mpc._compiled.activeset
    assert solver is not None
    model = solver.new_model()
    high, near, low = np.array([0.9, 0.8]), np.array([0.9001, 0.7999]), np.array([0.1, 0.1])
    first = solver.solve(model, high, mpc.qp.b(high))
    assert first is not None
    (key,) = solver._sets.keys()  # one working set met so far, its map built
    cheap, full = _cached_margin(solver, key, near)
    assert cheap <= POLISH_TOL and full <= POLISH_TOL
    cheap, full = _cached_margin(solver, key, low)
    assert cheap > POLISH_TOL and full > POLISH_TOL  # the cached set is wrong there
    hot = solver.solve(model, low, mpc.qp.b(low))  # hot start from the stale set
    assert hot is not None
    cold = solver.solve(solver.new_model(), low, mpc.qp.b(low))
    assert cold is not None
    np.testing.assert_array_equal(hot[0], cold[0])
    assert _certificate(mpc.qp, hot[0], mpc.qp.b(low)) <= POLISH_TOL
    new_key = next(  # the set the stale start moved to, certified there
        k for k, m in solver._sets.items() if k != key and m is not None and m.uses
    )
    cheap, full = _cached_margin(solver, new_key, low)
    assert cheap <= POLISH_TOL and full <= POLISH_TOL


def test_the_last_certified_set_is_reused_without_daqp_and_gives_a_fresh_solves_bits() -> None:
    """A solve first tries the player's last certified working set (0 DAQP iterations).

    Near the last state the set is still optimal: the plan comes without DAQP and is
    bit-identical to a fresh workspace's (the plan is a function of the set and ``x0``).
    Far from it (other bounds active) the set is refused and DAQP runs.
    """
    net = grid_network(3, 1.0, input_max=0.3, source_max=0.1)
    mpc = PlayerMPC(net, (0, 1), 4, 10.0, 1.0, 0.5)
    solver = mpc._compiled.activeset
    assert solver is not None
    ws = solver.new_model()
    high, near, low = np.array([0.9, 0.8]), np.array([0.9001, 0.7999]), np.array([0.1, 0.1])
    first = solver.solve(ws, high, mpc.qp.b(high))
    assert first is not None and first[1] > 0 and ws.last is not None
    again = solver.solve(ws, near, mpc.qp.b(near))
    fresh = solver.solve(solver.new_model(), near, mpc.qp.b(near))
    assert again is not None and fresh is not None
    assert again[1] == 0 and fresh[1] > 0  # the reused set needed no DAQP iteration
    np.testing.assert_array_equal(again[0], fresh[0])
    assert _certificate(mpc.qp, again[0], mpc.qp.b(near)) <= POLISH_TOL
    moved = solver.solve(ws, low, mpc.qp.b(low))
    assert moved is not None and moved[1] > 0  # the last set is wrong at low: DAQP ran
    cold = solver.solve(solver.new_model(), low, mpc.qp.b(low))
    assert cold is not None
    np.testing.assert_array_equal(moved[0], cold[0])


@pytest.mark.parametrize("seed", range(5))
def test_the_chain_solve_by_powers_of_n_is_forward_substitution(seed: int) -> None:
    """``A_x^-1 R`` as ``(I + N)(I + N^2)...R`` equals a triangular solve, both ways."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from coal.activeset import _UnitTriangular

    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 80))
    N = sp.random(n, n, density=0.08, random_state=seed, format="csr")
    A = (sp.eye(n) - sp.tril(N, k=-1)).tocsc()
    chain = _UnitTriangular(A)
    assert chain.lu is None  # the unit lower triangular route
    R = rng.normal(size=(n, 3))
    for trans in (False, True):
        M = (A.T if trans else A).tocsr()
        ref = spla.spsolve_triangular(M, R, lower=not trans, unit_diagonal=True)
        np.testing.assert_allclose(chain.solve(R, trans=trans), ref, rtol=0, atol=1e-12)
    # not unit triangular: the sparse LU route, same answer
    B = (A + sp.diags(rng.uniform(0.5, 1.5, n))).tocsc()
    lu_chain = _UnitTriangular(B)
    assert lu_chain.lu is not None
    np.testing.assert_allclose(B @ lu_chain.solve(R), R, rtol=0, atol=1e-10)


def _entry_bytes(maps: Any) -> int:
    """The measured bytes of one cached working-set map (its arrays)."""
    arrays = [maps.UL, maps.ul0, maps.at_lo, maps.at_hi, maps.sign, maps.lo_free, maps.hi_free]
    return sum(a.nbytes for a in arrays) + (0 if maps.coef_on is None else maps.coef_on.nbytes)


def _solver_bytes(solver: ActiveSetSolver, x0s: list[np.ndarray]) -> int:
    """The solver's arrays and DAQP's workspace, plus a cache full of its largest map.

    The maps are measured on the sets met from ``x0s`` (residual bounds built).
    """
    ws = solver.new_model()
    for x0 in x0s:
        solver.solve(ws, x0, solver.qp.b(x0))
    maps = [m for m in solver._sets.values() if m is not None]
    for m in maps:
        if m.coef_on is None:
            solver._full_map(m)
    return solver.array_bytes() + solver.cache_size * max(_entry_bytes(m) for m in maps)


@pytest.mark.parametrize("horizon", [8, 14, 20, 25])
def test_an_active_set_player_stays_within_its_memory_bound(horizon: int) -> None:
    """Issue 16: arrays, DAQP's workspace and a full map cache within MAX_PLAYER_BYTES."""
    from coal.mpc import MAX_PLAYER_BYTES

    net = grid_network(4, 1.0)
    players = [(0, 1, 4, 5), (5, 6, 9, 10), (0, 1, 2, 3), (0, 4, 8, 12, 13), (5,), (0, 1)]
    rng = np.random.default_rng(horizon)
    on_path = 0
    for nodes in players:
        solver = PlayerMPC(net, nodes, horizon, 998.4, 1.0, 0.5)._compiled.activeset
        if solver is not None:
            on_path += 1
            x0s = list(rng.uniform(0.2, 0.8, size=(6, len(nodes))))
            assert _solver_bytes(solver, x0s) <= MAX_PLAYER_BYTES
    assert on_path >= 2


def test_the_map_cache_gives_way_to_the_arrays_under_a_tight_bound() -> None:
    net = grid_network(4, 1.0)
    qp = PlayerMPC(net, (0, 1, 4, 5), 14, 998.4, 1.0, 0.5).qp
    u_col = 4 * 15
    roomy = ActiveSetSolver(qp, u_col)
    tight = ActiveSetSolver(qp, u_col, max_bytes=roomy.array_bytes() + 1)
    assert roomy.cache_size > 2 and tight.cache_size == 2  # the floor: two maps
    entry = 2 * roomy.F.nbytes + 5 * roomy.f0.nbytes + 8 * (qp.b0.size - qp.n_zero)
    assert ActiveSetSolver(qp, u_col, max_bytes=roomy.array_bytes() + 3 * entry).cache_size == 3


def test_a_kept_elimination_is_shared_read_only_and_changes_no_bit() -> None:
    """Players that differ only in weights or bounds share their states' elimination."""
    import coal.activeset as AS

    net = grid_network(4, 1.0)
    AS._ELIMINATIONS.clear()
    a = PlayerMPC(net, (0, 1), 8, 998.4, 1.0, 0.5)._compiled.activeset
    b = PlayerMPC(net, (0, 1), 8, 300.0, 2.0, 0.5)._compiled.activeset  # other weights
    assert a is not None and b is not None and len(AS._ELIMINATIONS) == 1
    assert b._Su is a._Su and not a._Su.flags.writeable
    AS._ELIMINATIONS.clear()  # a fresh elimination: the same bits
    fresh = PlayerMPC(net, (0, 1), 8, 300.0, 2.0, 0.5)._compiled.activeset
    assert fresh is not None and fresh._Su is not b._Su
    np.testing.assert_array_equal(fresh._H, b._H)
    x0 = np.array([0.9, 0.2])
    out_b = b.solve(b.new_model(), x0, b.qp.b(x0))
    out_f = fresh.solve(fresh.new_model(), x0, fresh.qp.b(x0))
    assert out_b is not None and out_f is not None
    np.testing.assert_array_equal(out_b[0], out_f[0])
