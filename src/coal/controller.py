"""The coalitional controller: players bargain, then apply their first moves (Sec. III-V).

One call of :meth:`CoalitionalController.make_step` is one step ``k`` of the
paper's algorithm:

1. coalitions whose last merger is ``coalition_lifetime`` steps old dissolve;
2. at a bargaining instant (``k % bargaining_period == 0``) the players are
   paired; each pair solves its three MPCs (``P1``, ``P2``, ``P1 u P2``) and
   decides by the scheme's criterion (COO or CIR);
3. every player that has no solution yet solves its own MPC;
4. the first move of every player's plan is returned.

The plan a pair computed while bargaining is the plan it applies, so no QP is
solved twice in a step. CEN is the same controller with one player holding
every node, DEC with one player per node; neither bargains.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coal.bank import ControllerBank
from coal.bargaining import (
    CRITERIA,
    BargainingEvent,
    Criterion,
    PairingRule,
    chi_merger,
    chi_standing,
    pair_players,
)
from coal.coalitions import (
    Coalition,
    Structure,
    dissolve_expired,
    merge,
    singletons,
    validate_structure,
)
from coal.config import Config, ConfigError
from coal.mpc import SolverError
from coal.network import FlowNetwork
from coal.scheme import Scheme

__all__ = ["CoalitionalController", "ControlStep"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ControlStep:
    """What the controller decided at one step.

    Attributes
    ----------
    u
        Every flow of the network, as applied (the players' first moves).
    structure
        The players that acted at this step, after bargaining.
    events
        This step's bargaining events, in order.
    chi_paid
        Cooperation cost paid at this step: with ``standing_chi: index`` every
        coalition pays its internal chi; with ``zero`` each merger pays its
        ``chi12`` once, at the step it forms.

    """

    u: FloatArray
    structure: Structure
    events: tuple[BargainingEvent, ...]
    chi_paid: float


class CoalitionalController:
    """Coalitional MPC of one network: bargaining players and their MPCs.

    Parameters
    ----------
    network
        The plant.
    config
        The experiment's parameters.
    scheme
        CEN, DEC, COO(a|b) or CIR(a|b).
    bank
        Compiled player MPCs to use; one is built for ``network`` and
        ``config`` if not given. It must match ``config``'s MPC parameters.
    initial_structure
        Players at step 0 for COO/CIR (default: singletons).
    pairing
        A pairing rule to use instead of ``config.pairing``'s.
    criterion
        A bargaining criterion to use instead of the scheme's (COO or CIR).
    solver_settings
        Clarabel setting overrides, when the bank is built here.

    """

    def __init__(
        self,
        network: FlowNetwork,
        config: Config,
        scheme: Scheme,
        *,
        bank: ControllerBank | None = None,
        initial_structure: Structure | None = None,
        pairing: PairingRule | None = None,
        criterion: Criterion | None = None,
        solver_settings: Mapping[str, Any] | None = None,
    ) -> None:
        if bank is None:
            bank = ControllerBank(network, config, solver_settings)
        elif not bank.compatible(config, solver_settings):
            raise ValueError("bank was built for other plant or MPC parameters than config")
        self.network, self.config, self.scheme, self.bank = network, config, scheme, bank
        M = network.n_nodes
        if scheme.rule == "cen":
            structure: Structure = (Coalition(frozenset(range(M))),)
        elif initial_structure is not None and scheme.coalitional:
            structure = tuple(initial_structure)
            try:
                validate_structure(structure, M, network.links)
            except ValueError as exc:
                raise ConfigError(f"initial_structure is not valid: {exc}") from None
        else:
            structure = singletons(M)
        self.structure: Structure = structure
        self.pairing: PairingRule | str = pairing if pairing is not None else config.pairing
        if criterion is None and scheme.coalitional:
            criterion = CRITERIA[scheme.rule]
        self.criterion = criterion
        self._rng = np.random.default_rng(config.seed)

    def make_step(self, x: FloatArray, k: int) -> ControlStep:
        """Run step ``k`` from the plant state ``x`` and return the flows to apply.

        Raises
        ------
        SolverError
            If any QP is not solved to optimality, naming the scheme, step and player.

        """
        c, bank = self.config, self.bank
        bank.begin_step(k)
        events: list[BargainingEvent] = []
        try:
            if self.scheme.coalitional:
                self.structure = dissolve_expired(self.structure, k, c.coalition_lifetime)
                if k % c.bargaining_period == 0:
                    self._bargain(x, k, events)
            u = np.zeros(self.network.n_flows)
            for p in self.structure:
                sol = bank.solve(p.key, x)
                u[sol.flows] = sol.first_move
        except SolverError as exc:
            raise SolverError(exc.nodes, exc.status, step=k, scheme=self.scheme.label) from None
        return ControlStep(u, self.structure, tuple(events), self._chi_paid(events))

    def _bargain(self, x: FloatArray, k: int, events: list[BargainingEvent]) -> None:
        """Pair the players, let each pair bargain, and update the structure."""
        c, cost, bank = self.config, self.scheme.cost, self.bank
        assert cost is not None and self.criterion is not None  # coalitional schemes only
        pairs = pair_players(
            self.structure, self.network.links, self.pairing, rng=self._rng, x=x,
            setpoint=c.setpoint,
        )  # fmt: skip
        for p1, p2, link in pairs:
            sol1, sol2 = bank.solve(p1.key, x), bank.solve(p2.key, x)
            sol12 = bank.solve(tuple(sorted(p1.nodes | p2.nodes)), x)
            event = self.criterion(
                k, p1, p2, link, sol1, sol2, sol12,
                chi_standing(cost, p1, c.standing_chi),
                chi_standing(cost, p2, c.standing_chi),
                chi_merger(cost, p1, p2),
            )  # fmt: skip
            events.append(event)
            if event.merged:
                self.structure = merge(self.structure, p1, p2, link, k)

    def _chi_paid(self, events: list[BargainingEvent]) -> float:
        cost = self.scheme.cost
        if cost is None:
            return 0.0
        if self.config.standing_chi == "index":
            return float(sum(chi_standing(cost, p, "index") for p in self.structure))
        return float(sum(e.chi12 for e in events if e.merged))
