"""A hot-started dual active-set solve of a player's QP (DAQP), certified exactly.

The player's states are fixed by its initial state and its flows (``x(0) = x0``
and the integrator chain are the equality rows of :class:`~coal.qp.QPData`),
so the QP condenses to one in the flows alone, with box bounds::

    min 1/2 u'H u + f(b)'u   s.t.   lo <= u <= hi,

``x = g(b) - S u``. DAQP (Arnstrom, Bemporad & Axehill, IEEE TAC 2022) solves it
by dual active-set iterations on a Cholesky factor of ``H`` computed once, and can
start from any working set. Each player owns a DAQP workspace
(:meth:`ActiveSetSolver.new_model`), so its next solve starts from the working set
of its own previous one - the last step's, or its last solve in the same
bargaining round - which in closed loop is usually already optimal (one iteration,
a few microseconds). Before DAQP, a solve tries the working set of the player's
last certified solve (:class:`Workspace`): its exact point at the new ``x0`` is
one cached affine map, and if it is consistent and certified it is the optimum
(the QP is strictly convex), with no DAQP call at all. DAQP returns an exact
vertex of its working set: flows on an active bound are set exactly to the bound
(no interior-point leak, so no polish is needed), the states follow from the
integrator chain, and the point with its multipliers is accepted only if it
satisfies the KKT conditions of the full QP to :data:`~coal.polish.POLISH_TOL`
(those of the polish's certificate, :func:`~coal.polish.kkt_violation`). On a
working set the point, its multipliers, the slacks and the stationarity residual
are all affine in ``x0``. The flows' map is built once per working set and cached;
the first solve on a set checks the KKT conditions at its point directly, and from
the second on a solve checks the signs of slacks and multipliers and bounds the
residuals that vanish identically on the set, from maps built then
(:meth:`ActiveSetSolver._certify`): most working sets of a closed loop are met once.
A start from a wrong working set costs iterations, never exactness.

Only QPs whose inequality rows are bounds on single flows condense this way
(:func:`condensable`); others keep the interior-point path.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from coal.polish import EXACT_TOL, POLISH_TOL, kkt_violation
from coal.qp import QPData

__all__ = [
    "DAQP_SETTINGS",
    "ActiveSetSolver",
    "WorkingSet",
    "Workspace",
    "blocked_matmul",
    "condensable",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
#: DAQP's working-set flags, one per bound (0: inactive; 1: upper active; 3: lower active).
WorkingSet = NDArray[np.int32]

#: DAQP settings. At the default primal_tol 1e-6 DAQP violates bounds by up to 7e-7.
DAQP_SETTINGS: dict[str, float] = {"primal_tol": 1e-9}

#: QPs with at most this many variables keep dense maps for the certificate, as the
#: polish does (numpy products beat scipy.sparse ones there; beyond, the dense ``A`` and
#: ``A'`` alone would cost a few hundred KB per compiled player).
DENSE_VARIABLES = 64

#: Active-set passes of the exact finish (:meth:`ActiveSetSolver._exact`) before giving up.
_MAX_EXACT_PASSES = 8

#: DAQP's infinity: bounds at or beyond it are absent.
_DAQP_INF = 1e30

# Reductions as ufuncs: the ndarray methods add a Python-level call (~0.5 us) per use,
# about a fifth of a small player's hot-started solve.
_max, _min, _any = np.maximum.reduce, np.minimum.reduce, np.logical_or.reduce
_nonzero = np.count_nonzero  # about half a reduction's cost on a small mask (measured)


def _finite(bound: float) -> float:
    """``bound``, or ``inf`` if it is not finite (NaN included)."""
    return bound if np.isfinite(bound) else np.inf


def condensable(qp: QPData, u_col: int | None) -> bool:
    """Whether the QP condenses to a box-constrained QP in the flows.

    The states ``z[:u_col]`` must be determined by the equality rows alone, the
    Hessian must be diagonal (the stage cost of eq. (2)), and every inequality row
    must bound a single flow, at most one row per flow and side.
    """
    if u_col is None or qp.n_nonneg == 0 or u_col != qp.n_zero:
        return False
    P = sp.coo_matrix(qp.P)
    if np.any(P.row != P.col):
        return False
    A_in = sp.csr_matrix(qp.A[qp.n_zero :])
    A_in.eliminate_zeros()
    if np.any(np.diff(A_in.indptr) != 1) or np.any(A_in.indices < u_col):
        return False
    if np.any(qp.Bx[qp.n_zero :]):  # bounds that move with x0: not modelled here
        return False
    side = A_in.data > 0  # the row bounds its flow from above
    key = (A_in.indices - u_col) * 2 + side
    return bool(np.unique(key).size == key.size)


def blocked_matmul(L: FloatArray, R: FloatArray, block: int = 64) -> FloatArray:
    """``L @ R`` in blocks of at most ``block`` in every dimension.

    OpenBLAS runs larger products multi-threaded, measured 20x slower on a
    loaded 2-core machine (``coal.polish`` keeps its dense work below 64 for the
    same reason); blocks of 64 stay single-threaded.
    """
    m, k = L.shape
    n = R.shape[1]
    out = np.zeros((m, n))
    for i in range(0, m, block):
        for j in range(0, n, block):
            acc = out[i : i + block, j : j + block]
            for p in range(0, k, block):
                acc += L[i : i + block, p : p + block] @ R[p : p + block, j : j + block]
    return out


#: Eliminations of the states (:func:`_eliminate`) kept per process, least recently used
#: dropped first: players rebuilt for another weight or pump bound reuse theirs.
ELIMINATIONS = 64
_ELIMINATIONS: OrderedDict[bytes, tuple[Any, ...]] = OrderedDict()


def _eliminate(
    A: sp.csc_matrix, qp: QPData, n_eq: int, nx: int
) -> tuple[_UnitTriangular, FloatArray, FloatArray, FloatArray]:
    """Return the states as an affine function of ``x0`` and the flows (``g0, Gx, Su``).

    ``x = g0 + Gx x0 - Su u``: the equality rows ``A_x x + A_u u = b0 + Bx x0`` solved
    for the states (``A_x`` is the integrator chain, unit lower triangular). They do not
    depend on the weights or the flows' bounds, so they are kept by a digest of the rows
    (:data:`ELIMINATIONS`): the identification's anchors rebuild every player for each
    weight they try, and the elimination was most of a small player's build (1.6 of 2.6
    ms). The arrays are read-only, and a kept one is the same computation's result, so
    no bit depends on the cache.
    """
    b_eq, B_eq = qp.b0[:n_eq], np.ascontiguousarray(qp.Bx[:n_eq])
    h = hashlib.blake2b(digest_size=20)
    for a in (A.indptr, A.indices, A.data, np.array([n_eq, nx, *A.shape]), b_eq, B_eq):
        h.update(np.ascontiguousarray(a).tobytes())
    key = h.digest()
    hit = _ELIMINATIONS.get(key)
    if hit is not None:
        _ELIMINATIONS.move_to_end(key)
        return hit
    A_x, A_u = A[:n_eq, :nx].tocsc(), A[:n_eq, nx:].tocsc()
    chain = _UnitTriangular(A_x)
    Su = chain.solve(A_u.toarray())
    g0 = chain.solve(b_eq)
    Gx = chain.solve(B_eq)
    for a in (Su, g0, Gx):
        a.flags.writeable = False
    out = (chain, Su, g0, Gx)
    _ELIMINATIONS[key] = out
    if len(_ELIMINATIONS) > ELIMINATIONS:
        _ELIMINATIONS.popitem(last=False)
    return out


class _UnitTriangular:
    """Solves with the states' equality block ``A_x``.

    By forward substitution if it is unit lower triangular (the integrator chain in
    cvxpy's column order), else by a sparse LU.

    ``A_x = I - N`` with ``N`` strictly lower triangular, hence nilpotent
    (``N^d = 0`` for the chain's depth ``d``):
    ``A_x^-1 = I + N + ... + N^(d-1) = (I + N)(I + N^2)(I + N^4)...``, so ``log2(d)``
    sparse products with the precomputed nonzero powers ``N^(2^k)`` give the exact
    solution (single-threaded; SuperLU's many-right-hand-side solve is far slower, and
    ``d`` sweeps ``X = R + N X`` cost a sparse product's overhead each).
    """

    def __init__(self, A_x: sp.csc_matrix) -> None:
        A = sp.csr_matrix(A_x)
        A.sum_duplicates()
        self.lu: Any = None
        lower = sp.tril(A, k=-1).tocsr()
        if np.all(A.diagonal() == 1.0) and sp.triu(A, k=1).nnz == 0:
            self.N = (-lower).tocsr()
            # N^(2^k) until a power vanishes: N^(2^m) = 0 means depth <= 2^m.
            self.powers: list[sp.csr_matrix] = []
            Nk = self.N
            Nk.eliminate_zeros()
            while Nk.nnz:
                self.powers.append(Nk)
                Nk = (Nk @ Nk).tocsr()
                Nk.eliminate_zeros()
            self.powers_T = [P.T.tocsr() for P in self.powers]
        else:
            self.lu = sp.linalg.splu(sp.csc_matrix(A_x))

    def solve(self, R: FloatArray, trans: bool = False) -> FloatArray:
        """``A_x^-1 R`` (``A_x'^-1 R`` with ``trans``)."""
        if self.lu is not None:
            return np.asarray(self.lu.solve(R, trans="T" if trans else "N"))
        X = np.array(R, dtype=float)
        for Nk in self.powers_T if trans else self.powers:
            X = X + Nk @ X
        return np.asarray(X)


@dataclass
class _Bounds:
    """Which conic row bounds which flow, and from which side."""

    var: IntArray  # flow index (in u) of each inequality row
    upper: NDArray[np.bool_]  # whether the row is an upper bound
    coef: FloatArray  # its coefficient


def _bound(R: FloatArray) -> tuple[float, float]:
    """``(rho, r)`` with ``max_i |(R[:, :-1] x0 + R[:, -1])_i| <= rho * max|x0| + r``."""
    return (
        float(np.abs(R[:, :-1]).sum(axis=1).max(initial=0.0)),
        float(np.abs(R[:, -1]).max(initial=0.0)),
    )


@dataclass
class _SetMap:
    """The exact optimum on one working set, affine in ``x0``.

    The flows and the bound multipliers, stacked: ``[u; lam] = UL x0 + ul0``; on
    the second certified use also (:meth:`ActiveSetSolver._full_map`) the bound
    rows' coefficients where active (``y_in = lam[var] / coef_on``, ``inf``
    elsewhere so ``y_in = 0`` there), and bounds of the residuals that vanish
    identically on the set - stationarity ``P z + c + A'y`` and the equality rows
    ``b - A z`` - as ``rho * max|x0| + r``.
    """

    UL: FloatArray
    ul0: FloatArray
    at_lo: NDArray[np.bool_]
    at_hi: NDArray[np.bool_]
    sign: FloatArray  # +1 on a lower bound, -1 on an upper one, 0 on a free flow
    lo_free: FloatArray  # the free flows' lower limits (bound - tolerance), -inf elsewhere
    hi_free: FloatArray
    uses: int = 0  # certificates of points on this set so far (passed or not)
    coef_on: FloatArray | None = None
    stat: tuple[float, float] = (np.inf, np.inf)  # (rho, r) of stationarity
    eq: tuple[float, float] = (np.inf, np.inf)  # (rho, r) of the equality rows
    # Where [u; lam] is consistent with the set to EXACT_TOL: low <= ul <= high
    # (:meth:`ActiveSetSolver._violations` at that tolerance, one comparison a side).
    low: FloatArray | None = None
    high: FloatArray | None = None
    # The bound rows' KKT terms wherever ul is consistent: primal and dual feasibility
    # at most `primal` and `dual`, complementarity at most comp[0] * max|x0| + comp[1].
    primal: float = np.inf
    dual: float = np.inf
    comp: tuple[float, float] = (np.inf, np.inf)

    def consistent(self, ul: FloatArray) -> bool:
        """Whether ``ul`` passes :meth:`ActiveSetSolver._violations` at EXACT_TOL.

        The same test, in two comparisons (the limits are built with the full map).
        """
        assert self.low is not None and self.high is not None
        return not (_nonzero(ul < self.low) or _nonzero(ul > self.high))

    @property
    def Ux(self) -> FloatArray:
        """``u = Ux x0 + u0``."""
        return self.UL[: self.sign.size]

    @property
    def u0(self) -> FloatArray:
        return self.ul0[: self.sign.size]

    @property
    def Lx(self) -> FloatArray:
        """``lam = Lx x0 + l0``."""
        return self.UL[self.sign.size :]

    @property
    def l0(self) -> FloatArray:
        return self.ul0[self.sign.size :]


class Workspace:
    """One player's state between solves: its DAQP model and its last certified working set.

    Attributes
    ----------
    model
        The DAQP workspace; it keeps the working set of its last solve.
    last
        The map of the working set of the player's last certified solve, or ``None``.

    """

    __slots__ = ("last", "model")

    def __init__(self, model: Any) -> None:
        self.model = model
        self.last: _SetMap | None = None


class ActiveSetSolver:
    """The condensed QP of one compiled player, and DAQP workspaces to solve it.

    Parameters
    ----------
    qp
        The player's QP data; must be :func:`condensable`.
    u_col
        First column of the flows in ``z`` (the states are ``z[:u_col]``).
    cache_bytes
        Memory bound of the cache of working sets' exact maps (at least 2 are kept).
    max_bytes
        Memory bound of the whole solver: its arrays, DAQP's workspace (a copy of the
        Hessian and its inverse Cholesky factor) and the cache, which gets what the
        arrays leave (still at least 2 maps). ``None``: no bound beyond ``cache_bytes``.

    """

    def __init__(
        self, qp: QPData, u_col: int, cache_bytes: int = 128 * 1024, max_bytes: int | None = None
    ) -> None:
        if not condensable(qp, u_col):
            raise ValueError("QP is not condensable: see coal.activeset.condensable")
        self.qp = qp
        n_eq, nx = qp.n_zero, u_col
        self.n_eq, self.nx, self.nu = n_eq, nx, qp.c.size - nx
        A = sp.csc_matrix(qp.A)
        chain, Su, g0, Gx = _eliminate(A, qp, n_eq, nx)
        self.p_diag = sp.csr_matrix(qp.P).diagonal()
        d_x, d_u = self.p_diag[:nx], self.p_diag[nx:]
        c_x, c_u = qp.c[:nx], qp.c[nx:]
        # 1/2 z'Pz + c'z in u alone: H = Puu + Su' Pxx Su, f = c_u - Su'(Pxx g + c_x).
        DSu = d_x[:, None] * Su
        SuT = np.ascontiguousarray(Su.T)
        H = blocked_matmul(SuT, DSu)
        H[np.diag_indices(self.nu)] += d_u
        self._H = np.ascontiguousarray(0.5 * (H + H.T))
        self.F = -blocked_matmul(SuT, d_x[:, None] * Gx)
        self.f0 = c_u - SuT @ (d_x * g0 + c_x)
        A_in = sp.csr_matrix(A[n_eq:])
        A_in.eliminate_zeros()
        self.bounds = _Bounds(
            var=A_in.indices - nx, upper=A_in.data > 0, coef=np.asarray(A_in.data, dtype=float)
        )
        self.lo, self.hi = self._box(qp.b0)
        # The bound rows' right-hand side does not move with x0 (condensable).
        self._b_in = np.ascontiguousarray(qp.b0[n_eq:])
        # The exact finish's thresholds (:meth:`_exact`), fixed by the bounds.
        tol = DAQP_SETTINGS["primal_tol"]
        self._near_lo = tol * (1.0 + np.abs(self.lo))
        self._near_hi = tol * (1.0 + np.abs(self.hi))
        eps_p = EXACT_TOL * (1.0 + np.minimum(np.abs(self.lo), np.abs(self.hi)))
        self._lo_p, self._hi_p = self.lo - eps_p, self.hi + eps_p
        self._c_max = float(np.abs(qp.c).max(initial=0.0))  # the certificate's scale
        # The exact maps of recently met working sets (a player in closed loop meets
        # the same ones again): key -> _SetMap, or None if singular.
        self._sets: OrderedDict[bytes, _SetMap | None] = OrderedDict()
        # What a working set's full map needs (:meth:`_full_map`, once per set): dense
        # when small (numpy products beat scipy.sparse ones).
        self.dense = qp.c.size <= DENSE_VARIABLES
        self._chain = chain
        self._A: Any = A.toarray() if self.dense else A.tocsr()
        self._AT: Any = A.T.toarray() if self.dense else A.T.tocsr()
        # The states of a point, x = g0 + Gx x0 - Su u: a function of x0 and u alone.
        self._g0, self._Gx, self._Su = g0, Gx, np.ascontiguousarray(Su)
        if max_bytes is not None:
            cache_bytes = min(cache_bytes, max_bytes - self.array_bytes())
        entry_bytes = 2 * self.F.nbytes + 5 * self.f0.nbytes + 8 * (qp.b0.size - n_eq)
        self.cache_size = max(2, cache_bytes // entry_bytes)

    def array_bytes(self) -> int:
        """Bytes of the solver's arrays and of DAQP's workspace, the map cache aside.

        The QP data are the compiled player's, counted apart; the sparse maps of the
        certificate (the chain's powers, ``A``) are a few kilobytes.
        """
        dense = [self._H, self.F, self.f0, self._Su, self._Gx, self._g0, self.p_diag]
        if self.dense:
            dense += [self._A, self._AT]
        # DAQP keeps a copy of H and the inverse of its Cholesky factor (n x n each).
        return int(sum(a.nbytes for a in dense)) + 2 * self._H.nbytes

    def _box(self, b: FloatArray) -> tuple[FloatArray, FloatArray]:
        bd = self.bounds
        value = b[self.n_eq :] / bd.coef
        lo = np.full(self.nu, -_DAQP_INF)
        hi = np.full(self.nu, _DAQP_INF)
        lo[bd.var[~bd.upper]] = value[~bd.upper]
        hi[bd.var[bd.upper]] = value[bd.upper]
        return np.maximum(lo, -_DAQP_INF), np.minimum(hi, _DAQP_INF)

    def _exact(
        self, u: FloatArray, lam: FloatArray, eps_d: float, x0: FloatArray
    ) -> tuple[FloatArray, _SetMap] | None:
        """Return the exact optimum on DAQP's working set, as a function of ``x0``.

        The working set is DAQP's (signed multipliers) plus the bounds a flow sits on
        within the primal tolerance (a node at its set-point: the flow is then exactly
        zero, no leak). On it the flows solve ``H_FF u_F = -(f_F + H_FW u_W)``, affine
        in ``x0`` (:meth:`_on_set`): a function of the working set and ``x0`` only, so
        the plan does not depend on the hot start's history (DAQP's own iterate
        carries the rounding of its path).

        Returns
        -------
        tuple or None
            ``[u; lam]`` (the flows and the bound multipliers, ``H u + f + lam = 0``)
            and the map of the working set (which flows sit on their lower and upper
            bound); ``None`` if the reduced Hessian is singular.

        """
        at_lo = (lam < 0) | (u - self.lo <= self._near_lo)
        at_hi = ~at_lo & ((lam > 0) | (self.hi - u <= self._near_hi))
        # Rounding-level signs: a bound taken within the primal tolerance whose flow is
        # really (barely) positive shows a wrong-signed multiplier; release it, and add
        # any bound the exact point crosses, until the set is consistent to rounding
        # (primal-dual active-set steps, as the polish does; one pass in the loop).
        for _ in range(_MAX_EXACT_PASSES):
            on_set = self._on_set(at_lo, at_hi)
            if on_set is None:
                return None
            maps = on_set
            ul = maps.UL @ x0 + maps.ul0
            wrong, below, above = self._violations(maps, ul, eps_d)
            if not (wrong.any() or below.any() or above.any()):
                break
            at_lo = (at_lo & ~wrong) | below
            at_hi = (at_hi & ~wrong) | above
        return ul, maps

    def _violations(
        self, maps: _SetMap, ul: FloatArray, eps_d: float
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
        """Where ``[u; lam]`` is inconsistent with its working set, to rounding.

        A multiplier of the wrong sign beyond ``eps_d`` (``sign * lam > eps_d``: on a
        lower bound ``lam > eps_d``, on an upper one ``lam < -eps_d``, never on a free
        flow), and a free flow below or above its bound by more than the exact
        tolerance (the free flows' limits are -+inf elsewhere).
        """
        nu = self.nu
        u, lam = ul[:nu], ul[nu:]
        return maps.sign * lam > eps_d, u < maps.lo_free, u > maps.hi_free

    def _on_set(self, at_lo: NDArray[np.bool_], at_hi: NDArray[np.bool_]) -> _SetMap | None:
        """``[u; lam] = UL x0 + ul0`` on a working set (cached, LRU).

        Flows on a bound take it exactly (``Ux = 0`` there); the free ones solve
        ``H_FF u_F = -(F_F x0 + f0_F + H_FW u_W)``; ``lam = -(H u + f)`` on the bounds
        and 0 elsewhere. ``None`` if ``H_FF`` is singular.
        """
        key = at_lo.tobytes() + at_hi.tobytes()
        hit = self._sets.get(key)
        if hit is not None or key in self._sets:
            self._sets.move_to_end(key)
            return hit
        H, F, f0 = self._H, self.F, self.f0
        fixed = at_lo | at_hi
        free, on = np.flatnonzero(~fixed), np.flatnonzero(fixed)
        u0 = np.where(at_lo, self.lo, np.where(at_hi, self.hi, 0.0))
        Ux, Lx, l0 = np.zeros_like(F), np.zeros_like(F), np.zeros_like(f0)
        entry: _SetMap | None
        try:
            # Only the bound flows' columns of H meet u0; H is symmetric, so its free
            # columns give both H_FF and H_WF.
            Hu0 = H @ u0
            if free.size:
                H_F = H[:, free]
                rhs = np.column_stack([F[free], f0[free] + Hu0[free]])
                sol = -np.linalg.solve(H_F[free], rhs)
                Ux[free], u0[free] = sol[:, :-1], sol[:, -1]
                H_WF = H_F[on]
                Lx[on] = -(H_WF @ sol[:, :-1] + F[on])
                l0[on] = -(H_WF @ sol[:, -1] + Hu0[on] + f0[on])
            else:
                Lx[on], l0[on] = -F[on], -(Hu0[on] + f0[on])
            entry = _SetMap(
                np.vstack([Ux, Lx]), np.concatenate([u0, l0]), at_lo.copy(), at_hi.copy(),
                sign=at_lo.astype(float) - at_hi.astype(float),
                lo_free=np.where(fixed, -np.inf, self._lo_p),
                hi_free=np.where(fixed, np.inf, self._hi_p),
            )  # fmt: skip
        except np.linalg.LinAlgError:
            entry = None
        self._sets[key] = entry
        if len(self._sets) > self.cache_size:
            self._sets.popitem(last=False)
        return entry

    def new_model(self) -> Workspace:
        """Return a workspace for one player: it keeps its working set between solves."""
        import daqp  # ~10 ms once; only players on this path pay it

        model = daqp.Model()
        settings = dict(model.settings)
        settings.update(DAQP_SETTINGS)
        model.settings = settings
        exitflag = model.setup(
            self._H, self.f0.copy(), np.zeros((0, self.nu)), self.hi.copy(), self.lo.copy(),
            np.zeros(self.nu, dtype=np.int32),
        )  # fmt: skip
        if isinstance(exitflag, tuple):
            exitflag = exitflag[0]
        if exitflag < 0:
            raise RuntimeError(f"DAQP setup failed with exit flag {exitflag}")
        return Workspace(model)

    def solve(
        self,
        ws: Workspace,
        x0: FloatArray,
        b: FloatArray | None = None,
        start: WorkingSet | None = None,
    ) -> tuple[FloatArray, int] | None:
        """Solve from initial state ``x0`` (right-hand side ``b = b(x0)``) with ``ws``.

        The player's last certified working set is tried first: if the exact point on
        it at ``x0`` is consistent (:meth:`_violations`) and certified, it is the
        optimum (the QP is strictly convex) and DAQP is not called (0 iterations).
        Otherwise DAQP starts from its own last working set (passing it the certified
        set instead was measured slower: DAQP then refactorises the set from scratch).

        Parameters
        ----------
        ws
            The player's workspace (:meth:`new_model`).
        x0, b
            The player's initial state and the QP's right-hand side for it (``None``:
            computed if the certificate needs it; it usually does not).
        start
            A working set to start DAQP from instead (DAQP flags: 0 inactive, 1 upper
            bound active, 3 lower bound active).

        Returns
        -------
        tuple or None
            The certified point ``z`` and DAQP's iterations; ``None`` if DAQP fails
            or the point misses the KKT certificate (the caller then takes the
            interior-point path).

        """
        last = ws.last
        if start is None and last is not None:
            ul = last.UL @ x0 + last.ul0
            # EXACT_TOL <= eps_d below: consistent to it, the set is consistent to eps_d
            # too, and the linear term f is needed only if DAQP runs.
            if last.low is not None:
                consistent = last.consistent(ul)
            else:
                wrong, below, above = self._violations(last, ul, EXACT_TOL)
                consistent = not (_any(wrong) or _any(below) or _any(above))
            if consistent:
                z, margin = self._certify(last, x0, b, ul, consistent=True)
                if margin <= POLISH_TOL:
                    return z, 0
        f = self.F @ x0 + self.f0
        eps_d = EXACT_TOL * (1.0 + float(_max(np.abs(f), initial=0.0)))
        model = ws.model
        if start is None:
            model.update(f=f)
        else:
            model.update(f=f, sense=np.array(start, dtype=np.int32))
        u, _, exitflag, info = model.solve()
        if exitflag != 1:
            return None
        iters = int(info["iterations"])
        lam = np.asarray(info["lam"], dtype=float)
        exact = self._exact(np.asarray(u, dtype=float), lam, eps_d, x0)
        if exact is None:
            return None
        ul, maps = exact
        z, margin = self._certify(maps, x0, b, ul)
        if margin > POLISH_TOL:
            return None
        ws.last = maps
        return z, iters

    def _full_map(self, maps: _SetMap) -> None:
        """Fill in the residual bounds of a working set (on its second certified use).

        The states follow from the integrator chain (``x = g0 + Gx x0 - Su u``), the
        bound rows' multipliers from ``lam``, the equality rows' from the states'
        stationarity; the slacks and the stationarity residual are the same affine
        compositions, zero up to rounding for every ``x0``: their maps ``R x0 + r``
        are bounded once by ``max_i sum_j |R_ij| * max|x0| + max|r|``. They bound the
        certificate only: a point's bits never depend on whether they were built.
        """
        qp, n_eq, nx = self.qp, self.n_eq, self.nx
        U = np.column_stack([maps.Ux, maps.u0])  # [Ux, u0]: x0 -> u, affine (last column)
        Lam = np.column_stack([maps.Lx, maps.l0])
        one = np.zeros(U.shape[1])
        one[-1] = 1.0
        G = np.column_stack([self._Gx, self._g0])
        X = G - self._Su @ U  # the states as the returned point computes them
        Z = np.vstack([X, U])
        # The conic multipliers: y_i >= 0 of row i (coef u_j + s_i = b_i), from lam_j.
        bd = self.bounds
        on = np.where(bd.upper, maps.at_hi[bd.var], maps.at_lo[bd.var])
        Y = np.zeros((qp.b0.size, U.shape[1]))
        Y[n_eq:][on] = Lam[bd.var[on]] / bd.coef[on, None]
        grad_x = self.p_diag[:nx, None] * X + np.outer(qp.c[:nx], one)
        Y[:n_eq] = -self._chain.solve(grad_x, trans=True)
        Bb = np.column_stack([qp.Bx, qp.b0])
        S = Bb - np.asarray(self._A @ Z)
        R = self.p_diag[:, None] * Z + np.outer(qp.c, one) + np.asarray(self._AT @ Y)
        maps.coef_on = np.where(on, bd.coef, np.inf)
        maps.stat, maps.eq = _bound(R), _bound(S[:n_eq])
        self._sign_bounds(maps, on, Lam)

    def _sign_bounds(self, maps: _SetMap, on: NDArray[np.bool_], Lam: FloatArray) -> None:
        """Bound the bound rows' KKT terms wherever ``[u; lam]`` is consistent with the set.

        Consistent to :data:`~coal.polish.EXACT_TOL` means ``low <= [u; lam] <= high``
        (the limits are stored here). A flow on a bound is exactly at it, so its rows'
        slacks are constants, computed here as the certificate computes them; a free
        flow is within its limits, so a slack is at least ``-|coef| (bound - limit)``
        less rounding; an active row's multiplier ``lam / coef`` is at least
        ``-EXACT_TOL / |coef|``; complementarity is zero off the active rows and, on
        them, the constant slack times ``|lam| / |coef|``, with ``|lam|`` bounded by its
        map. The rounding terms are counted twice over, and all of it is at most
        about ``1e-11``, far below :data:`~coal.polish.POLISH_TOL`.
        """
        bd, eps = self.bounds, np.finfo(float).eps
        fixed = maps.at_lo | maps.at_hi
        maps.low = np.concatenate([maps.lo_free, np.where(maps.at_hi, -EXACT_TOL, -np.inf)])
        maps.high = np.concatenate([maps.hi_free, np.where(maps.at_lo, EXACT_TOL, np.inf)])
        u_fixed = np.where(maps.at_lo, self.lo, self.hi)
        s_fixed = self._b_in - bd.coef * u_fixed[bd.var]  # the certificate's own arithmetic
        row_fixed = fixed[bd.var]
        limit = np.where(bd.upper, self._hi_p[bd.var], self._lo_p[bd.var])
        bound = np.where(bd.upper, self.hi[bd.var], self.lo[bd.var])
        a = np.abs(bd.coef)
        s_free = a * (np.abs(bound - limit) + 2 * eps * np.abs(bound)) + 8 * eps * np.abs(
            self._b_in
        )
        primal = np.where(row_fixed, -np.minimum(s_fixed, 0.0), 2 * s_free)
        dual = np.where(on, 2 * EXACT_TOL / a, 0.0)
        # A bound that is not finite (an infinite right-hand side: inf * 0) is no bound:
        # inf, so the terms are computed (Python's max would drop a NaN argument).
        maps.primal = _finite(float(_max(primal, initial=0.0)))
        maps.dual = _finite(float(_max(dual, initial=0.0)))
        # |lam_j| <= sum_k |Lam_jk| |x0_k| + |lam0_j|, up to the map's rounding (the factor).
        rho_lam = np.abs(Lam[:, :-1]).sum(axis=1)[bd.var]
        r_lam = np.abs(Lam[:, -1])[bd.var]
        weight = np.where(on, np.abs(s_fixed) / a, 0.0) * (1.0 + 1e-10)
        maps.comp = (
            _finite(float(_max(weight * rho_lam, initial=0.0))),
            _finite(float(_max(weight * r_lam, initial=0.0))),
        )

    def _certify(
        self,
        maps: _SetMap,
        x0: FloatArray,
        b: FloatArray | None,
        ul: FloatArray,
        consistent: bool = False,
    ) -> tuple[FloatArray, float]:
        """Return the point ``z`` on a working set at ``x0`` and its KKT violation.

        ``ul`` is ``[u; lam]`` on the set at ``x0``; the states follow from the chain,
        so ``z`` is a function of ``x0`` and ``u`` alone. The first use of a set
        evaluates :func:`~coal.polish.kkt_violation` at the point (:meth:`_kkt_at`);
        from the second on, its conditions and scales are checked from the set's
        maps: primal and dual feasibility and complementarity of the bound rows from
        ``u`` and ``lam`` (cheap sign checks), stationarity and the equality rows from
        the residual bounds of the set (:meth:`_full_map`), which hold for every
        ``x0``. The scales are at least 1, so the unscaled violations bound the scaled
        ones: where that bound is within :data:`~coal.polish.POLISH_TOL` (it usually
        is) it is returned as the margin, and the scales are computed only otherwise;
        where the scaled bound fails too, the direct check decides. A point is thus
        accepted exactly when the direct check passes, on any use of its set.

        ``consistent``: the caller found ``ul`` consistent with the set to
        :data:`~coal.polish.EXACT_TOL`; then the sign conditions are bounded by
        constants of the set (:meth:`_sign_bounds`) before they are computed. ``b``
        (``None``: computed here when needed) enters only the direct check and the
        scales.
        """
        nu, bd = self.nu, self.bounds
        u = ul[:nu]
        z = np.concatenate([self._g0 + self._Gx @ x0 - self._Su @ u, u])
        maps.uses += 1
        if maps.coef_on is None:
            if maps.uses == 1:
                return z, self._kkt_at(maps, z, ul, self.qp.b(x0) if b is None else b)
            self._full_map(maps)
        assert maps.coef_on is not None
        x_max = float(_max(np.abs(x0), initial=0.0))
        stat = maps.stat[0] * x_max + maps.stat[1]
        eq = maps.eq[0] * x_max + maps.eq[1]
        if consistent:
            comp = maps.comp[0] * x_max + maps.comp[1]
            bound = max(stat, eq, maps.primal, maps.dual, comp)
            if bound <= POLISH_TOL:  # False for a NaN state: the checks below run
                return z, bound
        s_in = self._b_in - bd.coef * u[bd.var]
        y_in = ul[nu:][bd.var] / maps.coef_on
        primal = -float(_min(s_in, initial=0.0))
        dual = -float(_min(y_in, initial=0.0))
        comp = float(_max(np.abs(s_in * y_in), initial=0.0))
        bound = max(stat, eq, primal, dual, comp)
        if bound <= POLISH_TOL:
            return z, bound
        scale_c = 1.0 + max(float(_max(np.abs(self.p_diag * z))), self._c_max)
        if b is None:
            b = self.qp.b(x0)
        scale_b = 1.0 + float(_max(np.abs(b), initial=0.0))
        scaled = max(
            stat / scale_c, eq / scale_b, primal / scale_b, dual / scale_c,
            comp / (scale_b * scale_c),
        )  # fmt: skip
        if scaled <= POLISH_TOL:
            return z, scaled
        # The bounds hold for every x0 and may be loose at this one: the verdict is the
        # direct check's, as on a set's first use, so it never depends on the set's history.
        return z, self._kkt_at(maps, z, ul, b)

    def _kkt_at(self, maps: _SetMap, z: FloatArray, ul: FloatArray, b: FloatArray) -> float:
        """:func:`~coal.polish.kkt_violation` at the point ``z`` of a working set.

        The bound rows' multipliers come from ``lam`` where the set holds them, the
        equality rows' from the states' stationarity (as in :meth:`_full_map`).
        """
        qp, n_eq, nx, bd = self.qp, self.n_eq, self.nx, self.bounds
        on = np.where(bd.upper, maps.at_hi[bd.var], maps.at_lo[bd.var])
        y = np.zeros(qp.b0.size)
        y[n_eq:][on] = ul[self.nu :][bd.var[on]] / bd.coef[on]
        grad_x = self.p_diag[:nx] * z[:nx] + qp.c[:nx]
        y[:n_eq] = -self._chain.solve(grad_x, trans=True)
        return kkt_violation(qp, z, y, b, Pz=self.p_diag * z, A=self._A, AT=self._AT)
