"""Exact active-set polishing of an interior-point QP solution.

An interior-point solution leaves flows of order ``sqrt(tol)`` where the exact
optimum is 0 (a node at its set-point keeps its outflows slightly open); in
closed loop that water leaks into the neighbours. :class:`ActiveSetPolisher`
imposes the constraints that the primal-dual pair identifies as active as
equalities, solves the KKT system of that equality-constrained QP exactly, and
corrects the guess by active-set iterations until slacks and multipliers have
the right signs to rounding: the polished point is then the QP's exact
optimum, whatever interior point it started from. It is accepted only if it
satisfies the KKT conditions (primal and dual feasibility, stationarity) to
:data:`POLISH_TOL`. This is the polishing step of OSQP (Stellato et al., 2020,
Sec. 4), applied to Clarabel's output.

It depends only on the QP data (:class:`~coal.qp.QPData`), not on the MPC.
"""

from __future__ import annotations

import functools
import warnings
from collections import OrderedDict
from typing import Any, TypeAlias

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from coal.qp import QPData

__all__ = ["EXACT_TOL", "POLISH_TOL", "ActiveSetPolisher", "kkt_violation"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Matrix: TypeAlias = FloatArray | sp.csr_matrix

#: KKT tolerance of an accepted polished point, relative to the data scale.
POLISH_TOL = 1e-9

#: Sign tolerance (slacks and multipliers, relative) at which the active-set
#: iterations stop: rounding level, so the polished point is the exact optimum.
EXACT_TOL = 1e-11

#: QPs with at most this many variables are polished with dense arrays: numpy
#: matrix-vector products are then cheaper than scipy.sparse ones.
DENSE_VARIABLES = 64

#: Reduced KKT systems up to this size are inverted densely, larger ones get a
#: sparse LU. Dense matrix-matrix work stays below 64: beyond it OpenBLAS goes
#: multi-threaded, measured 1000x slower on a loaded 2-core machine.
DENSE_KKT = 64

#: Working sets of QPs with at most this many variables and rows store their whole
#: solution map ``b -> (z, y)`` as one matrix: an iteration is then one product.
OPERATOR_SIZE = DENSE_KKT

#: Largest half-bandwidth of the equality rows' Schur complement (:class:`_Schur`) that
#: is factorised as a band; wider ones (CEN on the 16 x 16 grid and larger) keep the
#: sparse LU of the whole reduced KKT system.
SCHUR_BANDWIDTH = 64

#: Active-set steps of a start from the empty working set (:meth:`ActiveSetPolisher.cold_start`).
COLD_ITERATIONS = 24


def kkt_violation(
    qp: QPData,
    z: FloatArray,
    y: FloatArray,
    b: FloatArray,
    Pz: FloatArray | None = None,
    A: Any | None = None,
    AT: Any | None = None,
) -> float:
    """Return the largest relative violation of the QP's KKT conditions at ``(z, y)``.

    The conditions of ``min 1/2 z'Pz + c'z  s.t.  Az + s = b, s in K``: stationarity
    ``Pz + c + A'y = 0`` (relative to ``1 + |Pz|`` or ``1 + |c|``, as the polish
    checks it), the equality rows ``(b - Az)_eq = 0`` and, on the inequality rows,
    ``s = b - Az >= 0``, ``y >= 0`` and complementarity ``s_i y_i = 0`` (relative
    to ``1 + |b|`` and the same scale). A point is certified when this is at most
    :data:`POLISH_TOL`.

    Parameters
    ----------
    qp
        The QP data.
    z, y
        Primal point and the multipliers of every row.
    b
        The right-hand side.
    Pz, A, AT
        ``P z`` with the symmetric Hessian, ``A`` and ``A'``, if the caller has them
        (dense or sparse); otherwise computed here.

    """
    if Pz is None:
        Pz = np.asarray((qp.P + sp.triu(qp.P, k=1).T) @ z)
    A = qp.A if A is None else A
    AT = qp.A.T if AT is None else AT
    n_eq = qp.n_zero
    scale_c = 1.0 + max(float(np.abs(Pz).max(initial=0.0)), float(np.abs(qp.c).max(initial=0.0)))
    scale_b = 1.0 + float(np.abs(b).max(initial=0.0))
    stat = float(np.abs(Pz + qp.c + AT @ y).max(initial=0.0)) / scale_c
    s = b - A @ z
    eq = float(np.abs(s[:n_eq]).max(initial=0.0)) / scale_b
    s_in, y_in = s[n_eq:], y[n_eq:]
    primal = float(-s_in.min(initial=0.0)) / scale_b
    dual = float(-y_in.min(initial=0.0)) / scale_c
    comp = float(np.abs(s_in * y_in).max(initial=0.0)) / (scale_b * scale_c)
    return max(stat, eq, primal, dual, comp)


class _WorkingSet:
    """The exact KKT solution of the QP with one working set, as a map ``b -> (z, y, s)``.

    Rows of the working set with a single nonzero (``x(0) = x0``, ``u >= 0``,
    ``u <= u_max``) fix their variable and are eliminated; what remains is::

        [[P_FF,  A_GF'], [z_F],   [-c_F - P_FX z_X]
         [A_GF,  0    ]] [y_G]  = [b_G  - A_GX z_X]

    over the free variables ``F`` and the other working rows ``G``. The multiplier
    of a row fixing a variable follows from that variable's stationarity. Small
    systems are inverted densely (those of the smallest QPs store the whole affine
    map ``b -> (z, y)``), large ones get a sparse LU. The route depends only on
    the sizes, so a point never depends on what the cache held before.
    """

    def __init__(self, pol: ActiveSetPolisher, active: NDArray[np.bool_]) -> None:
        # No reference back to ``pol``: a cycle would keep an evicted player's factors
        # alive until the cyclic garbage collector runs (measured: a sweep chunk's peak
        # RSS doubled). The polisher is passed to each call instead.
        n, n_eq, rows = pol.n, pol.n_eq, pol.rows
        work = np.concatenate([np.arange(n_eq), n_eq + np.flatnonzero(active)])
        single = pol.single[work]
        self.fix_rows = work[single]
        self.fixed = pol.single_col[self.fix_rows]
        if np.bincount(self.fixed, minlength=1).max(initial=0) > 1:
            raise _Degenerate("two working rows fix one variable")
        self.fix_coef = pol.single_coef[self.fix_rows]
        self.general = work[~single]
        is_free = np.ones(n, dtype=bool)
        is_free[self.fixed] = False
        self.free = np.flatnonzero(is_free)
        nF, nG = self.free.size, self.general.size
        # The reduced KKT matrix: the principal submatrix of the full one on the free
        # variables and the other working rows (not needed on the Schur route).
        block = np.concatenate([self.free, n + self.general])
        self.M: FloatArray | None = None
        self.nbytes = 0  # what the cache holds for this working set
        self.verified = False
        self.solve: Any
        if nF + nG <= DENSE_KKT:
            Kd = pol.kkt_block(block).toarray()
            with warnings.catch_warnings():
                warnings.simplefilter("error", sla.LinAlgWarning)
                try:
                    Kinv = sla.inv(Kd, check_finite=False)
                except (np.linalg.LinAlgError, sla.LinAlgWarning, ValueError) as exc:
                    raise _Degenerate("singular working set") from exc
            # Verified once: every solve then meets its equations to this residual.
            if np.abs(Kd @ Kinv - np.eye(nF + nG)).max(initial=0.0) > POLISH_TOL:
                raise _Degenerate("ill-conditioned working set")
            self.verified = True
            self.solve = Kinv.__matmul__
            self.nbytes = Kinv.nbytes
            # Decided by size alone, so a working set always gives the same bits.
            if max(n, rows) <= OPERATOR_SIZE:
                self._operator(pol, Kinv)
        elif (schur := pol.schur()) is not None and np.array_equal(self.general, schur.rows):
            # Only the equality rows are general: eliminate the free variables (P is
            # diagonal and positive) and factorise the banded Schur complement.
            w = np.zeros(n)
            w[self.free] = 1.0 / pol.p_diag[self.free]
            try:
                band = schur.factor(w)
            except np.linalg.LinAlgError as exc:  # A_GF rank-deficient: degenerate set
                raise _Degenerate("singular working set") from exc
            self.solve = functools.partial(schur.solve, band, w, self.free)
            self.nbytes = band.nbytes + w.nbytes
        else:
            try:
                # K is symmetric: a minimum-degree ordering of K' + K, not SuperLU's default
                # COLAMD (for K'K), measured 2-4x faster with 1.4-2.7x less fill (784 to
                # 13,888 rows, the CEN KKT systems of the 4x4 to 16x16 grids).
                lu = spla.splu(pol.kkt_block(block), permc_spec="MMD_AT_PLUS_A")
            except RuntimeError as exc:  # exactly singular: this working set is degenerate
                raise _Degenerate("singular working set") from exc
            self.solve = lu.solve
            self.nbytes = 12 * int(lu.nnz) + 16 * block.size  # factors' values and indices

    def _operator(self, pol: ActiveSetPolisher, Kinv: FloatArray) -> None:
        """Store ``[z; y] = M b + m0``, the same computation as :meth:`__call__`, unrolled."""
        nF, n, rows = self.free.size, pol.n, pol.rows
        P, AT, c = _dense(pol.P), _dense(pol.AT), pol.qp.c
        Dz = np.zeros((n, rows))  # z_X = Dz b
        Dz[self.fixed, self.fix_rows] = 1.0 / self.fix_coef
        R = np.vstack([-(P @ Dz)[self.free], (np.eye(rows) - _dense(pol.A) @ Dz)[self.general]])
        r0 = np.concatenate([-c[self.free], np.zeros(self.general.size)])
        KR, kr0 = Kinv @ R, Kinv @ r0
        Z, z0 = Dz, np.zeros(n)
        Z[self.free], z0[self.free] = KR[:nF], kr0[:nF]
        Y, y0 = np.zeros((rows, rows)), np.zeros(rows)
        Y[self.general], y0[self.general] = KR[nF:], kr0[nF:]
        Y[self.fix_rows] = -(P[self.fixed] @ Z + AT[self.fixed] @ Y) / self.fix_coef[:, None]
        y0[self.fix_rows] = -(P[self.fixed] @ z0 + c[self.fixed] + AT[self.fixed] @ y0) / (
            self.fix_coef
        )
        self.M, self.m0 = np.vstack([Z, Y]), np.concatenate([z0, y0])
        self.nbytes += self.M.nbytes + self.m0.nbytes

    def __call__(
        self, pol: ActiveSetPolisher, b: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Primal point, multipliers of every row and slacks ``b - A z``."""
        if self.M is not None:
            zy = self.M @ b + self.m0
            z, y = zy[: pol.n], zy[pol.n :]
            return z, y, b - pol.A @ z
        nF, c = self.free.size, pol.qp.c
        z = np.zeros(pol.n)
        z[self.fixed] = b[self.fix_rows] / self.fix_coef
        sol = self.solve(
            np.concatenate([-(c + pol.times_P(z))[self.free], (b - pol.A @ z)[self.general]])
        )
        z[self.free] = sol[:nF]
        y = np.zeros(pol.rows)
        y[self.general] = sol[nF:]
        # A row fixing a variable touches no other: its multiplier zeroes that variable's gradient.
        grad = (pol.times_P(z) + c + pol.AT @ y)[self.fixed]
        y[self.fix_rows] = -grad / self.fix_coef
        return z, y, b - pol.A @ z

    def accurate(
        self, pol: ActiveSetPolisher, z: FloatArray, y: FloatArray, slack: FloatArray
    ) -> bool:
        """Whether ``(z, y)`` meets stationarity and the working equalities to :data:`POLISH_TOL`.

        A densely inverted working set was verified when it was built; a point from
        a sparse LU is checked here.
        """
        if self.verified:
            return True
        Pz = pol.times_P(z)
        stat = float(np.abs(Pz + pol.qp.c + pol.AT @ y).max(initial=0.0))
        scale = max(1.0 + float(np.abs(Pz).max(initial=0.0)), 1.0 / pol.inv_c)
        eq = float(np.abs(slack[self.general]).max(initial=0.0))
        return stat <= POLISH_TOL * scale and eq <= POLISH_TOL * (1.0 + float(np.abs(slack).max()))


class _Degenerate(Exception):
    """A working set whose KKT system has no unique solution."""


class _Schur:
    """The equality rows' Schur complement ``S(w) = A_G diag(w) A_G'`` as a band, for any ``w``.

    With a diagonal positive Hessian, the reduced KKT system of a working set whose only
    general rows are the equality rows ``G`` (the integrator chain) eliminates its free
    variables: ``S y = A_G (w r_1) - r_2`` and ``z = w (r_1 - A_G' y)``, where ``w`` is
    ``1 / P`` on the free variables and 0 on the fixed ones. ``S``'s pattern is the same
    for every working set, and in the chain's time-major row order it is a band about as
    wide as the player has nodes, so LAPACK's banded Cholesky (``dpbtrf``) factorises it
    in ``O(rows * width^2)``: in a laptop sweep chunk a working set's set-up went from
    3.5 ms (mostly SuperLU on the whole reduced system) to 0.37 ms on average. The entries
    of the band are linear in ``w``: one sparse map, built once per polisher.
    """

    def __init__(self, A: sp.csr_matrix, rows: IntArray) -> None:
        A_G = sp.csr_matrix(A[rows])
        C = A_G.tocsc()
        C.sort_indices()
        m, n = A_G.shape
        # Every pair (e, f) of nonzeros sharing a column k adds A_ek A_fk w_k to S.
        counts = np.diff(C.indptr)
        col = np.repeat(np.arange(n), counts)
        reps = counts[col]
        e = np.repeat(np.arange(C.nnz), reps)
        f = (  # f runs over e's column: its start, plus 0 .. reps - 1
            np.repeat(C.indptr[col], reps)
            + np.arange(e.size)
            - np.repeat(np.cumsum(reps) - reps, reps)
        )
        r, q = C.indices[e], C.indices[f]
        low = r >= q  # the lower band: ab[r - q, q] = S[r, q] (LAPACK's lower form)
        e, f, r, q = e[low], f[low], r[low], q[low]
        self.width = int((r - q).max(initial=0))
        self.rows, self.m = rows, m
        self.band_map = sp.csr_matrix(
            (C.data[e] * C.data[f], ((r - q) * m + q, col[e])), shape=((self.width + 1) * m, n)
        )
        self.A, self.AT = A_G, A_G.T.tocsr()

    def factor(self, w: FloatArray) -> FloatArray:
        """Return the banded Cholesky factor of ``S(w)``; LinAlgError if not positive definite."""
        ab = np.asarray(self.band_map @ w).reshape(self.width + 1, self.m)
        return np.asarray(sla.cholesky_banded(ab, lower=True, check_finite=False))

    def solve(self, band: FloatArray, w: FloatArray, free: IntArray, rhs: FloatArray) -> FloatArray:
        """``[z_F; y_G]`` of the reduced KKT system, right-hand side ``[r_1 (on F); r_2]``."""
        r1 = np.zeros(w.size)
        r1[free] = rhs[: free.size]
        y = sla.cho_solve_banded(
            (band, True), self.A @ (w * r1) - rhs[free.size :], check_finite=False
        )
        return np.concatenate([(w * (r1 - self.AT @ y))[free], y])


class ActiveSetPolisher:
    """Exact solution of a player's QP on its active set (built once per compiled QP).

    For the rows ``A z + s = b`` of the non-negative cone, an active row is imposed
    as ``A_i z = b_i``; an inactive row gets ``y_i = 0``. Starting from the guess
    of the interior-point pair (``y_i > s_i``), primal-dual active-set iterations
    (Hintermuller, Ito & Kunisch, 2002) release rows with negative multipliers
    and add violated rows until the set repeats. This settles the degenerate rows
    an interior-point method leaves undecided, e.g. the flows of a node sitting at
    its set-point, where both slack and multiplier are zero.

    Each working set's KKT system is reduced and factorised once (see
    :class:`_WorkingSet`) and kept in a small LRU cache: a player in closed loop
    meets the same active sets again and again. The cache holds at most
    ``cache_size`` working sets and ``cache_bytes`` of factors; a working set whose
    factors alone exceed ``cache_bytes`` is used for its polish and not kept: a large
    player's sparse factors cost up to a megabyte each, and a sweep keeps dozens of
    players (issue 16). The default of 512 KiB keeps 3-6 working sets of the 4 x 4
    grid's large players (80-140 KiB each, 420-680 variables): at 64 KiB it kept none,
    and a sequential-pairing sweep point paid 2.4x the CPU. What the cache holds
    never changes a bit of a point.

    Attributes
    ----------
    n_factorizations
        Working sets factorised so far (cache misses).

    """

    def __init__(
        self, qp: QPData, max_iter: int = 8, cache_size: int = 64, cache_bytes: int = 512 * 1024
    ) -> None:
        self.qp, self.max_iter, self.cache_size = qp, max_iter, cache_size
        self.cache_bytes, self._bytes = cache_bytes, 0
        self.n, self.n_eq, self.rows = qp.c.size, qp.n_zero, qp.b0.size
        P = sp.coo_matrix(qp.P + sp.triu(qp.P, k=1).T)
        A = sp.csr_matrix(qp.A)
        A.sum_duplicates()
        self.dense = self.n <= DENSE_VARIABLES
        self.P: Matrix = P.toarray() if self.dense else P.tocsr()
        # The MPC's Hessian is diagonal: then P z is one elementwise product.
        diagonal = bool(np.all(P.row == P.col))
        self._P_diag = P.tocsr().diagonal() if diagonal else None
        #: Whether the optimum is unique whatever the working set it is found from
        #: (``P`` diagonal and positive: strictly convex), so that iterations from any
        #: guess (:meth:`iterate`) give the interior point's optimum.
        self.unique = self._P_diag is not None and bool(np.all(self._P_diag > 0))
        self.A: Matrix = A.toarray() if self.dense else A
        self.AT: Matrix = A.T.toarray() if self.dense else A.T.tocsr()
        # The full KKT matrix [[P, A'], [A, 0]], canonical CSC: each working set's
        # reduced system is a principal submatrix of it (:meth:`kkt_block`).
        K = sp.bmat([[P, A.T], [A, None]], format="csc")
        K.sort_indices()
        self._K_ptr, self._K_row, self._K_val = K.indptr.astype(np.int64), K.indices, K.data
        self._K_pos = np.full(K.shape[0], -1, dtype=np.int64)
        # Single-entry rows: their variable and coefficient (a bound, or x(0) = x0).
        self.single = np.diff(A.indptr) == 1
        self.single_col = np.full(self.rows, -1, dtype=np.int64)
        self.single_coef = np.zeros(self.rows)
        starts = A.indptr[:-1][self.single]
        self.single_col[self.single] = A.indices[starts]
        self.single_coef[self.single] = A.data[starts]
        self.inv_c = 1.0 / (1.0 + float(np.max(np.abs(qp.c), initial=0.0)))
        self._sets: OrderedDict[bytes, _WorkingSet | None] = OrderedDict()
        self.n_factorizations = 0
        self._schur: _Schur | bool | None = False  # False: not built yet

    @property
    def p_diag(self) -> FloatArray:
        """The Hessian's diagonal (only for a diagonal Hessian)."""
        assert self._P_diag is not None
        return np.asarray(self._P_diag)

    def schur(self) -> _Schur | None:
        """Return the equality rows' banded Schur complement, or ``None`` where it does not apply.

        It applies to a strictly convex QP with a diagonal Hessian (:attr:`unique`) whose
        Schur complement is a band at most :data:`SCHUR_BANDWIDTH` wide; built on the
        first large working set. The route depends on the QP alone, so a point never
        depends on what was solved before.
        """
        if self._schur is False:
            rows = np.flatnonzero(~self.single[: self.n_eq])
            schur = _Schur(self.A, rows) if self.unique and not self.dense and rows.size else None
            self._schur = schur if schur is not None and schur.width <= SCHUR_BANDWIDTH else None
        assert not isinstance(self._schur, bool)
        return self._schur

    def polish(self, b: FloatArray, s: FloatArray, y: FloatArray) -> FloatArray | None:
        """Return the polished primal point, or ``None`` if no consistent active set was found.

        The iterations (:meth:`iterate`) start from the rows that the interior-point
        pair ``(s, y)`` identifies as active (:meth:`guess`).
        """
        out = self.iterate(b, self.guess(s, y))
        return None if out is None else out[0]

    def guess(self, s: FloatArray, y: FloatArray) -> NDArray[np.bool_]:
        """Return the inequality rows that ``(s, y)`` identifies as active (``y_i > s_i``)."""
        n_eq = self.n_eq
        return np.asarray(y[n_eq:] > s[n_eq:])

    def iterate(
        self,
        b: FloatArray,
        active: NDArray[np.bool_],
        *,
        canonical_only: bool = False,
        max_iter: int | None = None,
    ) -> tuple[FloatArray, NDArray[np.bool_]] | None:
        """Active-set iterations from the guess ``active`` (one flag per inequality row).

        They run until the working set is consistent to rounding
        (:data:`EXACT_TOL`), which pins down the unique optimum whatever the guess
        was. If they stop short of that (a cycle, or ``max_iter``), the least
        violating point is kept. It is accepted only if it satisfies the KKT
        conditions to :data:`POLISH_TOL`: the signs are checked here, stationarity
        and the working equalities by the working set.

        The point returned lies on the *canonical* working set, every row at its
        bound at the accepted point (slack within :data:`EXACT_TOL`, relative): rows
        with zero slack and zero multiplier (a node at its set-point) are consistent
        in or out of a set, so the set the iterations stop at depends on the guess,
        and with it the point's last bits; the canonical set depends on the optimum
        alone. If the canonical set fails the checks, the point found is returned
        instead (``None`` with ``canonical_only``: the caller then has a guess that
        is a function of ``b``, the interior point's).

        Returns
        -------
        tuple or None
            The point and the working set it lies on, or ``None``.

        """
        n_eq = self.n_eq
        if self.rows == n_eq:  # no inequality: nothing for the interior point to leave undecided
            return None
        key = active.tobytes()
        inv_b = 1.0 / (1.0 + float(np.abs(b).max()))
        best, best_sign = None, POLISH_TOL
        for _ in range(self.max_iter if max_iter is None else max_iter):
            ws = self._working_set(key, active)
            if ws is None:  # singular or contradictory working set
                break
            z, y_rows, slack = ws(self, b)
            s_in, y_in = slack[n_eq:], y_rows[n_eq:]
            sign = -min(float(s_in.min()) * inv_b, float(y_in.min()) * self.inv_c)
            if sign <= best_sign:
                best, best_sign = (ws, z, y_rows, slack, active), sign
                if sign <= EXACT_TOL:
                    break
            active = y_in > s_in
            new_key = active.tobytes()
            if new_key == key:
                break
            key = new_key
        if best is None or not best[0].accurate(self, best[1], best[2], best[3]):
            return None
        z, slack, active = best[1], best[3], best[4]
        canon = np.asarray(slack[n_eq:] * inv_b <= EXACT_TOL)
        if np.array_equal(canon, active):
            return z, active
        ws = self._working_set(canon.tobytes(), canon)
        if ws is not None:
            zc, yc, sc = ws(self, b)
            sign = -min(float(sc[n_eq:].min()) * inv_b, float(yc[n_eq:].min()) * self.inv_c)
            if sign <= POLISH_TOL and ws.accurate(self, zc, yc, sc):
                return zc, canon
        return None if canonical_only else (z, active)

    def cold_start(self, b: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]] | None:
        """Iterate from the empty working set: the optimum without an interior point.

        The first step is the unconstrained optimum, the next ones add the bounds it
        violates and release wrong-signed ones (primal-dual active-set steps, at most
        :data:`COLD_ITERATIONS`). Only where a working set is cheap to factorise (the
        banded Schur route, or a dense system) and the optimum is unique; the point is
        put on the canonical working set (``canonical_only``), else ``None``.
        """
        if not self.unique or (not self.dense and self.schur() is None):
            return None
        empty = np.zeros(self.rows - self.n_eq, dtype=bool)
        return self.iterate(b, empty, canonical_only=True, max_iter=COLD_ITERATIONS)

    def kkt_block(self, idx: IntArray) -> sp.csc_matrix:
        """Return the principal submatrix of the full KKT matrix on ``idx`` (ascending), as CSC.

        Gathered from the full matrix's columns with numpy (a working set's system is
        built on every cache miss; scipy's indexing costs several times more). The
        entries keep their order, so the result is canonical.
        """
        ptr, pos = self._K_ptr, self._K_pos
        m = idx.size
        starts, counts = ptr[idx], ptr[idx + 1] - ptr[idx]
        ends = np.cumsum(counts)
        take = np.arange(ends[-1] if m else 0) + np.repeat(starts - ends + counts, counts)
        pos[idx] = np.arange(m)
        try:
            rows = pos[self._K_row[take]]
        finally:  # the scratch map must be clean for the next call, whatever happens
            pos[idx] = -1
        keep = rows >= 0
        indptr = np.zeros(m + 1, dtype=np.int64)
        np.cumsum(np.bincount(np.repeat(np.arange(m), counts)[keep], minlength=m), out=indptr[1:])
        K = sp.csc_matrix((self._K_val[take][keep], rows[keep], indptr), shape=(m, m))
        K.has_sorted_indices = True
        return K

    def times_P(self, z: FloatArray) -> FloatArray:
        """``P z`` with the full symmetric Hessian."""
        if self._P_diag is not None:
            return np.asarray(self._P_diag * z)
        return np.asarray(self.P @ z)

    def _working_set(self, key: bytes, active: NDArray[np.bool_]) -> _WorkingSet | None:
        if key in self._sets:
            self._sets.move_to_end(key)
            return self._sets[key]
        self.n_factorizations += 1
        try:
            ws: _WorkingSet | None = _WorkingSet(self, active)
        except _Degenerate:
            ws = None
        if ws is not None and ws.nbytes > self.cache_bytes:
            return ws  # larger than the whole cache: used for this polish only, not kept
        self._sets[key] = ws
        self._bytes += ws.nbytes if ws is not None else 0
        while len(self._sets) > 1 and (
            len(self._sets) > self.cache_size or self._bytes > self.cache_bytes
        ):
            _, old = self._sets.popitem(last=False)
            self._bytes -= old.nbytes if old is not None else 0
        return ws


def _sub(M: Matrix, rows: IntArray, cols: IntArray) -> Matrix:
    """``M[rows][:, cols]`` for a dense array or a CSR matrix."""
    if isinstance(M, np.ndarray):
        return M[np.ix_(rows, cols)]
    return M[rows][:, cols]


def _dense(M: Matrix) -> FloatArray:
    return M if isinstance(M, np.ndarray) else M.toarray()
