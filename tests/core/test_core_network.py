"""The plant: the paper's G x G storage grid and the integrator dynamics, eq. (15)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from coal.network import Flow, FlowNetwork, grid_network


def _rc(i: int, G: int) -> tuple[int, int]:
    return divmod(i, G)


@pytest.mark.parametrize("G", [2, 3, 4, 5, 7])
def test_grid_counts_and_row_major_numbering(G: int) -> None:
    net = grid_network(G)
    assert net.n_nodes == G * G
    assert net.n_flows == 4 * G * (G - 1) + 2  # two per link, plus pump and sink
    assert len(net.links) == 2 * G * (G - 1)
    # Links are exactly the up/down/left/right neighbours of the row-major numbering.
    expected = set()
    for r in range(G):
        for c in range(G):
            i = r * G + c
            if c + 1 < G:
                expected.add((i, i + 1))
            if r + 1 < G:
                expected.add((i, i + G))
    assert set(net.links) == expected
    rc = [_rc(i, G) for i in range(G * G)]
    assert net.positions == tuple((float(c), -float(r)) for r, c in rc)


@pytest.mark.parametrize("G", [2, 3, 4])
def test_each_node_owns_its_outflows_only(G: int) -> None:
    net = grid_network(G)
    last = G * G - 1
    for i in range(G * G):
        owned = [net.flows[k] for k in net.flows_of({i})]
        # Sec. V: node i manipulates its outflows u_ji, j in N_i (plus pump / sink).
        to_neighbours = sorted(f.dst for f in owned if f.src == i and f.dst is not None)
        assert to_neighbours == sorted(net.neighbours[i])
        assert all(f.owner == i for f in owned)
        assert any(f.src is None for f in owned) == (i == 0)  # pump: top-left only
        assert any(f.dst is None for f in owned) == (i == last)  # sink: bottom-right only
        assert len(owned) == len(net.neighbours[i]) + (i == 0) + (i == last)


@pytest.mark.parametrize("G", [2, 3, 5])
def test_bounds(G: int) -> None:
    net = grid_network(G, input_max=0.3, source_max=0.1)
    for f in net.flows:
        assert f.upper == (0.1 if f.src is None else 0.3)
    assert np.all(np.isinf(grid_network(G).upper))


@given(
    G=st.integers(2, 5),
    Ts=st.floats(0.01, 10.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_step_is_eq_15(G: int, Ts: float, seed: int) -> None:
    """x_i(k+1) = x_i(k) + Ts (sum of inflows - sum of outflows), written out per node."""
    net = grid_network(G, sampling_time=Ts)
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, net.n_nodes)
    u = rng.uniform(0, 1, net.n_flows)
    expected = x.copy()
    for k, f in enumerate(net.flows):
        if f.dst is not None:
            expected[f.dst] += Ts * u[k]
        if f.src is not None:
            expected[f.src] -= Ts * u[k]
    np.testing.assert_allclose(net.step(x, u), expected, rtol=0, atol=1e-12)
    # Mass balance: the total changes only by pump minus sink.
    pump = next(k for k, f in enumerate(net.flows) if f.src is None)
    sink = next(k for k, f in enumerate(net.flows) if f.dst is None)
    assert net.step(x, u).sum() - x.sum() == pytest.approx(Ts * (u[pump] - u[sink]), abs=1e-11)


def test_B_entries_are_plus_minus_Ts() -> None:
    net = grid_network(3, sampling_time=0.5)
    for k, f in enumerate(net.flows):
        col = net.B[:, k]
        nz = {int(i): float(v) for i, v in zip(np.flatnonzero(col), col[col != 0], strict=True)}
        want = {}
        if f.dst is not None:
            want[f.dst] = 0.5
        if f.src is not None:
            want[f.src] = -0.5
        assert nz == want, f.label()
    np.testing.assert_array_equal(net.A, np.eye(9))


@pytest.mark.parametrize("bad", [0, 1, -3, 2.5, "4", None])
def test_grid_size_must_be_integer_at_least_2(bad: object) -> None:
    with pytest.raises(ValueError, match="grid_size"):
        grid_network(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("Ts", [0.0, -1.0, float("nan")])
def test_sampling_time_must_be_positive(Ts: float) -> None:
    with pytest.raises(ValueError, match="sampling_time"):
        grid_network(3, sampling_time=Ts)


def test_flow_network_refuses_inconsistent_flows() -> None:
    with pytest.raises(ValueError, match="owned by"):  # an inflow manipulated by the receiver
        FlowNetwork(2, (Flow(owner=1, src=0, dst=1),), ((0, 1),), 1.0)
    with pytest.raises(ValueError, match="outside"):
        FlowNetwork(2, (Flow(owner=0, src=0, dst=5),), ((0, 1),), 1.0)
    with pytest.raises(ValueError, match="upper bound"):
        FlowNetwork(2, (Flow(owner=0, src=0, dst=1, upper=0.0),), ((0, 1),), 1.0)
    with pytest.raises(ValueError, match="link"):
        FlowNetwork(2, (), ((1, 0),), 1.0)
