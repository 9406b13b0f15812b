"""The two QP backends: the direct numpy builder against the cvxpy reference formulation.

``qp_backend: direct`` (:func:`coal.qp.build_qp`) must give the QP data cvxpy
compiles (``qp_backend: cvxpy``) to 1e-14 - the same variables, rows, signs and
weights - and therefore the same plans, on the grid and on a custom network with
bounds, for players of 1, 2, 4 and 16 nodes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from coal import load_config, simulate
from coal.config import ConfigError
from coal.mpc import PlayerMPC
from coal.network import FlowNetwork, grid_network
from coal.qp import QPData

#: Agreement of the two backends' data: they write the same numbers, so rounding at most.
DATA_TOL = 1e-14

WEIGHTS: dict[str, Any] = {"state_weight": 998.4, "input_weight": 1.0, "setpoint": 0.5}


def _custom() -> FlowNetwork:
    """Five nodes, a bounded pump, a bounded and an unbounded sink, bounded links, leaky gains."""
    return FlowNetwork.from_links(
        5,
        [(0, 1), (1, 2), (2, 3), (3, 4), (1, 3)],
        sources=[(0, 0.2)],
        sinks=[(4, 0.15), (2, None)],
        input_max=0.3,
        a=[1.0, 0.95, 1.0, 0.9, 1.0],
    )


NETWORKS = {
    "grid": grid_network(4, 1.0, input_max=0.3, source_max=0.1),
    "custom": _custom(),
}
PLAYERS = {
    "grid": [(0,), (5,), (0, 1), (0, 1, 4, 5), tuple(range(16))],
    "custom": [(0,), (3,), (1, 2), (0, 1, 2, 3), (0, 1, 2, 3, 4)],
}
CASES = [(net, nodes) for net, players in PLAYERS.items() for nodes in players]


def data_gap(a: QPData, b: QPData) -> float:
    """Largest absolute difference between two QPs' data (``inf`` if their shapes differ)."""

    def shape(q: QPData) -> tuple[Any, ...]:
        return (q.n_zero, q.n_nonneg, q.A.shape, q.Bx.shape)

    if shape(a) != shape(b):
        return float("inf")
    pairs = [
        (a.P.toarray(), b.P.toarray()),
        (a.A.toarray(), b.A.toarray()),
        (a.c, b.c),
        (a.b0, b.b0),
        (a.Bx, b.Bx),
    ]
    return max(float(np.abs(x - y).max(initial=0.0)) for x, y in pairs)


def _pair(net: str, nodes: tuple[int, ...], horizon: int = 6) -> tuple[PlayerMPC, PlayerMPC]:
    kw = {**WEIGHTS, "active_set": False}
    direct = PlayerMPC(NETWORKS[net], nodes, horizon, qp_backend="direct", **kw)
    cvx = PlayerMPC(NETWORKS[net], nodes, horizon, qp_backend="cvxpy", **kw)
    return direct, cvx


@pytest.mark.parametrize(("net", "nodes"), CASES)
def test_both_backends_give_the_same_qp_data(net: str, nodes: tuple[int, ...]) -> None:
    direct, cvx = _pair(net, nodes)
    assert data_gap(direct.qp, cvx.qp) <= DATA_TOL
    d, c = direct._compiled, cvx._compiled
    assert (d.x_col, d.u_col) == (c.x_col, c.u_col)
    assert direct.structure_key != cvx.structure_key  # never shared across backends


def test_the_data_comparison_sees_a_difference() -> None:
    """The check above can fail: another weight, or another horizon, is seen."""
    direct, _ = _pair("custom", (1, 2))
    heavier = PlayerMPC(NETWORKS["custom"], (1, 2), 6, 999.4, 1.0, 0.5, active_set=False)
    assert data_gap(direct.qp, heavier.qp) == pytest.approx(2.0)
    longer = PlayerMPC(NETWORKS["custom"], (1, 2), 7, **WEIGHTS, active_set=False)
    assert data_gap(direct.qp, longer.qp) == float("inf")


@pytest.mark.parametrize(("net", "nodes"), CASES)
def test_both_backends_give_the_same_plans(net: str, nodes: tuple[int, ...]) -> None:
    """Identical data through the same Clarabel + polish route: identical plans."""
    direct, cvx = _pair(net, nodes)
    rng = np.random.default_rng(len(nodes))
    for x0 in [np.full(len(nodes), 0.25), np.full(len(nodes), 0.5), rng.uniform(0, 1, len(nodes))]:
        a, b = direct.solve(x0), cvx.solve(x0)
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=DATA_TOL)
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=DATA_TOL)
        assert a.cost == pytest.approx(b.cost, rel=1e-12)


def test_config_key_selects_the_backend_and_stays_out_of_the_record() -> None:
    base = load_config(overrides={"steps": 4})
    ref = base.replace(qp_backend="cvxpy")
    assert ref.qp_backend == "cvxpy" and base.qp_backend == "direct"
    assert "qp_backend" not in base.to_dict()  # a solver key: the physical record is unchanged
    a, b = simulate(base, "coo", "b"), simulate(ref, "coo", "b")
    assert a.config == b.config
    np.testing.assert_allclose(a.states, b.states, rtol=0, atol=1e-9)
    assert [(e.step, e.merged) for e in a.events] == [(e.step, e.merged) for e in b.events]


def test_an_unknown_backend_is_refused_in_one_line() -> None:
    with pytest.raises(ConfigError, match=r"'qp_backend' = 'osqp' is not allowed: must be one of"):
        load_config(overrides={"qp_backend": "osqp"})
    with pytest.raises(ValueError, match="qp_backend = 'osqp' is not allowed"):
        PlayerMPC(NETWORKS["grid"], (0,), 3, **WEIGHTS, qp_backend="osqp")
