"""The closed loop: players solve, bargain, apply their first moves (Sec. III-V).

One step ``k`` of a coalitional scheme:

1. coalitions whose last merger is ``coalition_lifetime`` steps old dissolve;
2. at a bargaining instant (``k % bargaining_period == 0``) the players are
   paired; each pair solves its three MPCs (``P1``, ``P2``, ``P1 u P2``) and
   decides by COO or CIR;
3. every player that has no solution yet solves its own MPC;
4. the plant applies every player's first move.

The plan a pair computed while bargaining is the plan it applies, so no QP is
solved twice in a step. CEN is one player holding every node, DEC one player
per node, neither bargains.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coal import __name__ as _pkg
from coal.bargaining import (
    COST_INDICES,
    BargainingEvent,
    bargain,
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
from coal.mpc import CompiledQP, MPCSolution, PlayerMPC, SolverError
from coal.network import FlowNetwork, grid_network
from coal.results import SimulationResult

__all__ = ["SCHEMES", "ControllerBank", "network_from_config", "simulate"]

SCHEMES: tuple[str, ...] = ("cen", "dec", "coo", "cir")
FloatArray = NDArray[np.float64]


def network_from_config(config: Config) -> FlowNetwork:
    """Return the plant of the experiment: the paper's grid with the configured bounds."""
    return grid_network(config.grid_size, config.sampling_time, config.input_max, config.source_max)


class ControllerBank:
    """Every player's MPC, built on first use and cached by node set.

    Players whose QPs are identical (same ``A_p``, ``B_p`` and bounds, e.g. two
    interior nodes, or two horizontal pairs in the same rows of the grid) share
    one cvxpy compilation and one Clarabel solver, so a distinct player costs at
    most one compilation. The bank also enforces that no QP is solved twice in
    one step: within a step, a player's solution is computed once and then reused.
    """

    def __init__(
        self,
        network: FlowNetwork,
        config: Config,
        solver_settings: Mapping[str, Any] | None = None,
    ) -> None:
        self.network, self.config = network, config
        self.solver_settings = dict(solver_settings or {})
        self.controllers: dict[tuple[int, ...], PlayerMPC] = {}
        # Compiled QPs by structure: players with identical QPs share one compilation.
        self._compiled: dict[Hashable, CompiledQP] = {}
        self._step: int | None = None
        self._memo: dict[tuple[int, ...], MPCSolution] = {}
        self.n_solves = 0
        self.max_solves_per_step = 0

    #: Config keys that change the plant or a player's QP; the rest only drive the loop.
    MPC_KEYS = (
        "grid_size",
        "sampling_time",
        "input_max",
        "source_max",
        "horizon",
        "state_weight",
        "input_weight",
        "setpoint",
        "polish",
    )

    def compatible(self, config: Config, solver_settings: Mapping[str, Any] | None = None) -> bool:
        """Whether this bank's controllers are valid for ``config``."""
        same = all(getattr(self.config, k) == getattr(config, k) for k in self.MPC_KEYS)
        return same and dict(solver_settings or {}) == self.solver_settings

    @property
    def n_compilations(self) -> int:
        """Number of cvxpy compilations so far: one per distinct QP structure, never more."""
        return len(self._compiled)

    @property
    def n_players(self) -> int:
        """Distinct players built so far; structurally identical ones share a compilation."""
        return len(self.controllers)

    def controller(self, key: tuple[int, ...]) -> PlayerMPC:
        """Return the MPC of player ``key``, building it on first use."""
        mpc = self.controllers.get(key)
        if mpc is None:
            c = self.config
            mpc = PlayerMPC(
                self.network,
                key,
                c.horizon,
                c.state_weight,
                c.input_weight,
                c.setpoint,
                polish=c.polish,
                solver_settings=self.solver_settings,
                shared=self._compiled,
            )
            self.controllers[key] = mpc
        return mpc

    def begin_step(self, step: int) -> None:
        """Start a new step: forget the previous step's solutions."""
        self._step, self._memo = step, {}

    def solve(self, key: tuple[int, ...], x: FloatArray) -> MPCSolution:
        """Player ``key``'s optimal plan from the global state ``x`` (once per step)."""
        sol = self._memo.get(key)
        if sol is None:
            sol = self.controller(key).solve(x[list(key)])
            self._memo[key] = sol
            self.n_solves += 1
            self.max_solves_per_step = max(self.max_solves_per_step, len(self._memo))
        return sol

    @property
    def polish_rejected(self) -> int:
        """Solutions whose polished point failed its feasibility check."""
        return sum(m.n_polish_rejected for m in self.controllers.values())


def _check_scheme(scheme: str, cost: str | None) -> None:
    if scheme not in SCHEMES:
        raise ConfigError(f"scheme {scheme!r} is not allowed: must be one of {', '.join(SCHEMES)}")
    if scheme in ("coo", "cir"):
        if cost not in COST_INDICES:
            raise ConfigError(
                f"cost {cost!r} is not allowed for scheme {scheme!r}: must be one of "
                f"{', '.join(COST_INDICES)}"
            )
    elif cost is not None:
        raise ConfigError(
            f"cost {cost!r} is not allowed for scheme {scheme!r}: it takes no cost index"
        )


def simulate(
    config: Config,
    scheme: str,
    cost: str | None = None,
    *,
    initial_structure: Structure | None = None,
    solver_settings: Mapping[str, Any] | None = None,
    progress: Callable[[int], None] | None = None,
    bank: ControllerBank | None = None,
) -> SimulationResult:
    """Run one closed-loop experiment.

    Parameters
    ----------
    config
        The experiment's parameters.
    scheme
        ``'cen'``, ``'dec'``, ``'coo'`` or ``'cir'``.
    cost
        Cooperation-cost index ``'a'`` or ``'b'`` (COO and CIR only).
    initial_structure
        Players at step 0 for COO/CIR (default: singletons). Lets a test force,
        e.g., the grand coalition.
    solver_settings
        Clarabel setting overrides (e.g. ``{'max_iter': 1}`` to force a fault).
    progress
        Called with the step index after each step.
    bank
        Compiled controllers to reuse, e.g. across pairing seeds. It must have
        been built for the same plant and MPC parameters as ``config``.

    Returns
    -------
    SimulationResult
        States, inputs, costs, coalition structure and bargaining events.

    Raises
    ------
    SolverError
        If any QP is not solved to optimality; the message names the scheme,
        the step and the player.

    """
    _check_scheme(scheme, cost)
    if bank is None:
        bank = ControllerBank(network_from_config(config), config, solver_settings)
    elif not bank.compatible(config, solver_settings):
        raise ValueError("bank was built for other plant or MPC parameters than config")
    network = bank.network
    solves0, compiled0, rejected0 = bank.n_solves, bank.n_compilations, bank.polish_rejected
    players0 = bank.n_players
    bank.max_solves_per_step = 0
    M, T, c = network.n_nodes, config.steps, config
    coalitional = scheme in ("coo", "cir")

    if scheme == "cen":
        structure: Structure = (Coalition(frozenset(range(M))),)
    elif initial_structure is not None and coalitional:
        structure = tuple(initial_structure)
        try:
            validate_structure(structure, M, network.links)
        except ValueError as exc:
            raise ValueError(f"initial_structure is not valid: {exc}") from None
    else:
        structure = singletons(M)
    rng = np.random.default_rng(c.seed)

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
        bank.begin_step(k)
        n_events = len(events)
        try:
            if coalitional:
                structure = dissolve_expired(structure, k, c.coalition_lifetime)
                if k % c.bargaining_period == 0:
                    structure = _bargaining_round(
                        structure, network, bank, x, k, scheme, cost, c, rng, events
                    )
            u = np.zeros(network.n_flows)
            for p in structure:
                sol = bank.solve(p.key, x)
                u[sol.flows] = sol.first_move
        except SolverError as exc:
            raise SolverError(exc.nodes, exc.status, step=k, scheme=_label(scheme, cost)) from None

        # eq. (16): stage cost of the true trajectory, per node (its state and its own flows)
        stage[k] = c.state_weight * (x - c.setpoint) ** 2 + np.bincount(
            network.owner, weights=c.input_weight * u**2, minlength=M
        )
        if coalitional:
            # The chi actually paid is what the bargaining charges: with standing_chi 'index'
            # every coalition pays its internal chi at every step; with 'zero' a merger pays
            # its whole chi12 once, at the step it forms.
            if c.standing_chi == "index":
                coop[k] = sum(chi_standing(cost, p, "index") for p in structure)  # type: ignore[arg-type,misc]
            else:
                coop[k] = sum(e.chi12 for e in events[n_events:] if e.merged)
        for p in structure:
            players[k, list(p.nodes)] = min(p.nodes)
        links.append(sorted(link for p in structure for link in p.links))
        inputs[k] = u
        x = network.step(x, u)
        states[k + 1] = x
        if progress is not None:
            progress(k)

    accumulated = float(stage.sum())
    return SimulationResult(
        scheme=scheme,
        cost=cost,
        config=config.to_dict(),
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
        version=_version(),
    )


def _bargaining_round(
    structure: Structure,
    network: FlowNetwork,
    bank: ControllerBank,
    x: FloatArray,
    k: int,
    scheme: str,
    cost: str | None,
    c: Config,
    rng: np.random.Generator,
    events: list[BargainingEvent],
) -> Structure:
    """Pair the players, let each pair bargain, and return the new structure."""
    pairs = pair_players(structure, network.links, c.pairing, rng=rng, x=x, setpoint=c.setpoint)
    for p1, p2, link in pairs:
        sol1, sol2 = bank.solve(p1.key, x), bank.solve(p2.key, x)
        merger_key = tuple(sorted(p1.nodes | p2.nodes))
        sol12 = bank.solve(merger_key, x)
        event = bargain(
            scheme,  # type: ignore[arg-type]
            k,
            p1,
            p2,
            link,
            sol1,
            sol2,
            sol12,
            chi1=chi_standing(cost, p1, c.standing_chi),  # type: ignore[arg-type]
            chi2=chi_standing(cost, p2, c.standing_chi),  # type: ignore[arg-type]
            chi12=chi_merger(cost, p1, p2),  # type: ignore[arg-type]
        )
        events.append(event)
        if event.merged:
            structure = merge(structure, p1, p2, link, k)
    return structure


def _label(scheme: str, cost: str | None) -> str:
    return scheme.upper() + (f"({cost})" if cost else "")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(_pkg)
    except PackageNotFoundError:
        return "unknown"
