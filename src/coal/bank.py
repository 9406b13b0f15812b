"""Every player's compiled MPC, built on first use and shared (Sec. III, "build once").

Players whose QPs are identical (same ``A_p``, ``B_p`` and bounds, e.g. two
interior nodes, or two horizontal pairs in the same rows of the grid) share one
cvxpy compilation and one Clarabel solver, so a distinct player costs at most
one compilation. Within a step a player's solution is computed once and reused,
so no QP is solved twice in a step. Optionally, solutions are also kept across
steps and runs, keyed by the player and the exact bytes of its state: a batch
of runs that revisit a state (CIR after COO, lifetimes that share a prefix)
then never solves the same QP twice.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coal.config import Config
from coal.mpc import CompiledQP, MPCSolution, PlayerMPC
from coal.network import FlowNetwork

__all__ = ["ControllerBank"]

FloatArray = NDArray[np.float64]


class ControllerBank:
    """The MPCs of every player of one plant and one set of MPC parameters.

    Parameters
    ----------
    network
        The plant.
    config
        The experiment; only :attr:`MPC_KEYS` matter here.
    solver_settings
        Clarabel setting overrides.
    solution_cache
        How many solutions to keep across steps and runs (least recently used
        dropped first); 0 keeps them for the current step only. A cached
        solution is returned for the same player and bit-identical state only.

    """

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

    def __init__(
        self,
        network: FlowNetwork,
        config: Config,
        solver_settings: Mapping[str, Any] | None = None,
        *,
        solution_cache: int = 0,
    ) -> None:
        self.network, self.config = network, config
        self.solver_settings = dict(solver_settings or {})
        self.controllers: dict[tuple[int, ...], PlayerMPC] = {}
        # Compiled QPs by structure: players with identical QPs share one compilation.
        self._compiled: dict[Hashable, CompiledQP] = {}
        self._memo: dict[tuple[int, ...], MPCSolution] = {}
        self._cache_size = int(solution_cache)
        self._cache: OrderedDict[tuple[tuple[int, ...], bytes], MPCSolution] = OrderedDict()
        self.n_solves = 0
        self.n_cache_hits = 0
        self.max_solves_per_step = 0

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
        """Start a new step: forget the previous step's solutions (the cache stays)."""
        del step  # the step's number does not matter, only that a new one starts
        self._memo = {}

    def solve(self, key: tuple[int, ...], x: FloatArray) -> MPCSolution:
        """Player ``key``'s optimal plan from the global state ``x`` (once per step)."""
        sol = self._memo.get(key)
        if sol is not None:
            return sol
        x_p = np.ascontiguousarray(x[list(key)], dtype=float)
        ckey = (key, x_p.tobytes())
        sol = self._cache.get(ckey) if self._cache_size else None
        if sol is not None:
            self._cache.move_to_end(ckey)
            self.n_cache_hits += 1
        else:
            sol = self.controller(key).solve(x_p)
            self.n_solves += 1
            if self._cache_size:
                self._cache[ckey] = sol
                if len(self._cache) > self._cache_size:
                    self._cache.popitem(last=False)
        self._memo[key] = sol
        self.max_solves_per_step = max(self.max_solves_per_step, len(self._memo))
        return sol

    @property
    def polish_rejected(self) -> int:
        """Solutions whose polished point failed its feasibility check."""
        return sum(m.n_polish_rejected for m in self.controllers.values())
