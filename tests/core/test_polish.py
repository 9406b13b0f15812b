"""The active-set polish on random QPs, against an independent exact solver.

The reference enumerates every active set of a small strictly convex QP and
solves its KKT system: the one set whose point is feasible and whose multipliers
are non-negative is the unique optimum. The polish starts from Clarabel's
interior-point pair and must land on that optimum to rounding, or decline.
"""

from __future__ import annotations

import itertools

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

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
