"""Networks beyond the paper's grid: construction, validation, closed loop, files, plots."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from coal import (
    Coalition,
    FlowNetwork,
    NetworkError,
    SimulationResult,
    load_config,
    load_network,
    register_pairing,
    simulate,
)
from coal.bargaining import PAIRINGS, PairingContext
from coal.cli import main as cli
from coal.coalitions import spanning_tree
from coal.network import Flow, grid_network

#: Short runs on small networks: a second or two each.
FAST = {"horizon": 5, "steps": 12, "coalition_lifetime": 4, "state_weight": 30.0}


def line(n: int = 5) -> FlowNetwork:
    """A 1 x n line, source at node 0, sink at the last node."""
    return FlowNetwork.from_links(
        n, [(i, i + 1) for i in range(n - 1)], sources=[(0, 0.2)], sinks=[(n - 1, None)]
    )


def rectangle(rows: int = 3, cols: int = 5) -> FlowNetwork:
    """A rows x cols grid (not square), source top-left, sink bottom-right."""
    links = [(r * cols + c, r * cols + c + 1) for r in range(rows) for c in range(cols - 1)]
    links += [(r * cols + c, (r + 1) * cols + c) for r in range(rows - 1) for c in range(cols)]
    return FlowNetwork.from_links(
        rows * cols,
        links,
        sources=[(0, None)],
        sinks=[(rows * cols - 1, None)],
        positions=[(c, -r) for r in range(rows) for c in range(cols)],
    )


def two_sources() -> FlowNetwork:
    """The 3 x 3 grid with a second source at the bottom-left node."""
    g = grid_network(3)
    return FlowNetwork.from_links(
        9, g.links, sources=[(0, 0.3), (6, 0.1)], sinks=[(8, None)], positions=g.positions
    )


NETWORKS = {"line": line, "rectangle": rectangle, "two_sources": two_sources}


@pytest.fixture(scope="module", params=sorted(NETWORKS))
def network(request: pytest.FixtureRequest) -> FlowNetwork:
    return NETWORKS[request.param]()


# ------------------------------------------------------------------ construction


def test_edge_list_builds_both_directions_and_terminals() -> None:
    net = line(4)
    internal = [(f.src, f.dst) for f in net.flows if f.src is not None and f.dst is not None]
    assert sorted(internal) == [(0, 1), (1, 0), (1, 2), (2, 1), (2, 3), (3, 2)]
    assert net.sources == (0,) and net.sinks == (3,)
    assert all(f.owner == f.src for f in net.flows if f.src is not None)
    np.testing.assert_array_equal(net.hop_distance, [0, 1, 2, 3])


def test_grid_is_built_by_the_same_constructor() -> None:
    g = grid_network(4)
    again = FlowNetwork.from_links(16, g.links, sources=[(0, None)], sinks=[(15, None)])
    assert sorted((f.src, f.dst) for f in g.flows if f.src is not None and f.dst is not None) == (
        sorted((f.src, f.dst) for f in again.flows if f.src is not None and f.dst is not None)
    )
    np.testing.assert_array_equal(g.hop_distance, [r + c for r in range(4) for c in range(4)])


def test_hop_distance_uses_the_nearest_source() -> None:
    np.testing.assert_array_equal(two_sources().hop_distance, [0, 1, 2, 1, 2, 3, 0, 1, 2])


def test_network_round_trips_through_its_dict() -> None:
    for make in NETWORKS.values():
        net = make()
        assert FlowNetwork.from_dict(json.loads(json.dumps(net.to_dict()))) == net


@pytest.mark.parametrize(
    ("build", "match"),
    [
        # a flow 0 -> 2 between nodes that share no link
        (
            lambda: FlowNetwork(
                3,
                (Flow(0, None, 0), Flow(0, 0, 1), Flow(1, 1, 2), Flow(0, 0, 2)),
                ((0, 1), (1, 2)),
                1.0,
            ),
            r"u\(0->2\) joins nodes 0 and 2, which share no link",
        ),
        # node 3 has no flow
        (
            lambda: FlowNetwork.from_links(4, [(0, 1), (1, 2)], sources=[(0, None)]),
            "node 3 has no flow",
        ),
        # nodes 2 and 3 form a component without a source
        (
            lambda: FlowNetwork.from_links(
                4, [(0, 1), (2, 3)], sources=[(0, None)], sinks=[(3, None)]
            ),
            "node 2 cannot be reached from a source",
        ),
        (lambda: FlowNetwork.from_links(2, [(0, 1)], sources=[]), "no source"),
        (lambda: FlowNetwork.from_links(2, [(0, 1), (1, 0)], sources=[(0, None)]), "twice"),
        (lambda: FlowNetwork.from_links(2, [(0, 0)], sources=[(0, None)]), "to itself"),
    ],
)
def test_bad_network_is_refused_naming_the_culprit(build: object, match: str) -> None:
    with pytest.raises(NetworkError, match=match):
        build()  # type: ignore[operator]


# ------------------------------------------------------------------ closed loop


def _mass_balance(r: SimulationResult) -> None:
    """Sum x changes by Ts * (inflows - outflows) every step: internal flows cancel."""
    net = r.network
    ext_in = np.array([f.src is None for f in net.flows])
    ext_out = np.array([f.dst is None for f in net.flows])
    inflow = r.inputs[:, ext_in].sum(axis=1) - r.inputs[:, ext_out].sum(axis=1)
    np.testing.assert_allclose(
        np.diff(r.states.sum(axis=1)), net.sampling_time * inflow, rtol=0, atol=1e-12
    )


@pytest.mark.parametrize("scheme", ["cen", "dec", "coo_a", "coo_b", "cir_b"])
def test_any_network_runs_and_conserves_mass(network: FlowNetwork, scheme: str) -> None:
    config = load_config(overrides=FAST)
    r = simulate(config, scheme, network=network)
    assert r.states.shape == (config.steps + 1, network.n_nodes)
    _mass_balance(r)
    assert np.all(r.inputs >= 0) and np.all(r.inputs <= network.upper + 1e-12)
    # the result describes its own topology, not the config's grid
    assert r.network == network and r.config["grid_size"] is None


def test_grand_coalition_equals_cen(network: FlowNetwork) -> None:
    config = load_config(overrides={**FAST, "coalition_lifetime": 100})
    M = network.n_nodes
    grand = Coalition(frozenset(range(M)), links=spanning_tree(range(M), network.links))
    coo = simulate(config, "coo_b", network=network, initial_structure=(grand,))
    cen = simulate(config, "cen", network=network)
    np.testing.assert_allclose(coo.states, cen.states, rtol=0, atol=1e-12)
    assert coo.accumulated_cost == pytest.approx(cen.accumulated_cost, rel=1e-12)


def test_dec_on_a_line_reaches_the_setpoint_only_at_the_source() -> None:
    config = load_config(overrides={**FAST, "steps": 20})
    r = simulate(config, "dec", network=line(5))
    err = np.abs(r.states[-1] - config.setpoint)
    assert err[0] < 1e-9
    # every other node only owns outflows, so it can never raise its own level
    np.testing.assert_array_equal(r.states[:, 1:], config.initial_state)


def test_custom_network_result_round_trips_through_json(tmp_path: Path) -> None:
    config = load_config(overrides=FAST)
    r = simulate(config, "coo_b", network=two_sources())
    r.to_json(tmp_path / "r.json")
    back = SimulationResult.from_json(tmp_path / "r.json")
    assert back.network == r.network and back.scheme == r.scheme
    np.testing.assert_array_equal(back.states, r.states)
    raw = json.loads((tmp_path / "r.json").read_text())
    assert raw["format_version"] == 2
    assert {"nodes", "flows", "links", "sources", "sinks", "positions"} <= set(raw["network"])


def test_a_registered_pairing_rule_runs_without_changing_simulate() -> None:
    seen: list[int] = []

    @register_pairing("reverse-test")
    def reverse(
        structure: Sequence[Coalition],
        candidates: Sequence[tuple[int, int, tuple[int, int]]],
        context: PairingContext,
    ) -> Sequence[int]:
        seen.append(len(candidates))
        return list(reversed(range(len(candidates))))

    try:
        config = load_config(overrides={**FAST, "pairing": "sequential"})
        net = line(5)
        r = simulate(config, "coo_b", network=net, pairing=reverse)
        assert seen and r.events
        # the first pair considered is the one over the last link of the line
        assert r.events[0].link == net.links[-1]
        seq = simulate(config, "coo_b", network=net)
        assert seq.events[0].link == net.links[0]
    finally:
        del PAIRINGS["reverse-test"]


# ------------------------------------------------------------------ network files and CLI


def _write(tmp_path: Path, data: object, name: str = "net.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


RING = {
    "nodes": 6,
    "links": [[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0]],
    "sources": [{"node": 0, "max": 0.2}, {"node": 3, "max": None}],
    "sinks": [{"node": 4, "max": None}],
}


def test_cli_runs_a_network_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    net_file = _write(tmp_path, RING)
    out = tmp_path / "r.json"
    code = cli(
        ["run", "--scheme", "coo", "--cost", "b", "--network", str(net_file),
         "--set", "horizon=5", "--set", "steps=8", "--no-progress", "--out", str(out)]
    )  # fmt: skip
    assert code == 0, capsys.readouterr().err
    r = SimulationResult.from_json(out)
    assert r.network == load_network(net_file)
    assert r.network.sources == (0, 3) and r.config["grid_size"] is None


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({**RING, "links": [[0, 1], [1, 2]]}, "node 5 has no flow"),
        (
            {**RING, "links": [[0, 1], [2, 3], [3, 4], [4, 5]], "sources": [{"node": 0}]},
            "node 2 cannot be reached",
        ),
        ({**RING, "nodes": 0}, "nodes = 0 is not allowed"),
        ({**RING, "sources": [{"node": 9, "max": None}]}, "node 9 is outside"),
        ({**RING, "sources": [{"node": 0, "max": -0.12}]}, "sources[0].max = -0.12 is not allowed"),
        ({**RING, "sources": [{"node": 0, "max": 0}]}, "sources[0].max = 0 is not allowed"),
        ({**RING, "sources": [{"node": 0, "max": float("nan")}]}, "sources[0].max = nan"),
        ({**RING, "sinks": [{"node": 4, "max": float("inf")}]}, "sinks[0].max = inf"),
        ({**RING, "sinks": [{"node": 4, "max": "abc"}]}, "sinks[0].max = 'abc' is not allowed"),
        ({**RING, "sources": [{"node": 0.5}]}, "sources[0].node = 0.5 is not allowed"),
        ({**RING, "sources": [{"node": 0, "flow": 1}]}, "sources[0] has unknown key 'flow'"),
        ({**RING, "sources": []}, "sources = [] is not allowed: water must enter somewhere"),
        (
            {**RING, "sources": [{"node": 0, "max": 0.1}, {"node": 0, "max": 0.2}]},
            "node 0 has two sources",
        ),
        ({**RING, "colour": "red"}, "unknown key 'colour'"),
        ({k: v for k, v in RING.items() if k != "links"}, "key 'links' is missing"),
        ({**RING, "positions": [[0, 0]]}, "positions has 1 entries"),
        ([1, 2], "must be a mapping"),
    ],
)
def test_cli_refuses_a_bad_network_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], data: object, match: str
) -> None:
    net_file = _write(tmp_path, data)
    out = tmp_path / "r.json"
    code = cli(["run", "--scheme", "dec", "--network", str(net_file), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and match in err and str(net_file) in err
    assert "Traceback" not in err and not out.exists()


def test_network_file_that_is_not_yaml_is_refused_in_one_line_naming_the_file(
    tmp_path: Path,
) -> None:
    bad = tmp_path / "net.yaml"
    bad.write_bytes(b"nodes: [1, 2\n")
    with pytest.raises(NetworkError, match="cannot be read: invalid YAML at line") as info:
        load_network(bad)
    message = str(info.value)
    assert str(bad) in message and "\n" not in message and "unicode string" not in message


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sources": [(0, "abc")]}, r"sources\[0\]\.max = 'abc' is not allowed"),
        ({"sources": [(0, -1.0)]}, r"sources\[0\]\.max = -1\.0 is not allowed"),
        ({"sources": [(0, math.nan)]}, r"sources\[0\]\.max = nan is not allowed"),
        ({"sources": [(9, None)]}, r"sources\[0\] node 9 is outside 0\.\.2"),
        ({"sources": [(0, None)], "sinks": [(2, None), (2, 1.0)]}, "node 2 has two sinks"),
        ({"sources": [(0, None)], "sinks": [("x", None)]}, r"sinks\[0\] node 'x'"),
        ({"sources": [0]}, r"sources\[0\] = 0 is not allowed: a pair \(node, max\)"),
        ({"n_nodes": "6", "sources": [(0, None)]}, "n_nodes = '6' is not allowed"),
        ({"sources": [(0, None)], "links": [(0, 7)]}, r"links\[0\] node 7 is outside"),
        ({"sources": [(0, None)], "input_max": "big"}, "input_max = 'big' is not allowed"),
        ({"sources": [(0, None)], "positions": [(0, "a")] * 3}, r"positions\[0\]\[1\]"),
    ],
)
def test_from_links_refuses_bad_arguments_naming_them(kwargs: dict[str, Any], match: str) -> None:
    args: dict[str, Any] = {"n_nodes": 3, "links": [(0, 1), (1, 2)], **kwargs}
    with pytest.raises(NetworkError, match=match) as info:
        FlowNetwork.from_links(**args)
    assert "Flow(" not in str(info.value)  # the house style, not a dataclass repr


def test_a_flow_outside_the_network_is_named_by_its_label() -> None:
    with pytest.raises(NetworkError, match=r"flow u\(src->9\) \(owner 9\) refers to a node"):
        FlowNetwork(2, (Flow(9, None, 9), Flow(0, 0, 1), Flow(1, 1, 0)), ((0, 1),), 1.0)


def test_one_source_per_node_and_distinct_nodes_are_fine() -> None:
    net = FlowNetwork.from_links(3, [(0, 1), (1, 2)], sources=[(0, 0.1), (2, None)])
    assert net.sources == (0, 2)


# ------------------------------------------------------------------ plots


def test_plots_work_on_networks_that_are_not_grids(network: FlowNetwork, tmp_path: Path) -> None:
    from coal.study.figures import plot_coalitions, plot_states, save_figure

    config = load_config(overrides=FAST)
    runs = [simulate(config, s, network=network) for s in ("cen", "dec", "coo_b")]
    fig = plot_states(runs)
    assert len(fig.axes) == 4  # three panels and the colour bar
    save_figure(fig, tmp_path / "s.png", tmp_path / "s.pdf")
    fig = plot_coalitions(runs[2], [0, 5, 11])
    snapshot = fig.axes[0]
    drawn = np.concatenate([c.get_offsets() for c in snapshot.collections])
    # every node is drawn at its layout position (plus one marker per source and sink)
    assert len(drawn) == network.n_nodes + len(network.sources) + len(network.sinks)
    for xy in network.layout:
        assert np.any(np.all(np.isclose(drawn, xy), axis=1))
    save_figure(fig, tmp_path / "c.png", tmp_path / "c.pdf")
    assert (tmp_path / "c.png").stat().st_size > 0


def test_layout_without_positions_is_by_hop_distance() -> None:
    net = FlowNetwork.from_links(4, [(0, 1), (0, 2), (1, 3)], sources=[(0, None)])
    np.testing.assert_array_equal(net.layout[:, 0], net.hop_distance)
    assert len({tuple(p) for p in net.layout}) == 4  # no two nodes on one spot


# ------------------------------------------------------------------ the file's schema

STRUCTURAL = [
    (RING, True),
    ({**RING, "sinks": [], "positions": [[0, 0]] * 6, "a": [1.0] * 6, "input_max": 0.5}, True),
    ({**RING, "nodes": 0}, False),
    ({**RING, "nodes": 2.5}, False),
    ({**RING, "links": [[0, 1, 2]]}, False),
    ({**RING, "links": [[0, "a"]]}, False),
    ({**RING, "sources": []}, False),
    ({**RING, "sources": [{"node": 0, "max": 0}]}, False),
    ({**RING, "sources": [{"node": 0, "flow": 1}]}, False),
    ({**RING, "sinks": [{"max": 1}]}, False),
    ({**RING, "input_max": -1}, False),
    ({**RING, "sampling_time": 0}, False),
    ({**RING, "colour": "red"}, False),
    ({k: v for k, v in RING.items() if k != "sources"}, False),
    ([1, 2], False),
]


@pytest.mark.parametrize(("data", "valid"), STRUCTURAL)
def test_network_schema_and_loader_agree(tmp_path: Path, data: object, valid: bool) -> None:
    import jsonschema

    from coal.network import network_from_mapping

    schema = yaml.safe_load(
        (Path(__file__).parents[2] / "src/coal/config/network.schema.yaml").read_text()
    )
    jsonschema.Draft202012Validator.check_schema(schema)
    assert jsonschema.Draft202012Validator(schema).is_valid(data) is valid
    if valid:
        network_from_mapping(data)
    else:
        with pytest.raises(NetworkError):
            network_from_mapping(data)


def test_the_example_network_file_loads_and_runs() -> None:
    net = load_network(Path(__file__).parents[2] / "config/networks/two_sources.yaml")
    assert net.sources == (0, 5) and net.sinks == (4,)
    r = simulate(load_config(overrides=FAST), "coo_b", network=net)
    _mass_balance(r)


def test_a_format_1_result_still_loads_onto_the_grid() -> None:
    config = load_config(overrides={**FAST, "grid_size": 3})
    r = simulate(config, "coo_b")
    d = r.to_dict()
    d["format_version"] = 1
    del d["network"]
    old = SimulationResult.from_dict(d)
    assert old.network == r.network == grid_network(3, 1.0, None, config.source_max)
    np.testing.assert_array_equal(old.states, r.states)


def test_sources_and_sinks_are_drawn_by_their_own_node_with_a_legend() -> None:
    """On a ring, each marker is nearer its own node than any other (not a fixed offset)."""
    from coal.study.figures import TERMINAL_OFFSET, plot_coalitions, terminal_positions

    n = 8
    ring = [(2 * np.cos(2 * np.pi * i / n), 2 * np.sin(2 * np.pi * i / n)) for i in range(n)]
    net = FlowNetwork.from_links(
        n, [(i, (i + 1) % n) for i in range(n)], sources=[(0, None), (3, 0.2)],
        sinks=[(5, None), (0, None)], positions=ring,
    )  # fmt: skip
    where = terminal_positions(net)
    for kind, nodes in (("source", net.sources), ("sink", net.sinks)):
        for xy, node in zip(where[kind], nodes, strict=True):
            d = np.hypot(*(net.layout - xy).T)
            assert d.argmin() == node and np.isclose(d[node], TERMINAL_OFFSET), (kind, node)
            # outside the ring, or (node 0's sink, beside its source) off the source's marker
            assert np.hypot(*xy) > 2 or kind == "sink"
    assert not np.allclose(where["source"][0], where["sink"][1])  # node 0 has both
    # the paper's grid keeps its corners: the source up-left of node 0, the sink down-right
    grid = grid_network(4)
    g = terminal_positions(grid)
    np.testing.assert_allclose(
        g["source"][0], grid.layout[0] + TERMINAL_OFFSET * np.array([-1, 1]) / np.sqrt(2)
    )
    np.testing.assert_allclose(
        g["sink"][0], grid.layout[15] + TERMINAL_OFFSET * np.array([1, -1]) / np.sqrt(2)
    )

    r = simulate(load_config(overrides=FAST), "coo_b", network=net)
    fig = plot_coalitions(r, [0, 3])
    snapshot = fig.axes[0]
    markers = [
        c.get_paths()[0].vertices.round(3).tobytes()
        for c in snapshot.collections
        if len(c.get_offsets()) and not any(np.allclose(c.get_offsets()[0], p) for p in net.layout)
    ]
    assert len(markers) == 2 and len(set(markers)) == 2  # sources, sinks: two shapes
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["source (inflow)", "sink (outflow)"]
