"""One player's model predictive controller, eq. (3)-(4) and (8)-(11).

A *player* is any set ``P`` of nodes: a single agent or a coalition. Its MPC
predicts only its own states ``x_p`` and chooses only the flows it owns
``u_p``; inflows from outside ``P`` are an unmodelled disturbance (Sec. V).
For a merger ``P1 u P2`` the same construction gives the block matrices
``Xi`` and ``Upsilon`` of eq. (11): restricting the network's ``A`` and ``B``
to the rows of ``P`` and the columns of the flows owned by ``P`` is exactly
``diag(A_p1, A_p2)`` and ``[[B_p1, Y12], [Y21, B_p2]]``.

Build once, solve many: the cvxpy problem is DPP in the player's initial state
and is compiled once. The compiled conic data feed a persistent Clarabel
solver whose right-hand side ``b`` is updated in place for each new state, so
a solve costs what Clarabel costs.

Interior-point leaks: an interior-point solution leaves flows of order
``sqrt(tol)`` where the exact optimum is 0 (a node at its set-point keeps its
outflows slightly open). In closed loop that water leaks into the neighbours.
Every solution is therefore *polished* on its active set: the constraints
that Clarabel's primal-dual pair identifies as active are imposed as
equalities and the KKT system of the resulting equality-constrained QP is
solved exactly with a sparse LU. The polished point is accepted only if it is
primal and dual feasible; otherwise the interior-point point is kept and the
rejection is counted. This is the polishing step of OSQP (Stellato et al.,
2020, Sec. 4), applied to Clarabel's output.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones
from numpy.typing import NDArray

from coal.network import FlowNetwork

__all__ = [
    "ActiveSetPolisher",
    "MPCSolution",
    "PlayerMPC",
    "QPData",
    "SolverError",
    "clarabel_settings",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Settings for every Clarabel solve. Data updates need presolve off; qdldl is
#: pinned because 'auto' picks faer on large grids, measured 5.6x slower there.
DEFAULT_SOLVER_SETTINGS: Mapping[str, Any] = {
    "verbose": False,
    "presolve_enable": False,
    "direct_solve_method": "qdldl",
}

#: Feasibility tolerance of an accepted polished point, relative to the data scale.
POLISH_TOL = 1e-9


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
    ``P`` is upper-triangular, as Clarabel expects.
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
        self.flows: IntArray = network.flows_of(set(self.nodes))
        rows = np.array(self.nodes)
        # eq. (10)/(11): the player's model keeps its own rows and its own flows only.
        self.A_p: FloatArray = network.A[np.ix_(rows, rows)]
        self.B_p: FloatArray = network.B[np.ix_(rows, self.flows)]
        upper = network.upper[self.flows]
        # Which of the player's flows belong to which of its nodes (for node_cost).
        self._flow_node = np.searchsorted(rows, network.owner[self.flows])

        n, m, Np = len(self.nodes), len(self.flows), horizon
        self.x0 = cp.Parameter(n, name="x0")
        self._x = cp.Variable((n, Np + 1), name="x")
        self._u = cp.Variable((m, Np), name="u") if m else None
        cons: list[cp.Constraint] = [self._x[:, 0] == self.x0]
        drift = self.A_p @ self._x[:, :-1]
        if self._u is not None:
            cons.append(self._x[:, 1:] == drift + self.B_p @ self._u)
            cons.append(self._u >= 0)
            bounded = np.flatnonzero(np.isfinite(upper))
            if bounded.size:
                cons.append(self._u[bounded, :] <= upper[bounded][:, None])
        else:
            cons.append(self._x[:, 1:] == drift)
        # eq. (2)/(7): stage cost summed over t = k .. k+Np (states) and k .. k+Np-1 (inputs).
        objective = self.state_weight * cp.sum_squares(self._x - self.setpoint)
        if self._u is not None:
            objective = objective + self.input_weight * cp.sum_squares(self._u)
        self.problem = cp.Problem(cp.Minimize(objective), cons)
        self.qp = self._compile()
        self._solver = clarabel.DefaultSolver(
            self.qp.P,
            self.qp.c,
            self.qp.A,
            self.qp.b0,
            self.qp.cones,
            clarabel_settings(solver_settings),
        )
        self._polisher = ActiveSetPolisher(self.qp)
        self.n_solves = 0
        self.n_polish_rejected = 0

    # -- compilation ---------------------------------------------------------------------------

    def _compile(self) -> QPData:
        """Compile the DPP problem once and read off the affine map ``x0 -> b``."""
        n = len(self.nodes)
        probes = [np.zeros(n), *np.eye(n)]
        datas = []
        for value in probes:
            self.x0.value = value
            data, chain, _ = self.problem.get_problem_data(cp.CLARABEL)
            datas.append(data)
        self._chain = chain
        first = datas[0]
        dims = first["dims"]
        if dims.soc or dims.psd or dims.exp or dims.p3d:
            raise RuntimeError("player MPC compiled to cones other than zero/nonnegative")
        pp = first["param_prob"]
        cols = pp.var_id_to_col
        self._x_col = cols[self._x.id]
        self._u_col = cols[self._u.id] if self._u is not None else None
        b0 = np.asarray(first["b"], dtype=float)
        Bx = np.column_stack([np.asarray(d["b"], dtype=float) - b0 for d in datas[1:]])
        P = sp.triu(first["P"]).tocsc()
        return QPData(
            P=P,
            c=np.asarray(first["c"], dtype=float),
            A=sp.csc_matrix(first["A"]),
            b0=b0,
            Bx=Bx,
            cones=dims_to_solver_cones(dims),
            n_zero=int(dims.zero),
            n_nonneg=int(dims.nonneg),
        )

    # -- solving -------------------------------------------------------------------------------

    def solve(self, x0: FloatArray) -> MPCSolution:
        """Solve the player's MPC from its current state ``x0`` (length ``|P|``).

        Raises
        ------
        SolverError
            If Clarabel does not report ``Solved``.

        """
        x0 = np.asarray(x0, dtype=float)
        b = self.qp.b(x0)
        self._solver.update(b=b)
        sol = self._solver.solve()
        self.n_solves += 1
        status = str(sol.status)
        if status != "Solved":
            raise SolverError(self.nodes, status)
        z = np.asarray(sol.x, dtype=float)
        polished = False
        if self.polish:
            zp = self._polisher.polish(b, np.asarray(sol.s), np.asarray(sol.z))
            if zp is None:
                self.n_polish_rejected += 1
            else:
                z, polished = zp, True
        return self._unpack(z, int(sol.iterations), polished)

    def solve_cvxpy(self, x0: FloatArray) -> MPCSolution:
        """Solve through ``cvxpy.Problem.solve`` (reference route for tests and benchmarks)."""
        self.x0.value = np.asarray(x0, dtype=float)
        self.problem.solve(solver=cp.CLARABEL, **DEFAULT_SOLVER_SETTINGS)
        if self.problem.status != cp.OPTIMAL:
            raise SolverError(self.nodes, str(self.problem.status))
        u = self._u.value if self._u is not None else np.zeros((0, self.horizon))
        return self._record(np.asarray(self._x.value), np.asarray(u), 0, False)

    def _unpack(self, z: FloatArray, iterations: int, polished: bool) -> MPCSolution:
        n, m, Np = len(self.nodes), len(self.flows), self.horizon
        x = z[self._x_col : self._x_col + n * (Np + 1)].reshape((n, Np + 1), order="F")
        if self._u_col is None:
            u = np.zeros((0, Np))
        else:
            u = z[self._u_col : self._u_col + m * Np].reshape((m, Np), order="F")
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


class ActiveSetPolisher:
    """Exact solution of a player's QP on its active set (built once per player).

    For the rows ``A z + s = b`` of the non-negative cone, an active row is imposed
    as ``A_i z = b_i``; an inactive row gets ``y_i = 0``. Writing ``D`` for the 0/1
    activity mask, every active set shares one sparse pattern::

        [[P,      A'      ], [z],   [-c   ]
         [D A,  -(I - D)  ]] [y]  = [D b  ]

    so changing the active set only rewrites the matrix values. Starting from the
    guess of the interior-point pair (``y_i > s_i``), primal-dual active-set
    iterations (Hintermuller, Ito & Kunisch, 2002) release rows with negative
    multipliers and add violated rows until the set repeats. This settles the
    degenerate rows an interior-point method leaves undecided, e.g. the flows of
    a node sitting at its set-point, where both slack and multiplier are zero.
    """

    def __init__(self, qp: QPData, max_iter: int = 8) -> None:
        self.qp, self.max_iter = qp, max_iter
        n, rows_b = qp.c.size, qp.b0.size
        P = sp.coo_matrix(qp.P + sp.triu(qp.P, k=1).T)
        A = sp.coo_matrix(qp.A)
        r = np.concatenate([P.row, A.col, n + A.row, n + np.arange(rows_b)])
        c = np.concatenate([P.col, n + A.row, A.col, n + np.arange(rows_b)])
        self._base = np.concatenate([P.data, A.data, A.data, np.zeros(rows_b)])
        k0 = P.nnz + A.nnz
        self._lower = np.arange(k0, k0 + A.nnz)
        self._lower_row = A.row
        self._diag = np.arange(k0 + A.nnz, k0 + A.nnz + rows_b)
        # csc built from the position of each entry, so its .data order maps back to ours.
        pos = sp.csc_matrix(
            (np.arange(1, r.size + 1, dtype=float), (r, c)), shape=(n + rows_b,) * 2
        )
        self._perm = pos.data.astype(np.int64) - 1
        self._K = pos
        self._n = n

    def polish(self, b: FloatArray, s: FloatArray, y: FloatArray) -> FloatArray | None:
        """Return the polished primal point, or ``None`` if no consistent active set was found."""
        qp, n, n_eq = self.qp, self._n, self.qp.n_zero
        active = np.concatenate([np.ones(n_eq, dtype=bool), y[n_eq:] > s[n_eq:]])
        scale_b = 1.0 + float(np.max(np.abs(b), initial=0.0))
        scale_c = 1.0 + float(np.max(np.abs(qp.c), initial=0.0))
        rhs_top = -qp.c
        for _ in range(self.max_iter):
            d = active.astype(float)
            vals = self._base.copy()
            vals[self._lower] *= d[self._lower_row]
            vals[self._diag] = d - 1.0
            self._K.data = vals[self._perm]
            try:
                sol = spla.splu(self._K).solve(np.concatenate([rhs_top, d * b]))
            except RuntimeError:  # singular: this active set is degenerate
                return None
            zp, yp = sol[:n], sol[n:]
            slack = b - qp.A @ zp
            ok_primal = slack[n_eq:] >= -POLISH_TOL * scale_b
            ok_dual = yp[n_eq:] >= -POLISH_TOL * scale_c
            if ok_primal.all() and ok_dual.all():
                return np.asarray(zp, dtype=float)
            new_active = active.copy()
            new_active[n_eq:] = (yp[n_eq:] - slack[n_eq:]) > 0
            if np.array_equal(new_active, active):
                return None
            active = new_active
        return None
