"""The active-set polish on random QPs, against an independent exact solver.

The reference enumerates every active set of a small strictly convex QP and
solves its KKT system: the one set whose point is feasible and whose multipliers
are non-negative is the unique optimum. The polish starts from Clarabel's
interior-point pair and must land on that optimum to rounding, or decline.
"""

from __future__ import annotations

import dataclasses
import functools
import gc
import itertools
import weakref

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from coal import polish
from coal.polish import ActiveSetPolisher
from coal.qp import QPData


def _random_qp(seed: int) -> tuple[QPData, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``min 1/2 z'Pz + c'z`` s.t. one equality, bounds ``0 <= z <= ub`` and general rows."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 5))
    L = rng.normal(size=(n, n))
    P = L @ L.T + 0.1 * np.eye(n)
    if rng.random() < 0.5:  # the MPC's Hessian is diagonal: exercise that path too
        P = np.diag(np.diag(P))
    c = rng.normal(size=n) * 3
    Aeq = rng.normal(size=(1, n))
    beq = Aeq @ rng.uniform(0.2, 0.8, size=n)  # a feasible interior point exists
    k = int(rng.integers(0, 3))
    G = rng.normal(size=(k, n))
    h = G @ rng.uniform(0.2, 0.8, size=n) + rng.uniform(0.0, 0.5, size=k)
    ub = np.full(n, 1.0)
    # rows: equality; -z <= 0; z <= ub; G z <= h  (the single-entry rows are the bounds)
    A = np.vstack([Aeq, -np.eye(n), np.eye(n), G])
    b = np.concatenate([beq, np.zeros(n), ub, h])
    qp = QPData(
        P=sp.triu(sp.csc_matrix(P)).tocsc(),
        c=c,
        A=sp.csc_matrix(A),
        b0=b,
        Bx=np.zeros((b.size, 0)),
        cones=[clarabel.ZeroConeT(1), clarabel.NonnegativeConeT(b.size - 1)],
        n_zero=1,
        n_nonneg=b.size - 1,
    )
    return qp, P, c, A, b


def _exact_optimum(P: np.ndarray, c: np.ndarray, A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Enumerate active sets of the inequality rows 1..m; return the KKT point."""
    n, rows = P.shape[0], A.shape[0]
    for size in range(rows):
        for subset in itertools.combinations(range(1, rows), size):
            work = [0, *subset]
            Aw = A[work]
            K = np.block([[P, Aw.T], [Aw, np.zeros((len(work), len(work)))]])
            if np.linalg.matrix_rank(K) < K.shape[0]:
                continue
            sol = np.linalg.solve(K, np.concatenate([-c, b[work]]))
            z, y = sol[:n], sol[n:]
            if np.all(A[1:] @ z <= b[1:] + 1e-10) and np.all(y[1:] >= -1e-10):
                return z
    raise AssertionError("no active set gives a KKT point")


def _clarabel(qp: QPData) -> clarabel.DefaultSolution:
    settings_ = clarabel.DefaultSettings()
    settings_.verbose = False
    return clarabel.DefaultSolver(qp.P, qp.c, qp.A, qp.b0, qp.cones, settings_).solve()


@settings(max_examples=60)
@given(st.integers(0, 2**31 - 1))
def test_polish_lands_on_the_exact_optimum_of_a_random_qp(seed: int) -> None:
    qp, P, c, A, b = _random_qp(seed)
    sol = _clarabel(qp)
    if str(sol.status) != "Solved":  # the random equality may leave the box empty
        return
    exact = _exact_optimum(P, c, A, b)
    z = ActiveSetPolisher(qp).polish(b, np.asarray(sol.s), np.asarray(sol.z))
    assert z is not None, "the polish declined a well-posed QP"
    np.testing.assert_allclose(z, exact, rtol=0, atol=1e-9)
    # exact: bounds that are active hold to rounding, not to the interior-point tolerance
    active = np.isclose(exact, 0.0, atol=1e-9)
    assert np.all(np.abs(z[active]) <= 1e-12)


def test_interior_point_alone_leaks_where_the_polish_does_not() -> None:
    # min (z0 - 1)^2 + (z1 + 1)^2, 0 <= z <= 2: the exact z1 is 0, at its bound
    qp = QPData(
        P=sp.csc_matrix(np.diag([2.0, 2.0])),
        c=np.array([-2.0, 2.0]),
        A=sp.csc_matrix(np.vstack([-np.eye(2), np.eye(2)])),
        b0=np.array([0.0, 0.0, 2.0, 2.0]),
        Bx=np.zeros((4, 0)),
        cones=[clarabel.NonnegativeConeT(4)],
        n_zero=0,
        n_nonneg=4,
    )
    sol = _clarabel(qp)
    assert 0.0 < abs(sol.x[1]) < 1e-6  # the interior-point leak
    z = ActiveSetPolisher(qp).polish(qp.b0, np.asarray(sol.s), np.asarray(sol.z))
    assert z is not None
    assert z[1] == 0.0 and z[0] == pytest.approx(1.0, abs=1e-15)


def test_a_working_set_larger_than_the_cache_is_not_kept_and_changes_no_bit() -> None:
    """Issue 16: the cache's byte bound holds; a set it cannot keep is factorised per polish.

    A 16-node player's sparse factors exceed a 1-byte cache: nothing is kept, and the
    polished point is bit-identical to that of a polisher whose cache keeps every set.
    """
    from coal.mpc import PlayerMPC, clarabel_settings
    from coal.network import grid_network

    net = grid_network(4, 1.0)
    mpc = PlayerMPC(net, tuple(range(16)), 8, 998.4, 1.0, 0.5, active_set=False)
    qp = mpc.qp
    tight = ActiveSetPolisher(qp, cache_bytes=1)
    roomy = ActiveSetPolisher(qp, cache_bytes=1 << 30)
    for x in (0.25, 0.6, 0.25):
        b = qp.b(np.full(16, x))
        sol = clarabel.DefaultSolver(qp.P, qp.c, qp.A, b, qp.cones, clarabel_settings()).solve()
        s, y = np.asarray(sol.s), np.asarray(sol.z)
        z_tight, z_roomy = tight.polish(b, s, y), roomy.polish(b, s, y)
        assert z_tight is not None and z_roomy is not None
        np.testing.assert_array_equal(z_tight, z_roomy)
    assert not [ws for ws in tight._sets.values() if ws is not None] and tight._bytes == 0
    assert roomy._bytes > 1  # the roomy cache did keep factors: the bound was what differed
    assert tight.n_factorizations > roomy.n_factorizations  # the revisited state missed


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**16), picks=st.lists(st.booleans(), min_size=8, max_size=8))
def test_a_kkt_block_is_the_principal_submatrix_of_the_full_kkt_matrix(
    seed: int, picks: list[bool]
) -> None:
    """The numpy gather equals scipy's indexing of [[P, A'], [A, 0]], and is canonical."""
    qp, P, _, A, _ = _random_qp(seed)
    pol = ActiveSetPolisher(qp)
    full = np.block([[P, A.T], [A, np.zeros((A.shape[0],) * 2)]])
    size = full.shape[0]
    idx = np.flatnonzero(np.resize(np.array(picks), size))
    K = pol.kkt_block(idx)
    np.testing.assert_array_equal(K.toarray(), full[np.ix_(idx, idx)])
    assert K.has_canonical_format
    assert np.all(pol._K_pos == -1)  # the scratch map is left clean for the next call


def test_iterations_from_any_guess_land_on_the_exact_optimum_or_decline() -> None:
    """The hot start of the interior-point path (coal.mpc): no interior point, any guess.

    Diagonal positive Hessians make the optimum unique (``ActiveSetPolisher.unique``);
    from a random working set the iterations either decline or return that optimum,
    lying on a working set that gives the same point when started from.
    """
    solved = landed = 0
    for seed in range(40):
        qp, P, c, A, b = _random_qp(seed)
        P = np.diag(np.diag(P))
        qp = dataclasses.replace(qp, P=sp.triu(sp.csc_matrix(P)).tocsc())
        if str(_clarabel(qp).status) != "Solved":  # the random equality may leave the box empty
            continue
        solved += 1
        pol = ActiveSetPolisher(qp)
        assert pol.unique
        ref = _exact_optimum(P, c, A, b)
        rng = np.random.default_rng(seed)
        for _ in range(10):
            out = pol.iterate(b, rng.random(b.size - qp.n_zero) < 0.5)
            if out is None:
                continue
            landed += 1
            np.testing.assert_allclose(out[0], ref, rtol=0, atol=1e-9 * (1 + np.abs(ref).max()))
            again = pol.iterate(b, out[1])
            assert again is not None
            np.testing.assert_array_equal(again[0], out[0])
    assert solved >= 20 and landed >= 20  # measured: 40 QPs, 49 of 400 random guesses land


def test_a_hessian_with_a_zero_weight_is_not_unique() -> None:
    """A zero diagonal entry (``q = 0`` or ``r = 0``): optima may tie, no hot start."""
    qp, P, *_ = _random_qp(3)
    D = np.diag(np.diag(P))
    D[0, 0] = 0.0
    qp = dataclasses.replace(qp, P=sp.triu(sp.csc_matrix(D)).tocsc())
    assert not ActiveSetPolisher(qp).unique


def test_an_evicted_polisher_is_freed_without_the_cyclic_garbage_collector() -> None:
    """Issue 16: no reference cycle keeps a dropped player's factors alive.

    A sweep's bank evicts players all the time; with a cycle between a polisher and
    its working sets each one waited for the cyclic GC (a chunk's peak RSS doubled).
    """
    qp, *_, b = _random_qp(1)
    sol = _clarabel(qp)
    pol = ActiveSetPolisher(qp)
    assert pol.polish(b, np.asarray(sol.s), np.asarray(sol.z)) is not None
    assert any(ws is not None for ws in pol._sets.values())
    ref = weakref.ref(pol)
    gc.disable()
    try:
        del pol
        assert ref() is None
    finally:
        gc.enable()


def test_the_point_lies_on_the_canonical_working_set_whatever_the_guess() -> None:
    """Degenerate rows (zero slack, zero multiplier) are consistent in or out of a set;
    the point is put on the set of every row at its bound, so its bits do not depend on
    the guess the iterations started from.
    """
    from coal.mpc import PlayerMPC, clarabel_settings
    from coal.network import grid_network

    net = grid_network(3, 1.0)
    mpc = PlayerMPC(net, (0, 1, 3, 4), 6, 30.0, 1.0, 0.5, active_set=False)
    qp = mpc.qp
    pol = ActiveSetPolisher(qp)
    rng = np.random.default_rng(0)
    # Nodes at their set-point (0.5) keep their flows shut with zero multipliers.
    at_setpoint = [[0.5, 0.5, 0.5, 0.5], [0.5, 0.5, 0.7, 0.5], [0.6, 0.5, 0.5, 0.5]]
    landed = 0
    for x in [*np.array(at_setpoint), *rng.uniform(0.3, 0.7, size=(3, 4))]:
        b = qp.b(x)
        sol = clarabel.DefaultSolver(qp.P, qp.c, qp.A, b, qp.cones, clarabel_settings()).solve()
        ref = pol.iterate(b, pol.guess(np.asarray(sol.s), np.asarray(sol.z)))
        assert ref is not None
        z_ref, canon = ref
        slack = (b - qp.A @ z_ref)[qp.n_zero :]
        np.testing.assert_array_equal(canon, slack / (1 + np.abs(b).max()) <= 1e-11)
        for _ in range(20):
            out = pol.iterate(b, canon ^ (rng.random(canon.size) < 0.1))
            if out is not None:
                landed += 1
                np.testing.assert_array_equal(out[0], z_ref)  # measured: 20 of 200 differed
                np.testing.assert_array_equal(out[1], canon)  # before the canonical set
    assert landed >= 100


# ---------------------------------------------------------------- the banded Schur route


def _grid_player(nodes: tuple[int, ...], horizon: int = 14) -> QPData:
    from coal.mpc import PlayerMPC
    from coal.network import grid_network

    mpc = PlayerMPC(grid_network(4, 1.0), nodes, horizon, 30.0, 1.0, 0.5, active_set=False)
    return mpc.qp


@pytest.mark.parametrize("nodes", [(5,), (0, 1, 4, 5), tuple(range(16))])
def test_the_banded_schur_route_equals_the_sparse_lu_on_every_working_set(
    nodes: tuple[int, ...], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The equality rows' Schur complement, factorised as a band, solves the same systems.

    Both routes land on the same working sets, at points that agree to rounding; the
    Schur route was taken (its solves are the band's), and a polisher whose band limit
    excludes every QP takes the sparse LU.
    """
    from coal.mpc import clarabel_settings

    qp = _grid_player(nodes)
    schur = ActiveSetPolisher(qp)
    assert schur.schur() is not None
    monkeypatch.setattr(polish, "SCHUR_BANDWIDTH", -1)
    lu = ActiveSetPolisher(qp)
    assert lu.schur() is None
    rng = np.random.default_rng(len(nodes))
    for x in [np.full(len(nodes), 0.5), *rng.uniform(0.2, 0.8, size=(4, len(nodes)))]:
        b = qp.b(x)
        sol = clarabel.DefaultSolver(qp.P, qp.c, qp.A, b, qp.cones, clarabel_settings()).solve()
        guess = schur.guess(np.asarray(sol.s), np.asarray(sol.z))
        a, c = schur.iterate(b, guess), lu.iterate(b, guess)
        assert a is not None and c is not None
        np.testing.assert_array_equal(a[1], c[1])
        np.testing.assert_allclose(a[0], c[0], rtol=0, atol=1e-11 * (1 + np.abs(c[0]).max()))

    def banded(pol: ActiveSetPolisher) -> int:
        return sum(isinstance(ws.solve, functools.partial) for ws in pol._sets.values() if ws)

    assert banded(schur) > 0 and banded(lu) == 0


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**16))
def test_the_band_is_the_schur_complement_for_any_weights(seed: int) -> None:
    """``S(w) = A_G diag(w) A_G'``: the band holds its lower diagonals, and nothing lies outside."""
    qp = _grid_player((0, 1, 4, 5), horizon=6)
    sc = ActiveSetPolisher(qp).schur()
    assert sc is not None
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.0, 3.0, size=qp.c.size) * (rng.random(qp.c.size) < 0.7)
    A_G = sc.A.toarray()
    S = (A_G * w) @ A_G.T
    ab = np.asarray(sc.band_map @ w).reshape(sc.width + 1, sc.m)
    tol = 1e-14 * (1 + np.abs(S).max())
    for k in range(sc.width + 1):
        np.testing.assert_allclose(ab[k, : sc.m - k], np.diag(S, -k), rtol=0, atol=tol)
    assert np.abs(np.tril(S, -sc.width - 1)).max(initial=0.0) == 0.0
    assert sc.width < sc.m / 4  # a band indeed: the chain couples neighbouring stages only


def test_a_singular_schur_complement_is_a_degenerate_working_set() -> None:
    """Every variable fixed: ``S = 0`` is not positive definite, and the set is refused."""
    qp = _grid_player((5,))
    sc = ActiveSetPolisher(qp).schur()
    assert sc is not None
    with pytest.raises(np.linalg.LinAlgError):
        sc.factor(np.zeros(qp.c.size))


def test_a_non_diagonal_hessian_keeps_the_sparse_lu() -> None:
    """The elimination needs ``P`` diagonal and positive: otherwise no Schur route."""
    qp = _grid_player((0, 1, 4, 5))
    n = qp.c.size
    coupled = sp.triu(qp.P + sp.diags([0.1 * np.ones(n - 1)], [1], shape=(n, n))).tocsc()
    assert ActiveSetPolisher(dataclasses.replace(qp, P=coupled)).schur() is None
