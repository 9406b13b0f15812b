"""One player's model predictive controller, eq. (3)-(4) and (8)-(11).

A *player* is any set ``P`` of nodes: a single agent or a coalition. Its MPC
predicts only its own states ``x_p`` and chooses only the flows it owns
``u_p``; inflows from outside ``P`` are an unmodelled disturbance (Sec. V).
For a merger ``P1 u P2`` the same construction gives the block matrices
``Xi`` and ``Upsilon`` of eq. (11): restricting the network's ``A`` and ``B``
to the rows of ``P`` and the columns of the flows owned by ``P`` is exactly
``diag(A_p1, A_p2)`` and ``[[B_p1, Y12], [Y21, B_p2]]``.

Build once, solve many: the cvxpy problem is DPP in the player's initial state
and is compiled once, by a single ``get_problem_data`` call; the affine map
``x0 -> b`` is read off cvxpy's parameter tensor. The compiled conic data feed
a persistent Clarabel solver whose right-hand side ``b`` is updated in place
for each new state, so a solve costs what Clarabel costs. Players whose QPs
are identical (same ``A_p``, ``B_p``, bounds and weights, e.g. two interior
nodes of the grid) may share one compiled QP through a ``shared`` cache: the
second one then never compiles.

Interior-point leaks: an interior-point solution leaves flows of order
``sqrt(tol)`` where the exact optimum is 0 (a node at its set-point keeps its
outflows slightly open). In closed loop that water leaks into the neighbours.
Every solution is therefore *polished* on its active set: the constraints
that Clarabel's primal-dual pair identifies as active are imposed as
equalities and the KKT system of the resulting equality-constrained QP is
solved exactly by an LU factorisation; active-set iterations then correct the
guess until slacks and multipliers have the right signs to rounding, so the
polished point is the QP's exact optimum, whatever interior point it started
from. It is accepted only if it satisfies the KKT conditions of the QP (primal
and dual feasibility, stationarity) to :data:`POLISH_TOL`; otherwise the
interior-point point is kept and the rejection is counted. This is the
polishing step of OSQP (Stellato et al., 2020, Sec. 4), applied to Clarabel's
output.

cvxpy is imported on first use (it takes seconds), so code that only reads
results never pays for it.
"""

from __future__ import annotations

import warnings
from collections import OrderedDict
from collections.abc import Hashable, Mapping, MutableMapping
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any, TypeAlias

import clarabel
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from coal.network import FlowNetwork

if TYPE_CHECKING:  # cvxpy is imported on first use: it costs seconds, readers of results skip it
    import cvxpy as cp

__all__ = [
    "ActiveSetPolisher",
    "CompiledQP",
    "MPCSolution",
    "PlayerMPC",
    "QPData",
    "SolverError",
    "clarabel_settings",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Matrix: TypeAlias = FloatArray | sp.csr_matrix

#: Settings for every Clarabel solve. Data updates need presolve off; qdldl is
#: pinned because 'auto' picks faer on large grids, measured 5.6x slower there.
DEFAULT_SOLVER_SETTINGS: Mapping[str, Any] = {
    "verbose": False,
    "presolve_enable": False,
    "direct_solve_method": "qdldl",
}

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


class SolverError(RuntimeError):
    """A player's QP was not solved to optimality.

    Attributes
    ----------
    nodes
        The player's nodes.
    status
        Clarabel's status string, e.g. ``'MaxIterations'``.
    step
        Closed-loop step, when known (filled in by the simulation).
    scheme
        Control scheme, when known.

    """

    def __init__(
        self,
        nodes: tuple[int, ...],
        status: str,
        step: int | None = None,
        scheme: str | None = None,
    ) -> None:
        self.nodes, self.status, self.step, self.scheme = nodes, status, step, scheme
        where = "" if step is None else f" at step {step}"
        who = "" if scheme is None else f" (scheme {scheme})"
        super().__init__(
            f"MPC of player {list(nodes)}{where}{who} was not solved to optimality: "
            f"Clarabel status {status!r}"
        )


def clarabel_settings(overrides: Mapping[str, Any] | None = None) -> clarabel.DefaultSettings:
    """Return Clarabel settings: :data:`DEFAULT_SOLVER_SETTINGS` plus ``overrides``."""
    settings = clarabel.DefaultSettings()
    for key, value in {**DEFAULT_SOLVER_SETTINGS, **(overrides or {})}.items():
        if not hasattr(settings, key):
            raise ValueError(f"unknown Clarabel setting {key!r}")
        setattr(settings, key, value)
    return settings


@dataclass(frozen=True)
class QPData:
    """The compiled conic QP ``min 1/2 z'Pz + c'z  s.t.  Az + s = b(x0), s in K``.

    ``b(x0) = b0 + Bx @ x0`` is affine in the player's initial state.
    ``P`` is upper-triangular, as Clarabel expects. ``K`` is ``n_zero``
    equality rows followed by ``n_nonneg`` inequality rows.
    """

    P: sp.csc_matrix
    c: FloatArray
    A: sp.csc_matrix
    b0: FloatArray
    Bx: FloatArray
    cones: list[Any]
    n_zero: int
    n_nonneg: int

    def b(self, x0: FloatArray) -> FloatArray:
        """Right-hand side for initial state ``x0``."""
        return np.asarray(self.b0 + self.Bx @ x0, dtype=float)


@dataclass(frozen=True)
class CompiledQP:
    """What one cvxpy compilation yields, shareable by players with identical QPs.

    Attributes
    ----------
    qp
        The conic data.
    x_col, u_col
        First column of the states and of the flows in the solver's variable
        (``u_col`` is ``None`` for a player that owns no flow).
    solver
        The persistent Clarabel solver; each solve updates its ``b``.
    polisher
        The active-set polisher, or ``None`` without polishing.

    """

    qp: QPData
    x_col: int
    u_col: int | None
    solver: Any
    polisher: ActiveSetPolisher | None


@dataclass(frozen=True)
class MPCSolution:
    """The optimal plan of one player at one instant.

    Attributes
    ----------
    nodes
        The player's nodes ``P``, sorted.
    flows
        Global indices of the flows ``u_p`` the player owns.
    x
        Predicted states, shape ``(|P|, Np + 1)``: ``x(k) ... x(k+Np)``.
    u
        Planned flows, shape ``(len(flows), Np)``: ``u(k) ... u(k+Np-1)``.
    cost
        ``min sum_{t=k}^{k+Np} l_p(t)``, the optimal value of eq. (9) without chi.
    node_cost
        The part of ``cost`` charged to each node (its state and its own flows).
    iterations
        Interior-point iterations.
    polished
        Whether the polished point was accepted.

    """

    nodes: tuple[int, ...]
    flows: IntArray
    x: FloatArray
    u: FloatArray
    cost: float
    node_cost: FloatArray
    iterations: int
    polished: bool

    @property
    def first_move(self) -> FloatArray:
        """``u_p*(0)``, the flows applied at this instant (receding horizon)."""
        return self.u[:, 0]


class PlayerMPC:
    """The MPC of a player ``P``, eq. (3)-(4) for a singleton, eq. (9)-(11) for a coalition.

    Parameters
    ----------
    network
        The plant.
    nodes
        The player's node set ``P``.
    horizon
        Np >= 1.
    state_weight, input_weight
        Scalars ``q`` and ``r``: ``Q_i = q``, ``R_i = r I`` in eq. (2).
    setpoint
        ``x-bar`` of every node; ``u-bar = 0``.
    polish
        Polish every solution on its active set (see module docstring).
    solver_settings
        Overrides of :data:`DEFAULT_SOLVER_SETTINGS`.
    shared
        Cache of compiled QPs keyed by :attr:`structure_key`. A player whose
        QP is already in it reuses that compilation (and its Clarabel solver);
        otherwise it compiles and stores its own. ``None``: always compile.

    Attributes
    ----------
    compiled_here
        Whether constructing this player ran a cvxpy compilation.
    n_solves, n_polish_rejected
        Solves of this player, and of those the ones whose polished point was rejected.

    """

    def __init__(
        self,
        network: FlowNetwork,
        nodes: frozenset[int] | set[int] | tuple[int, ...],
        horizon: int,
        state_weight: float,
        input_weight: float,
        setpoint: float,
        *,
        polish: bool = True,
        solver_settings: Mapping[str, Any] | None = None,
        shared: MutableMapping[Hashable, CompiledQP] | None = None,
    ) -> None:
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        self.nodes: tuple[int, ...] = tuple(sorted(nodes))
        if not self.nodes:
            raise ValueError("a player needs at least one node")
        self.network = network
        self.horizon = horizon
        self.state_weight = float(state_weight)
        self.input_weight = float(input_weight)
        self.setpoint = float(setpoint)
        self.polish = polish
        self.solver_settings = dict(solver_settings or {})
        self.flows: IntArray = network.flows_of(set(self.nodes))
        rows = np.array(self.nodes)
        # eq. (10)/(11): the player's model keeps its own rows and its own flows only.
        self.A_p: FloatArray = network.A[np.ix_(rows, rows)]
        self.B_p: FloatArray = network.B[np.ix_(rows, self.flows)]
        self._upper: FloatArray = network.upper[self.flows]
        # Which of the player's flows belong to which of its nodes (for node_cost).
        self._flow_node = np.searchsorted(rows, network.owner[self.flows])

        key = self.structure_key
        compiled = shared.get(key) if shared is not None else None
        self.compiled_here = compiled is None
        if compiled is None:
            compiled = self._compile()
            if shared is not None:
                shared[key] = compiled
        self._compiled: CompiledQP = compiled
        self.n_solves = 0
        self.n_polish_rejected = 0

    @cached_property
    def structure_key(self) -> Hashable:
        """Everything the compiled QP depends on: equal keys mean identical QPs."""
        return (
            self.A_p.shape,
            self.A_p.tobytes(),
            self.B_p.shape,
            self.B_p.tobytes(),
            self._upper.tobytes(),
            self.horizon,
            self.state_weight,
            self.input_weight,
            self.setpoint,
            self.polish,
            tuple(sorted((k, repr(v)) for k, v in self.solver_settings.items())),
        )

    # -- the cvxpy problem ---------------------------------------------------------------------

    @cached_property
    def _cvx(self) -> tuple[cp.Problem, cp.Parameter, cp.Variable, cp.Variable | None]:
        """The DPP problem, its parameter ``x0`` and its variables ``x``, ``u``."""
        import cvxpy as cp
        from cvxpy.atoms.affine.sum import sum as cp_sum
        from cvxpy.atoms.sum_squares import sum_squares

        n, m, Np = len(self.nodes), len(self.flows), self.horizon
        x0 = cp.Parameter(n, name="x0")
        x = cp.Variable((n, Np + 1), name="x")
        u = cp.Variable((m, Np), name="u") if m else None
        cons: list[cp.Constraint] = [x[:, 0] == x0]
        drift = self.A_p @ x[:, :-1]
        if u is not None:
            cons.append(x[:, 1:] == drift + self.B_p @ u)
            cons.append(u >= 0)
            bounded = np.flatnonzero(np.isfinite(self._upper))
            if bounded.size:
                cons.append(u[bounded, :] <= self._upper[bounded][:, None])
        else:
            cons.append(x[:, 1:] == drift)
        # eq. (2)/(7): stage cost summed over t = k .. k+Np (states) and k .. k+Np-1 (inputs).
        # q |x - x-bar|^2 is written q |x|^2 - 2 q x-bar 1'x (+ a constant that does not move
        # the optimum): cvxpy would otherwise add one auxiliary variable per state. `cost` is
        # always evaluated from the plan, constant included.
        q, r, xbar = self.state_weight, self.input_weight, self.setpoint
        objective = q * sum_squares(x) - 2.0 * q * xbar * cp_sum(x)
        if u is not None:
            objective = objective + r * sum_squares(u)
        return cp.Problem(cp.Minimize(objective), cons), x0, x, u

    @property
    def problem(self) -> cp.Problem:
        """The player's DPP cvxpy problem (parameter :attr:`x0`)."""
        return self._cvx[0]

    @property
    def x0(self) -> cp.Parameter:
        """The problem's parameter: the player's initial state."""
        return self._cvx[1]

    @property
    def qp(self) -> QPData:
        """The compiled conic QP."""
        return self._compiled.qp

    # -- compilation ---------------------------------------------------------------------------

    def _compile(self) -> CompiledQP:
        """Compile the DPP problem once and read off the affine map ``x0 -> b``."""
        import cvxpy as cp
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

        problem, x0, x, u = self._cvx
        n = len(self.nodes)
        x0.value = np.zeros(n)
        data, _, _ = problem.get_problem_data(cp.CLARABEL)
        dims = data["dims"]
        if dims.soc or dims.psd or dims.exp or dims.p3d:
            raise RuntimeError("player MPC compiled to cones other than zero/nonnegative")
        pp = data["param_prob"]
        b0, Bx = _affine_rhs(pp, x0)
        if not np.allclose(b0, np.asarray(data["b"], dtype=float), rtol=0.0, atol=1e-12):
            raise RuntimeError("cvxpy parameter tensor does not reproduce b(0)")
        cols = pp.var_id_to_col
        qp = QPData(
            P=sp.triu(data["P"]).tocsc(),
            c=np.asarray(data["c"], dtype=float),
            A=sp.csc_matrix(data["A"]),
            b0=b0,
            Bx=Bx,
            cones=dims_to_solver_cones(dims),  # type: ignore[no-untyped-call]
            n_zero=int(dims.zero),
            n_nonneg=int(dims.nonneg),
        )
        solver = clarabel.DefaultSolver(
            qp.P, qp.c, qp.A, qp.b0, qp.cones, clarabel_settings(self.solver_settings)
        )
        return CompiledQP(
            qp=qp,
            x_col=int(cols[x.id]),
            u_col=int(cols[u.id]) if u is not None else None,
            solver=solver,
            polisher=ActiveSetPolisher(qp) if self.polish else None,
        )

    # -- solving -------------------------------------------------------------------------------

    def solve(self, x0: FloatArray) -> MPCSolution:
        """Solve the player's MPC from its current state ``x0`` (length ``|P|``).

        Raises
        ------
        SolverError
            If Clarabel does not report ``Solved``.

        """
        compiled = self._compiled
        b = compiled.qp.b(np.asarray(x0, dtype=float))
        compiled.solver.update(b=b)
        sol = compiled.solver.solve()
        self.n_solves += 1
        status = str(sol.status)
        if status != "Solved":
            raise SolverError(self.nodes, status)
        z = np.asarray(sol.x, dtype=float)
        polished = False
        if compiled.polisher is not None:
            zp = compiled.polisher.polish(b, np.asarray(sol.s), np.asarray(sol.z))
            if zp is None:
                self.n_polish_rejected += 1
            else:
                z, polished = zp, True
        return self._unpack(z, int(sol.iterations), polished)

    def solve_cvxpy(self, x0: FloatArray) -> MPCSolution:
        """Solve through ``cvxpy.Problem.solve`` (reference route for tests and benchmarks)."""
        import cvxpy as cp

        problem, x0_par, x, u = self._cvx
        x0_par.value = np.asarray(x0, dtype=float)
        problem.solve(solver=cp.CLARABEL, **DEFAULT_SOLVER_SETTINGS)  # type: ignore[no-untyped-call]
        if problem.status != cp.OPTIMAL:
            raise SolverError(self.nodes, str(problem.status))
        u_val = u.value if u is not None else np.zeros((0, self.horizon))
        return self._record(np.asarray(x.value), np.asarray(u_val), 0, False)

    def _unpack(self, z: FloatArray, iterations: int, polished: bool) -> MPCSolution:
        n, m, Np = len(self.nodes), len(self.flows), self.horizon
        x_col, u_col = self._compiled.x_col, self._compiled.u_col
        x = z[x_col : x_col + n * (Np + 1)].reshape((n, Np + 1), order="F")
        if u_col is None:
            u = np.zeros((0, Np))
        else:
            u = z[u_col : u_col + m * Np].reshape((m, Np), order="F")
        return self._record(x, u, iterations, polished)

    def _record(self, x: FloatArray, u: FloatArray, iterations: int, polished: bool) -> MPCSolution:
        node_cost = self.state_weight * np.sum((x - self.setpoint) ** 2, axis=1)
        if u.size:
            node_cost = node_cost + np.bincount(
                self._flow_node, weights=self.input_weight * np.sum(u**2, axis=1), minlength=len(x)
            )
        return MPCSolution(
            nodes=self.nodes,
            flows=self.flows,
            x=x,
            u=u,
            cost=float(node_cost.sum()),
            node_cost=node_cost,
            iterations=iterations,
            polished=polished,
        )


def _affine_rhs(pp: Any, x0: cp.Parameter) -> tuple[FloatArray, FloatArray]:
    """``b0`` and ``Bx`` with ``b(x0) = b0 + Bx x0``, read from cvxpy's parameter tensor.

    cvxpy stores the problem data as ``values = T @ [theta; 1]`` scattered into a
    CSC matrix ``[A | b]``; the last CSC column is ``b``, so the rows of ``T``
    that land in it are ``[Bx | b0]`` (``theta`` here is ``x0``).
    """
    reduced = pp.reduced_A
    reduced.cache()
    indices, indptr, shape = reduced.problem_data_index
    last = slice(int(indptr[-2]), int(indptr[-1]))
    rows = np.asarray(indices[last])
    T = sp.csr_matrix(reduced.reduced_mat)[last, :].toarray()
    col = int(pp.param_id_to_col[x0.id])
    n = x0.size
    b0 = np.zeros(shape[0])
    Bx = np.zeros((shape[0], n))
    np.add.at(b0, rows, T[:, -1])
    np.add.at(Bx, rows, T[:, col : col + n])
    return b0, Bx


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
        self.pol = pol
        n, n_eq, rows = pol.n, pol.n_eq, pol.rows
        work = np.concatenate([np.arange(n_eq), n_eq + np.flatnonzero(active)])
        single = pol.single[work]
        self.fix_rows = work[single]
        self.fixed = pol.single_col[self.fix_rows]
        if np.unique(self.fixed).size != self.fixed.size:
            raise _Degenerate("two working rows fix one variable")
        self.fix_coef = pol.single_coef[self.fix_rows]
        self.general = work[~single]
        is_free = np.ones(n, dtype=bool)
        is_free[self.fixed] = False
        self.free = np.flatnonzero(is_free)
        nF, nG = self.free.size, self.general.size
        # The reduced KKT matrix, picked out of the coordinates of P and A.
        var = np.full(n, -1, dtype=np.int64)
        var[self.free] = np.arange(nF)
        row = np.full(rows, -1, dtype=np.int64)
        row[self.general] = nF + np.arange(nG)
        pr, pc = var[pol.P_row], var[pol.P_col]
        kp = (pr >= 0) & (pc >= 0)
        ar, ac = row[pol.A_row], var[pol.A_col]
        ka = (ar >= 0) & (ac >= 0)
        ar, ac, ad = ar[ka], ac[ka], pol.A_val[ka]
        K = sp.coo_matrix(
            (
                np.concatenate([pol.P_val[kp], ad, ad]),
                (np.concatenate([pr[kp], ar, ac]), np.concatenate([pc[kp], ac, ar])),
            ),
            shape=(nF + nG,) * 2,
        )
        self.M: FloatArray | None = None
        self.verified = False
        self.solve: Any
        if nF + nG <= DENSE_KKT:
            Kd = K.toarray()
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
            # Decided by size alone, so a working set always gives the same bits.
            if max(n, rows) <= OPERATOR_SIZE:
                self._operator(Kinv)
        else:
            try:
                self.solve = spla.splu(K.tocsc()).solve
            except RuntimeError as exc:  # exactly singular: this working set is degenerate
                raise _Degenerate("singular working set") from exc

    def _operator(self, Kinv: FloatArray) -> None:
        """Store ``[z; y] = M b + m0``, the same computation as :meth:`__call__`, unrolled."""
        pol, nF, n, rows = self.pol, self.free.size, self.pol.n, self.pol.rows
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

    def __call__(self, b: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Primal point, multipliers of every row and slacks ``b - A z``."""
        pol = self.pol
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

    def accurate(self, z: FloatArray, y: FloatArray, slack: FloatArray) -> bool:
        """Whether ``(z, y)`` meets stationarity and the working equalities to :data:`POLISH_TOL`.

        A densely inverted working set was verified when it was built; a point from
        a sparse LU is checked here.
        """
        if self.verified:
            return True
        pol = self.pol
        Pz = pol.times_P(z)
        stat = float(np.abs(Pz + pol.qp.c + pol.AT @ y).max(initial=0.0))
        scale = max(1.0 + float(np.abs(Pz).max(initial=0.0)), 1.0 / pol.inv_c)
        eq = float(np.abs(slack[self.general]).max(initial=0.0))
        return stat <= POLISH_TOL * scale and eq <= POLISH_TOL * (1.0 + float(np.abs(slack).max()))


class _Degenerate(Exception):
    """A working set whose KKT system has no unique solution."""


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
    meets the same active sets again and again.

    Attributes
    ----------
    n_factorizations
        Working sets factorised so far (cache misses).

    """

    def __init__(self, qp: QPData, max_iter: int = 8, cache_size: int = 64) -> None:
        self.qp, self.max_iter, self.cache_size = qp, max_iter, cache_size
        self.n, self.n_eq, self.rows = qp.c.size, qp.n_zero, qp.b0.size
        P = sp.coo_matrix(qp.P + sp.triu(qp.P, k=1).T)
        A = sp.csr_matrix(qp.A)
        A.sum_duplicates()
        self.dense = self.n <= DENSE_VARIABLES
        self.P: Matrix = P.toarray() if self.dense else P.tocsr()
        # The MPC's Hessian is diagonal: then P z is one elementwise product.
        diagonal = bool(np.all(P.row == P.col))
        self._P_diag = P.tocsr().diagonal() if diagonal else None
        self.A: Matrix = A.toarray() if self.dense else A
        self.AT: Matrix = A.T.toarray() if self.dense else A.T.tocsr()
        Ac = A.tocoo()
        self.P_row, self.P_col, self.P_val = P.row, P.col, P.data
        self.A_row, self.A_col, self.A_val = Ac.row, Ac.col, Ac.data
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

    def polish(self, b: FloatArray, s: FloatArray, y: FloatArray) -> FloatArray | None:
        """Return the polished primal point, or ``None`` if no consistent active set was found.

        The iterations run until the working set is consistent to rounding
        (:data:`EXACT_TOL`), which pins down the unique optimum whatever the
        interior-point guess was. If they stop short of that (a cycle, or
        ``max_iter``), the least violating point is kept. It is returned only if
        it satisfies the KKT conditions to :data:`POLISH_TOL`: the signs are
        checked here, stationarity and the working equalities by the working set.
        """
        n_eq = self.n_eq
        if self.rows == n_eq:  # no inequality: nothing for the interior point to leave undecided
            return None
        active = y[n_eq:] > s[n_eq:]
        key = active.tobytes()
        inv_b = 1.0 / (1.0 + float(np.abs(b).max()))
        best, best_sign = None, POLISH_TOL
        for _ in range(self.max_iter):
            ws = self._working_set(key, active)
            if ws is None:  # singular or contradictory working set
                break
            z, y_rows, slack = ws(b)
            s_in, y_in = slack[n_eq:], y_rows[n_eq:]
            sign = -min(float(s_in.min()) * inv_b, float(y_in.min()) * self.inv_c)
            if sign <= best_sign:
                best, best_sign = (ws, z, y_rows, slack), sign
                if sign <= EXACT_TOL:
                    break
            active = y_in > s_in
            new_key = active.tobytes()
            if new_key == key:
                break
            key = new_key
        if best is None or not best[0].accurate(best[1], best[2], best[3]):
            return None
        return best[1]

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
        self._sets[key] = ws
        if len(self._sets) > self.cache_size:
            self._sets.popitem(last=False)
        return ws


def _sub(M: Matrix, rows: IntArray, cols: IntArray) -> Matrix:
    """``M[rows][:, cols]`` for a dense array or a CSR matrix."""
    if isinstance(M, np.ndarray):
        return M[np.ix_(rows, cols)]
    return M[rows][:, cols]


def _dense(M: Matrix) -> FloatArray:
    return M if isinstance(M, np.ndarray) else M.toarray()
