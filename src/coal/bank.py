"""Every player's compiled MPC, built on first use and shared (Sec. III, "build once").

Players whose QPs are identical (same ``A_p``, ``B_p`` and bounds, e.g. two
interior nodes, or two horizontal pairs in the same rows of the grid) share one
QP build and its solvers, so a distinct player costs at most one compilation.
The bank is bounded: it keeps the ``max_players`` most recently used players
and compiled QPs, so that a long sweep (a random pairing meets a new coalition
at almost every step) holds a bounded memory; an evicted player is rebuilt on
its next use and gives the same plans. Within a step a player's solution is
computed once and reused, so no QP is solved twice in a step. Optionally,
solutions are also kept across steps and runs, keyed by the player and the
exact bytes of its state: a batch of runs that revisit a state (CIR after COO,
lifetimes that share a prefix) then never solves the same QP twice.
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
        Clarabel setting overrides. Given any, every player is solved by Clarabel
        (the settings would not reach a player on the active-set path).
    solution_cache
        How many solutions to keep across steps and runs (least recently used
        dropped first); 0 keeps them for the current step only. A cached
        solution is returned for the same player and bit-identical state only.
    max_players
        How many players, and how many compiled QPs, to keep (least recently used
        evicted first); ``None`` for no bound. Default :data:`MAX_PLAYERS`.
    active_set
        Let players take the hot-started active-set path (:mod:`coal.mpc`);
        ``False`` is the reference interior-point path (Clarabel + polish).

    """

    #: Default bound on the players and compiled QPs kept. A compiled player costs at
    #: most about 1 MB (``coal.mpc.MAX_PLAYER_BYTES``; most of the 4 x 4 grid's cost
    #: 0.1-0.5 MB). A random-pairing sweep point meets 135-275 distinct players; with 64
    #: kept, the laptop sweep's first chunk peaked at 469 MB instead of 913 MB (256 kept),
    #: for 4 % more CPU (rebuilt players; see ``coal.mpc.CLARABEL_SOLVERS``).
    MAX_PLAYERS = 64

    #: Config keys that change the plant or a player's QP; the rest only drive the loop.
    MPC_KEYS = Config.keys_read_by("grid", "plant", "mpc")

    def __init__(
        self,
        network: FlowNetwork,
        config: Config,
        solver_settings: Mapping[str, Any] | None = None,
        *,
        solution_cache: int = 0,
        max_players: int | None = MAX_PLAYERS,
        active_set: bool = True,
    ) -> None:
        if max_players is not None and max_players < 1:
            raise ValueError(f"max_players = {max_players!r} is not allowed: must be >= 1 or None")
        self.network, self.config = network, config
        self.solver_settings = dict(solver_settings or {})
        # Clarabel settings configure Clarabel: a player they could not reach would
        # silently ignore them (e.g. a forced fault, max_iter = 1).
        self.max_players = max_players
        self.active_set = bool(active_set) and not self.solver_settings
        self.controllers: OrderedDict[tuple[int, ...], PlayerMPC] = OrderedDict()
        # Compiled QPs by structure: players with identical QPs share one compilation.
        self._compiled: OrderedDict[Hashable, CompiledQP] = OrderedDict()
        self._n_compilations = 0
        self._n_players = 0
        self._memo: dict[tuple[int, ...], MPCSolution] = {}
        self._cache_size = int(solution_cache)
        self._cache: OrderedDict[tuple[tuple[int, ...], bytes], MPCSolution] = OrderedDict()
        self._retired_rejected = 0  # polish rejections of evicted players
        self.n_solves = 0
        self.n_cache_hits = 0
        self.max_solves_per_step = 0

    def compatible(self, config: Config, solver_settings: Mapping[str, Any] | None = None) -> bool:
        """Whether this bank's controllers are valid for ``config``."""
        same = all(getattr(self.config, k) == getattr(config, k) for k in self.MPC_KEYS)
        return same and dict(solver_settings or {}) == self.solver_settings

    @property
    def n_compilations(self) -> int:
        """QP builds so far: one per distinct QP structure (again after an eviction)."""
        return self._n_compilations

    @property
    def n_players(self) -> int:
        """Players built so far (again after an eviction); identical ones share a compilation."""
        return self._n_players

    def controller(self, key: tuple[int, ...]) -> PlayerMPC:
        """Return the MPC of player ``key``, building it on first use (or after its eviction)."""
        mpc = self.controllers.get(key)
        if mpc is not None:
            self.controllers.move_to_end(key)
            if mpc.structure_key in self._compiled:
                self._compiled.move_to_end(mpc.structure_key)
            return mpc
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
            qp_backend=c.qp_backend,
            active_set=self.active_set,
        )
        self._n_players += 1
        self._n_compilations += mpc.compiled_here
        self._compiled.move_to_end(mpc.structure_key)
        self.controllers[key] = mpc
        bound = self.max_players
        if bound is not None:
            while len(self.controllers) > bound:
                _, old = self.controllers.popitem(last=False)
                self._retired_rejected += old.n_polish_rejected
            while len(self._compiled) > bound:
                self._compiled.popitem(last=False)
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
        live = sum(m.n_polish_rejected for m in self.controllers.values())
        return self._retired_rejected + live
