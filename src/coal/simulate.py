"""The closed loop: plant, controller, record (Sec. V).

:func:`simulate` runs one scheme on one network for ``config.steps`` steps::

    for k in range(T):
        step = controller.make_step(x, k)    # bargaining and the players' MPCs
        record(x, step)                      # eq. (16) stage cost, structure, chi paid
        x = network.step(x, step.u)          # eq. (15)

and returns a :class:`~coal.results.SimulationResult`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from coal._version import __version__
from coal.bank import ControllerBank
from coal.bargaining import BargainingEvent, Criterion, PairingRule
from coal.coalitions import Structure
from coal.config import Config
from coal.controller import CoalitionalController
from coal.network import FlowNetwork, network_from_config
from coal.results import SimulationResult
from coal.scheme import SCHEMES, Scheme

__all__ = ["SCHEMES", "ControllerBank", "network_from_config", "simulate"]

#: Config keys that describe the paper's grid; a custom network replaces them.
GRID_KEYS = Config.keys_read_by("grid")


def simulate(
    config: Config,
    scheme: Scheme | str,
    cost: str | None = None,
    *,
    network: FlowNetwork | None = None,
    initial_structure: Structure | None = None,
    pairing: PairingRule | None = None,
    criterion: Criterion | None = None,
    solver_settings: Mapping[str, Any] | None = None,
    progress: Callable[[int], None] | None = None,
    bank: ControllerBank | None = None,
) -> SimulationResult:
    """Run one closed-loop experiment.

    Parameters
    ----------
    config
        The experiment's parameters (from :func:`coal.load_config`).
    scheme
        A :class:`~coal.scheme.Scheme`, or its name: ``'coo_b'``, ``'COO(b)'``, or
        ``'coo'`` with ``cost='b'``.
    cost
        Cooperation-cost index ``'a'`` or ``'b'``, when ``scheme`` is a bare rule.
    network
        The plant (default: the paper's grid from ``config``). With a custom
        network, the result records ``grid_size``, ``input_max`` and
        ``source_max`` as ``None``: the network's own bounds apply.
    initial_structure
        Players at step 0 for COO/CIR (default: singletons), e.g. the grand coalition.
    pairing, criterion
        A pairing rule or bargaining criterion to use instead of the configured
        ones (see :mod:`coal.bargaining`).
    solver_settings
        Clarabel setting overrides (e.g. ``{'max_iter': 1}`` to force a fault); given
        any, every player is solved by Clarabel, where they apply.
    progress
        Called with the step index after each step.
    bank
        Compiled controllers to reuse, e.g. across pairing seeds. It must have
        been built for the same plant and MPC parameters as ``config``.

    Returns
    -------
    SimulationResult
        States, inputs, costs, coalition structure, bargaining events and the network.

    Raises
    ------
    SolverError
        If any QP is not solved to optimality; the message names the scheme,
        the step and the player.

    """
    if not isinstance(config, Config):
        raise TypeError(
            f"config must be a coal.Config, got {type(config).__name__}: build it with "
            "coal.load_config(overrides=...), e.g. load_config(overrides={'horizon': 12})"
        )
    scheme = Scheme.parse(scheme) if cost is None else Scheme.of(str(scheme), cost)
    recorded = config.to_dict()
    if bank is not None and network is None:
        network = bank.network
    if network is None:
        network = network_from_config(config)
    elif config.grid_size is None or network != network_from_config(config):
        recorded.update(dict.fromkeys(GRID_KEYS))
    if bank is not None and bank.network != network:
        raise ValueError("bank was built for another network than the one given")
    controller = CoalitionalController(
        network, config, scheme, bank=bank, initial_structure=initial_structure,
        pairing=pairing, criterion=criterion, solver_settings=solver_settings,
    )  # fmt: skip
    bank = controller.bank
    solves0, compiled0, rejected0 = bank.n_solves, bank.n_compilations, bank.polish_rejected
    players0 = bank.n_players
    bank.max_solves_per_step = 0

    M, T, c = network.n_nodes, config.steps, config
    x = np.full(M, c.initial_state, dtype=float)
    states = np.empty((T + 1, M))
    states[0] = x
    inputs = np.zeros((T, network.n_flows))
    stage = np.zeros((T, M))
    coop = np.zeros(T)
    players = np.zeros((T, M), dtype=np.int64)
    links: list[list[tuple[int, int]]] = []
    events: list[BargainingEvent] = []

    for k in range(T):
        step = controller.make_step(x, k)
        u = step.u
        # eq. (16): stage cost of the true trajectory, per node (its state and its own flows)
        stage[k] = c.state_weight * (x - c.setpoint) ** 2 + np.bincount(
            network.owner, weights=c.input_weight * u**2, minlength=M
        )
        coop[k] = step.chi_paid
        events.extend(step.events)
        for p in step.structure:
            players[k, list(p.nodes)] = min(p.nodes)
        links.append(sorted(link for p in step.structure for link in p.links))
        inputs[k] = u
        x = network.step(x, u)
        states[k + 1] = x
        if progress is not None:
            progress(k)

    accumulated = float(stage.sum())
    return SimulationResult(
        scheme=scheme,
        config=recorded,
        network=network,
        states=states,
        inputs=inputs,
        flow_labels=[f.label() for f in network.flows],
        stage_cost=stage,
        coop_cost=coop,
        players=players,
        links=links,
        events=events,
        accumulated_cost=accumulated,
        accumulated_cost_with_chi=accumulated + float(coop.sum()),
        solver={
            "qp_solves": bank.n_solves - solves0,
            "compilations": bank.n_compilations - compiled0,
            "players": bank.n_players - players0,
            "max_qp_solves_per_step": bank.max_solves_per_step,
            "polish_rejected": bank.polish_rejected - rejected0,
        },
        version=__version__,
    )
