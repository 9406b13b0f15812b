"""One player's model predictive controller, eq. (3)-(4) and (8)-(11).

A *player* is any set ``P`` of nodes: a single agent or a coalition. Its MPC
predicts only its own states ``x_p`` and chooses only the flows it owns
``u_p``; inflows from outside ``P`` are an unmodelled disturbance (Sec. V).
For a merger ``P1 u P2`` the same construction gives the block matrices
``Xi`` and ``Upsilon`` of eq. (11): restricting the network's ``A`` and ``B``
to the rows of ``P`` and the columns of the flows owned by ``P`` is exactly
``diag(A_p1, A_p2)`` and ``[[B_p1, Y12], [Y21, B_p2]]``.

Build once, solve many: the player's QP data (:mod:`coal.qp`, built directly,
or compiled from cvxpy with ``qp_backend="cvxpy"``) are built once per
structure. A player whose inequality rows are flow bounds and whose size is
within :data:`ACTIVE_SET_MAX_FLOWS` is solved by a dual active-set method
hot-started from its own previous working set (:mod:`coal.activeset`); the
others, and any solve the active-set path cannot certify, go to a persistent
Clarabel solver whose right-hand side ``b`` is updated in place. Either way the
plan is the exact solution on its active set (:mod:`coal.polish`). A player on
the Clarabel path is hot-started too: the polish's active-set iterations are first
run from the working set of the player's last polished solve, and if they reach a
certified point (the QP is strictly convex, so it is the optimum) Clarabel is not
called; in closed loop they usually do, on one to three working sets. The point
lies on the optimum's canonical working set
(:meth:`coal.polish.ActiveSetPolisher.iterate`), so it does not depend on where the
iterations started. Players whose QPs are identical (same ``A_p``, ``B_p``,
bounds and weights, e.g. two interior nodes of the grid) may share one compiled
QP through a ``shared`` cache: the second one then never builds it.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable, Mapping, MutableMapping
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import clarabel
import numpy as np
from numpy.typing import NDArray

from coal.activeset import ActiveSetSolver, condensable
from coal.network import FlowNetwork
from coal.polish import ActiveSetPolisher
from coal.qp import (
    QP_BACKENDS,
    PlayerProblem,
    QPData,
    build_problem,
    build_qp,
    compile_problem,
    solve_with_cvxpy,
)

if TYPE_CHECKING:  # cvxpy is imported on first use: it costs seconds, readers of results skip it
    import cvxpy as cp

__all__ = [
    "CompiledQP",
    "MPCSolution",
    "PlayerMPC",
    "SolverError",
    "clarabel_settings",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
_sum = np.add.reduce

#: Settings for every Clarabel solve. Data updates need presolve off; qdldl is
#: pinned because 'auto' picks faer on large grids, measured 5.6x slower there.
DEFAULT_SOLVER_SETTINGS: Mapping[str, Any] = {
    "verbose": False,
    "presolve_enable": False,
    "direct_solve_method": "qdldl",
}

#: Players with at most this many flow variables (flows x Np) take the active-set
#: path; larger ones Clarabel + polish. Chosen by measurement (``benchmarks/threshold.py``:
#: CPU per player, QP build and setup included, over the paper's six schemes): the
#: hot-started active set is 0.4-0.6x Clarabel's cost up to the crossover, which lies
#: at 176-200 flow variables for Np = 8, 252-308 for Np = 14 and 240-320 for Np = 20;
#: beyond it DAQP's dense setup (O(n^3)) and its cold starts cost more than they save.
ACTIVE_SET_MAX_FLOWS = {8: 176, 14: 240, 20: 240}


#: A compiled player's memory bound (issue 16). On the active-set path the dense
#: condensed Hessian and DAQP's workspace (its copy, the inverse Cholesky factor)
#: cost about ``3 * 8 * n^2`` bytes for ``n`` flow variables, plus the cache of
#: working-set maps (``coal.activeset``, 128 KiB): that caps ``n`` at
#: :data:`MEMORY_MAX_FLOWS`, below the speed crossover at Np = 14 and 20. The other
#: arrays (the states' map from the flows, ``states x n``) come out of the cache's
#: share (``ActiveSetSolver(max_bytes=...)``), so the active-set solver stays within the
#: bound. A player on the Clarabel route holds instead its polisher (at most 512 KiB of
#: factors, about 0.7 MB of memory, plus a copy of the KKT matrix); the QP data come on
#: top (tens of KB on the 4 x 4 grid), and so do the live Clarabel solvers
#: (:data:`CLARABEL_SOLVERS`).
MAX_PLAYER_BYTES = 1024 * 1024
MEMORY_MAX_FLOWS = int(((MAX_PLAYER_BYTES - 128 * 1024 - 64 * 1024) / 24) ** 0.5)


def active_set_max_flows(horizon: int) -> int:
    """Return the size threshold for ``horizon``.

    It is the speed crossover measured nearest ``horizon``, capped by the memory
    bound (:data:`MEMORY_MAX_FLOWS`).
    """
    nearest = min(ACTIVE_SET_MAX_FLOWS, key=lambda h: (abs(h - horizon), h))
    return min(ACTIVE_SET_MAX_FLOWS[nearest], MEMORY_MAX_FLOWS)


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


#: Live Clarabel solvers per process (see :attr:`CompiledQP.solver`): 4 x 3-5 MB. Measured
#: on the laptop sweep's first chunk (10 points), before issue 16's bounded bank: 32 live
#: solvers peaked at 913 MB, 4 at 469 MB, CPU within 4 %. (With the bank of 64 players, the
#: polish's 512 KiB caches and no reference cycles, the chunk now peaks at about 320 MiB.)
CLARABEL_SOLVERS = 4
_LIVE_SOLVERS: OrderedDict[int, CompiledQP] = OrderedDict()


class CompiledQP:
    """What one QP build yields, shareable by players with identical QPs.

    Attributes
    ----------
    qp
        The conic data.
    x_col, u_col
        First column of the states and of the flows in the solver's variable
        (``u_col`` is ``None`` for a player that owns no flow).
    polisher
        The active-set polisher (built on first use: the active-set path does not
        need it), or ``None`` without polishing.
    activeset
        The hot-started active-set solver, or ``None`` where Clarabel solves.

    """

    def __init__(
        self,
        qp: QPData,
        x_col: int,
        u_col: int | None,
        settings: Mapping[str, Any],
        polish: bool,
        activeset: ActiveSetSolver | None = None,
    ) -> None:
        self.qp, self.x_col, self.u_col = qp, x_col, u_col
        self.polish, self.activeset = polish, activeset
        self._polisher: ActiveSetPolisher | None = None
        self._settings = clarabel_settings(settings)  # refuses an unknown setting now
        self._solver: Any = None

    @property
    def polisher(self) -> ActiveSetPolisher | None:
        """The active-set polisher of the interior-point path (``None`` without polishing)."""
        if self.polish and self._polisher is None:
            self._polisher = ActiveSetPolisher(self.qp)
        return self._polisher

    @property
    def solver(self) -> Any:
        """The persistent Clarabel solver (set up on first use); each solve updates its ``b``.

        At most :data:`CLARABEL_SOLVERS` solvers live at once in a process (least
        recently used released first, set up again on their next use): one costs
        3-5 MB, and a sweep's bank holds hundreds of players. A solve does not depend
        on whether its solver is new (Clarabel starts every solve afresh).
        """
        if self._solver is None:
            qp = self.qp
            self._solver = clarabel.DefaultSolver(qp.P, qp.c, qp.A, qp.b0, qp.cones, self._settings)
        _LIVE_SOLVERS[id(self)] = self
        _LIVE_SOLVERS.move_to_end(id(self))
        while len(_LIVE_SOLVERS) > CLARABEL_SOLVERS:
            _, old = _LIVE_SOLVERS.popitem(last=False)
            old._solver = None
        return self._solver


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
        Interior-point iterations, or active-set iterations on that path.
    polished
        Whether the polished (exact active-set) point was accepted.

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
        QP is already in it reuses that compilation (and its solvers);
        otherwise it compiles and stores its own. ``None``: always compile.
    qp_backend
        ``'direct'`` builds the QP data with numpy (:func:`coal.qp.build_qp`);
        ``'cvxpy'`` compiles the reference cvxpy formulation. Same data either way.
    active_set
        Solve by the hot-started active-set method where it applies, and hot-start
        the polish of the Clarabel route from the last working set (see module
        docstring; a hot-started solve never calls Clarabel, so ``solver_settings``
        do not reach it); ``False``: always Clarabel, polished from its own point
        (the reference path). Requires ``polish``.

    Attributes
    ----------
    compiled_here
        Whether constructing this player built (or compiled) its QP.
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
        qp_backend: str = "direct",
        active_set: bool = True,
    ) -> None:
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        if qp_backend not in QP_BACKENDS:
            raise ValueError(
                f"qp_backend = {qp_backend!r} is not allowed: must be one of "
                + ", ".join(repr(b) for b in QP_BACKENDS)
            )
        self.qp_backend = qp_backend
        self.active_set = bool(active_set) and bool(polish)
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
        # This player's DAQP workspace (built on first solve): it keeps the player's
        # last working set, the hot start of its next active-set solve.
        self._daqp: Any = None
        # The working set of its last polished solve: the hot start on the Clarabel path.
        self._last_active: NDArray[np.bool_] | None = None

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
            self.qp_backend,
            self.active_set,
        )

    # -- the cvxpy problem ---------------------------------------------------------------------

    @cached_property
    def _cvx(self) -> PlayerProblem:
        """The DPP problem, its parameter ``x0`` and its variables ``x``, ``u``."""
        return build_problem(
            self.A_p, self.B_p, self._upper, self.horizon, self.state_weight,
            self.input_weight, self.setpoint,
        )  # fmt: skip

    @property
    def problem(self) -> cp.Problem:
        """The player's DPP cvxpy problem (parameter :attr:`x0`)."""
        return self._cvx.problem

    @property
    def x0(self) -> cp.Parameter:
        """The problem's parameter: the player's initial state."""
        return self._cvx.x0

    @property
    def qp(self) -> QPData:
        """The compiled conic QP."""
        return self._compiled.qp

    # -- compilation ---------------------------------------------------------------------------

    def _compile(self) -> CompiledQP:
        """Build the QP data once; set up its polisher and, where it applies, the active set."""
        if self.qp_backend == "cvxpy":
            qp, x_col, u_col = compile_problem(self._cvx)
        else:
            qp, x_col, u_col = build_qp(
                self.A_p, self.B_p, self._upper, self.horizon, self.state_weight,
                self.input_weight, self.setpoint,
            )  # fmt: skip
        activeset = None
        if (
            self.polish
            and self.active_set
            and u_col is not None
            and qp.c.size - u_col <= active_set_max_flows(self.horizon)
            and condensable(qp, u_col)
        ):
            activeset = ActiveSetSolver(qp, u_col, max_bytes=MAX_PLAYER_BYTES)
        return CompiledQP(qp, x_col, u_col, self.solver_settings, self.polish, activeset)

    # -- solving -------------------------------------------------------------------------------

    def solve(self, x0: FloatArray) -> MPCSolution:
        """Solve the player's MPC from its current state ``x0`` (length ``|P|``).

        Raises
        ------
        SolverError
            If Clarabel does not report ``Solved``.

        """
        compiled = self._compiled
        x0 = np.asarray(x0, dtype=float)
        if compiled.activeset is not None:
            if self._daqp is None:
                self._daqp = compiled.activeset.new_model()
            out = compiled.activeset.solve(self._daqp, x0)  # b only if its checks need it
            if out is not None:
                self.n_solves += 1
                return self._unpack(out[0], out[1], True)
            self._daqp = None  # not certified: a fresh workspace (cold start) next time
        b = compiled.qp.b(x0)
        polisher = compiled.polisher
        if self.active_set and polisher is not None and polisher.unique:
            # Certified from the last working set, or on a first solve from the empty
            # one: the optimum, without an interior point. Either lands on the canonical
            # working set, a function of the optimum alone, as Clarabel's polished point
            # does: the same bits.
            if self._last_active is not None:
                hot = polisher.iterate(b, self._last_active, canonical_only=True)
            else:
                hot = polisher.cold_start(b)
            if hot is not None:
                self.n_solves += 1
                z, self._last_active = hot
                return self._unpack(z, 0, True)
        compiled.solver.update(b=b)
        sol = compiled.solver.solve()
        self.n_solves += 1
        status = str(sol.status)
        if status != "Solved":
            raise SolverError(self.nodes, status)
        z = np.asarray(sol.x, dtype=float)
        polished = False
        if polisher is not None:
            exact = polisher.iterate(b, polisher.guess(np.asarray(sol.s), np.asarray(sol.z)))
            if exact is None:
                self.n_polish_rejected += 1
            else:
                (z, self._last_active), polished = exact, True
        return self._unpack(z, int(sol.iterations), polished)

    def solve_cvxpy(self, x0: FloatArray) -> MPCSolution:
        """Solve through ``cvxpy.Problem.solve`` (reference route for tests and benchmarks)."""
        out = solve_with_cvxpy(self._cvx, x0, dict(DEFAULT_SOLVER_SETTINGS))
        if isinstance(out, str):
            raise SolverError(self.nodes, out)
        return self._record(out[0], out[1], 0, False)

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
        # np.add.reduce: the reduction of ndarray.sum without its Python-level wrapper
        # (per solve; the same bits).
        dx = x - self.setpoint
        node_cost = self.state_weight * _sum(dx * dx, axis=1)
        if u.size:
            node_cost = node_cost + np.bincount(
                self._flow_node, weights=self.input_weight * _sum(u * u, axis=1), minlength=len(x)
            )
        # One node: the sum is its one term (add.reduce copies it), without the reduction.
        cost = float(node_cost[0]) if node_cost.size == 1 else float(_sum(node_cost))
        return MPCSolution(
            nodes=self.nodes,
            flows=self.flows,
            x=x,
            u=u,
            cost=cost,
            node_cost=node_cost,
            iterations=iterations,
            polished=polished,
        )
