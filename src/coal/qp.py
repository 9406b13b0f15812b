"""A player's QP as a cvxpy problem, and its compilation to conic data.

This is the only module that touches cvxpy. The problem of eq. (3)-(4) (a
single agent) or eq. (9)-(11) (a coalition) is built once as a DPP problem in
the player's initial state and compiled once, by a single
``get_problem_data`` call; the affine map ``x0 -> b`` is read off cvxpy's
parameter tensor, so that every later solve only updates ``b``.

cvxpy is imported on first use (it takes seconds), so code that only reads
results never pays for it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

if TYPE_CHECKING:  # cvxpy is imported on first use: it costs seconds, readers of results skip it
    import cvxpy as cp

__all__ = ["PlayerProblem", "QPData", "build_problem", "compile_problem", "solve_with_cvxpy"]

FloatArray = NDArray[np.float64]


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
