"""A player's QP as conic data: built directly, or compiled from a cvxpy problem.

The problem of eq. (3)-(4) (a single agent) or eq. (9)-(11) (a coalition) is
a QP in the stacked states and flows ``z = [vec x; vec u]``, with a right-hand
side affine in the player's initial state, so that every later solve only
updates ``b``. There are two ways to the same :class:`QPData`:

* :func:`build_qp` (``qp_backend: direct``, the default) writes the integrator
  chain, the box bounds and the weights as sparse triplets with numpy, in the
  layout cvxpy produces (columns, rows, signs), in about a millisecond;
* :func:`build_problem` + :func:`compile_problem` (``qp_backend: cvxpy``) state the
  same problem as a readable cvxpy DPP problem and compile it once (tens of
  milliseconds, and a 1.5 s import); the affine map ``x0 -> b`` is read off
  cvxpy's parameter tensor. It is the reference the direct builder is tested
  against (``tests/core/test_qp_backends.py``: equal data to 1e-14).

This is the only module that touches cvxpy, and only on the cvxpy backend.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

if TYPE_CHECKING:  # cvxpy is imported on first use: it costs seconds, readers of results skip it
    import cvxpy as cp

__all__ = [
    "QP_BACKENDS",
    "PlayerProblem",
    "QPData",
    "build_problem",
    "build_qp",
    "compile_problem",
    "solve_with_cvxpy",
]

#: How a player's QP data is produced (config key ``qp_backend``).
QP_BACKENDS = ("direct", "cvxpy")

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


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
class PlayerProblem:
    """The DPP problem of one player, its parameter and its variables.

    Attributes
    ----------
    problem
        ``min sum_t q |x(t) - x-bar|^2 + r |u(t)|^2`` over the horizon, s.t. the
        player's model, ``x(0) = x0`` and ``0 <= u <= u_max``.
    x0
        The parameter: the player's initial state.
    x, u
        States ``(|P|, Np + 1)`` and flows ``(m, Np)`` (``u`` is ``None`` for a
        player that owns no flow).

    """

    problem: cp.Problem
    x0: cp.Parameter
    x: cp.Variable
    u: cp.Variable | None


def build_qp(
    A_p: FloatArray,
    B_p: FloatArray,
    upper: FloatArray,
    horizon: int,
    state_weight: float,
    input_weight: float,
    setpoint: float,
) -> tuple[QPData, int, int | None]:
    """Build the player's QP data directly, eq. (2)-(4) and (7)-(11), as cvxpy would.

    The variable is ``z = [vec x; vec u]`` (column-major: ``x(0)`` of every node
    first). The rows are ``x(0) = x0`` and ``x(t+1) - A_p x(t) - B_p u(t) = 0``
    (the zero cone), then ``-u <= 0`` for every flow and ``u_j <= u_max_j`` for
    every bounded flow ``j`` (the non-negative cone), each block in column-major
    order. The objective is ``sum_t q |x(t)|^2 - 2 q x-bar 1'x(t) + r |u(t)|^2``,
    i.e. ``P = diag(2q, 2r)`` and ``c = -2 q x-bar`` on the states (the constant
    ``q |x-bar|^2`` does not move the optimum; the plan's cost is evaluated from
    the plan). Parameters as in :func:`build_problem`.

    Returns
    -------
    tuple
        The QP data, and the first columns of ``x`` and of ``u`` (``None`` for a
        player that owns no flow).

    """
    import clarabel

    n, m, Np = A_p.shape[0], B_p.shape[1], horizon
    nx, nu = n * (Np + 1), m * Np
    q, r, xbar = float(state_weight), float(input_weight), float(setpoint)
    xi = np.arange(nx).reshape((n, Np + 1), order="F")  # column of x_i(t)
    ui = nx + np.arange(nu).reshape((m, Np), order="F")  # column of u_j(t)
    rows: list[IntArray] = []
    cols: list[IntArray] = []
    vals: list[FloatArray] = []

    def put(r_: IntArray, c_: IntArray, v: FloatArray | float) -> None:
        rows.append(np.ravel(r_))
        cols.append(np.ravel(c_))
        vals.append(np.ravel(np.broadcast_to(np.asarray(v, dtype=float), np.shape(r_))))

    put(np.arange(n), xi[:, 0], 1.0)  # x(0) = x0
    dyn = n + np.arange(n * Np).reshape((n, Np), order="F")  # row of x_i(t+1) = ...
    put(dyn, xi[:, 1:], 1.0)
    ai, aj = np.nonzero(A_p)
    put(dyn[ai, :], xi[aj, :-1], -A_p[ai, aj][:, None])
    bi, bj = np.nonzero(B_p)
    put(dyn[bi, :], ui[bj, :], -B_p[bi, bj][:, None])
    n_zero = nx
    put(n_zero + np.arange(nu), ui.ravel(order="F"), -1.0)  # -u + s = 0, s >= 0
    bounded = np.flatnonzero(np.isfinite(upper))
    nb = bounded.size * Np
    put(n_zero + nu + np.arange(nb), ui[bounded, :].ravel(order="F"), 1.0)
    n_nonneg = nu + nb
    n_rows = n_zero + n_nonneg
    triplets = (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols)))
    A = sp.csc_matrix(triplets, shape=(n_rows, nx + nu))
    A.sum_duplicates()
    A.sort_indices()
    b0 = np.zeros(n_rows)
    b0[n_zero + nu :] = np.tile(upper[bounded], Np)
    Bx = np.zeros((n_rows, n))
    Bx[np.arange(n), np.arange(n)] = 1.0
    diag = np.concatenate([np.full(nx, 2.0 * q), np.full(nu, 2.0 * r)])
    P = sp.diags(diag, format="csc")
    c = np.zeros(nx + nu)
    c[:nx] = -(2.0 * q * xbar)
    cones: list[Any] = [clarabel.ZeroConeT(n_zero)]
    if n_nonneg:
        cones.append(clarabel.NonnegativeConeT(n_nonneg))
    qp = QPData(P=P, c=c, A=A, b0=b0, Bx=Bx, cones=cones, n_zero=n_zero, n_nonneg=n_nonneg)
    return qp, 0, (nx if m else None)


def build_problem(
    A_p: FloatArray,
    B_p: FloatArray,
    upper: FloatArray,
    horizon: int,
    state_weight: float,
    input_weight: float,
    setpoint: float,
) -> PlayerProblem:
    """Build the player's MPC as a DPP problem, eq. (2)-(4) and (7)-(11).

    Parameters
    ----------
    A_p, B_p
        The player's model: its rows of ``A`` and ``B``, and the columns of its own flows.
    upper
        Upper bound of each of its flows (``inf`` for none).
    horizon
        Np.
    state_weight, input_weight, setpoint
        ``q``, ``r`` and ``x-bar``.

    """
    import cvxpy as cp
    from cvxpy.atoms.affine.sum import sum as cp_sum
    from cvxpy.atoms.sum_squares import sum_squares

    n, m, Np = A_p.shape[0], B_p.shape[1], horizon
    x0 = cp.Parameter(n, name="x0")
    x = cp.Variable((n, Np + 1), name="x")
    u = cp.Variable((m, Np), name="u") if m else None
    cons: list[cp.Constraint] = [x[:, 0] == x0]
    drift = A_p @ x[:, :-1]
    if u is not None:
        cons.append(x[:, 1:] == drift + B_p @ u)
        cons.append(u >= 0)
        bounded = np.flatnonzero(np.isfinite(upper))
        if bounded.size:
            cons.append(u[bounded, :] <= upper[bounded][:, None])
    else:
        cons.append(x[:, 1:] == drift)
    # eq. (2)/(7): stage cost summed over t = k .. k+Np (states) and k .. k+Np-1 (inputs).
    # q |x - x-bar|^2 is written q |x|^2 - 2 q x-bar 1'x (+ a constant that does not move
    # the optimum): cvxpy would otherwise add one auxiliary variable per state. The plan's
    # cost is always evaluated from the plan, constant included.
    q, r, xbar = state_weight, input_weight, setpoint
    objective = q * sum_squares(x) - 2.0 * q * xbar * cp_sum(x)
    if u is not None:
        objective = objective + r * sum_squares(u)
    return PlayerProblem(cp.Problem(cp.Minimize(objective), cons), x0, x, u)


def compile_problem(pp: PlayerProblem) -> tuple[QPData, int, int | None]:
    """Compile once for Clarabel; return the QP data and the first columns of ``x`` and ``u``.

    Raises
    ------
    RuntimeError
        If the problem compiles to cones other than zero/nonnegative, or the
        parameter tensor does not reproduce cvxpy's own ``b``.

    """
    import cvxpy as cp
    from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

    pp.x0.value = np.zeros(pp.x0.size)
    data, _, _ = pp.problem.get_problem_data(cp.CLARABEL)
    dims = data["dims"]
    if dims.soc or dims.psd or dims.exp or dims.p3d:
        raise RuntimeError("player MPC compiled to cones other than zero/nonnegative")
    param = data["param_prob"]
    b0, Bx = _affine_rhs(param, pp.x0)
    if not np.allclose(b0, np.asarray(data["b"], dtype=float), rtol=0.0, atol=1e-12):
        raise RuntimeError("cvxpy parameter tensor does not reproduce b(0)")
    cols = param.var_id_to_col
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
    u_col = int(cols[pp.u.id]) if pp.u is not None else None
    return qp, int(cols[pp.x.id]), u_col


def solve_with_cvxpy(
    pp: PlayerProblem, x0: FloatArray, settings: dict[str, Any]
) -> tuple[FloatArray, FloatArray] | str:
    """Solve through ``cvxpy.Problem.solve`` (the reference route of tests and benchmarks).

    Returns
    -------
    tuple or str
        The planned states and flows, or cvxpy's status if it is not optimal.

    """
    import cvxpy as cp

    pp.x0.value = np.asarray(x0, dtype=float)
    pp.problem.solve(solver=cp.CLARABEL, **settings)  # type: ignore[no-untyped-call]
    if pp.problem.status != cp.OPTIMAL:
        return str(pp.problem.status)
    u = pp.u.value if pp.u is not None else np.zeros((0, pp.x.shape[1] - 1))
    return np.asarray(pp.x.value), np.asarray(u)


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
