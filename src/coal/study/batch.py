"""Table I at one configuration: its runs, simulated once each, on shared controllers.

One engine serves the three studies that need Table I away from the main pipeline:
the calibration (:func:`coal.study.calibration.evaluate_point`), the robustness
sweep (:func:`coal.study.robustness.sweep.evaluate_row`) and ``coal seeds``
(:func:`coal.study.seeds.seed_summary`, through :func:`seed_record`).

* :class:`RunCache` holds one :class:`~coal.bank.ControllerBank` per distinct MPC
  data (:attr:`ControllerBank.MPC_KEYS`) and every run by what it reads, so two
  configurations that differ only in keys a run never reads share that run: CEN
  and DEC read no ``bargaining`` or ``report`` key (:meth:`coal.config.Config.keys_read_by`),
  no run reads ``table_cost``, and only random pairing reads the seed.
* :func:`table1_at` gives each requested scheme's run at the point (the run the
  trajectory claims read) and its accumulated costs over the pairing seeds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from coal.bank import ControllerBank
from coal.config import Config
from coal.mpc import SolverError
from coal.network import network_from_config
from coal.results import SimulationResult
from coal.scheme import Scheme
from coal.simulate import simulate

__all__ = [
    "SOLUTION_CACHE",
    "Entry",
    "RunCache",
    "RunCosts",
    "seed_record",
    "table1_at",
    "table_value",
]

#: Solutions a batch's bank keeps across runs (same player, bit-identical state: no
#: re-solve). CIR after COO, and runs that differ only in lifetime or pairing, revisit
#: COO's states.
SOLUTION_CACHE = 20_000
#: Keys that a CEN or DEC run never reads (they drive only the bargaining or the report).
_NOT_READ_BY_CEN_DEC = frozenset(Config.keys_read_by("bargaining", "report"))


@dataclass(frozen=True)
class RunCosts:
    """What Table I and the calibration keep of a run that only enters a mean.

    Attributes
    ----------
    accumulated_cost
        eq. (16) summed over the run.
    accumulated_cost_with_chi
        The same plus the cooperation costs paid.
    mean_links
        Mean number of enabled links per step.

    """

    accumulated_cost: float
    accumulated_cost_with_chi: float
    mean_links: float

    @classmethod
    def of(cls, r: SimulationResult) -> RunCosts:
        """Return the costs of run ``r``."""
        return cls(r.accumulated_cost, r.accumulated_cost_with_chi, float(r.n_enabled_links.mean()))


def table_value(config: Config, stage: float, with_chi: float) -> float:
    """Return the accumulated cost Table I reports under ``config.table_cost``."""
    return with_chi if config.table_cost == "stage_plus_chi" else stage


class RunCache:
    """Banks and runs shared by the points of one batch.

    Parameters
    ----------
    solution_cache
        Solutions each bank keeps across runs (:class:`~coal.bank.ControllerBank`);
        0 keeps them for the current step only.

    Attributes
    ----------
    n_banks, n_simulations
        Banks built and closed loops simulated so far.

    """

    def __init__(self, *, solution_cache: int = 0) -> None:
        self.solution_cache = int(solution_cache)
        self._bank_key: tuple[Any, ...] | None = None
        self._bank: ControllerBank | None = None
        self._runs: dict[tuple[Any, ...], SimulationResult | SolverError] = {}
        self._costs: dict[tuple[Any, ...], RunCosts | SolverError] = {}
        self.n_banks = 0
        self.n_simulations = 0

    @staticmethod
    def bank_key(config: Config) -> tuple[Any, ...]:
        """Return the MPC data that decides whether two points can share a bank."""
        return tuple(getattr(config, k) for k in ControllerBank.MPC_KEYS)

    def bank(self, config: Config) -> ControllerBank:
        """Return the bank for ``config``: the current one if compatible, else a new one."""
        key = self.bank_key(config)
        if self._bank is None or key != self._bank_key:
            network = network_from_config(config)
            self._bank = ControllerBank(network, config, solution_cache=self.solution_cache)
            self._bank_key = key
            self.n_banks += 1
        return self._bank

    @staticmethod
    def run_key(config: Config, scheme: Scheme) -> tuple[Any, ...]:
        """Everything the run reads: two runs with the same key are the same run."""
        d = config.to_dict()
        del d["table_cost"]  # only chooses which of the two accumulated costs is reported
        if not scheme.coalitional:
            d = {k: v for k, v in d.items() if k not in _NOT_READ_BY_CEN_DEC}
        elif d["pairing"] != "random":
            del d["seed"]  # only random pairing draws from the seed
        return (scheme.rule, scheme.cost, *sorted(d.items()))

    def run(self, config: Config, scheme: Scheme) -> SimulationResult:
        """Return the run of ``scheme`` at ``config``, simulated once per cache.

        The result's ``config`` is ``config``'s (a shared run may have been
        simulated under another ``table_cost`` or lifetime, which it never read).

        Raises
        ------
        SolverError
            If the run failed (again on every request: the failure is kept too).

        """
        key = self.run_key(config, scheme)
        r = self._runs.get(key)
        if r is None:
            try:
                r = simulate(config, scheme, bank=self.bank(config))
                self.n_simulations += 1
            except SolverError as exc:
                r = exc
            self._runs[key] = r
        if isinstance(r, SolverError):
            raise r
        return dataclasses.replace(r, config=config.to_dict())

    def costs(self, config: Config, scheme: Scheme) -> RunCosts:
        """Return the :class:`RunCosts` of a run, without keeping the run itself."""
        key = self.run_key(config, scheme)
        c = self._costs.get(key)
        if c is None:
            try:
                c = RunCosts.of(self._run_uncached(config, scheme, key))
            except SolverError as exc:
                c = exc
            self._costs[key] = c
        if isinstance(c, SolverError):
            raise c
        return c

    def _run_uncached(
        self, config: Config, scheme: Scheme, key: tuple[Any, ...]
    ) -> SimulationResult:
        r = self._runs.get(key)
        if isinstance(r, SimulationResult):
            return r
        self.n_simulations += 1
        return simulate(config, scheme, bank=self.bank(config))


@dataclass(frozen=True)
class Entry:
    """One scheme's column of Table I at one point.

    Attributes
    ----------
    scheme
        The scheme.
    run
        Its run at the point: the one the trajectory claims read and the figures show.
    seeds
        The pairing seeds its costs average: all of them under random pairing, the
        point's own seed otherwise (one run).
    costs
        The :class:`RunCosts` of each seed's run, in ``seeds`` order.

    """

    scheme: Scheme
    run: SimulationResult
    seeds: tuple[int, ...]
    costs: tuple[RunCosts, ...]

    def table(self, config: Config) -> list[float]:
        """Each seed's accumulated cost as Table I reports it (``config.table_cost``)."""
        return [
            table_value(config, c.accumulated_cost, c.accumulated_cost_with_chi) for c in self.costs
        ]


def table1_at(
    config: Config,
    schemes: Iterable[Scheme],
    runs: RunCache,
    pairing_seeds: Sequence[int],
    *,
    trajectory_seed: int | None = None,
) -> dict[Scheme, Entry]:
    """Simulate Table I's ``schemes`` at ``config``, each run once in ``runs``.

    Parameters
    ----------
    config
        The point.
    schemes
        The entries wanted, in the order they are simulated.
    runs
        The banks and runs to share (with other points of the same batch).
    pairing_seeds
        The seeds a coalitional entry averages under ``pairing: random``; any
        other pairing uses ``config.seed`` alone.
    trajectory_seed
        The seed of a coalitional entry's :attr:`Entry.run` (default ``config.seed``).

    Raises
    ------
    SolverError
        If a run fails.
    ValueError
        If random pairing is given no seed.

    """
    seeds = tuple(int(s) for s in pairing_seeds) if config.pairing == "random" else (config.seed,)
    if not seeds:
        raise ValueError("random pairing needs at least one seed")
    out: dict[Scheme, Entry] = {}
    for scheme in schemes:
        if not scheme.coalitional:
            r = runs.run(config, scheme)
            out[scheme] = Entry(scheme, r, (config.seed,), (RunCosts.of(r),))
            continue
        at = config if trajectory_seed is None else config.replace(seed=trajectory_seed)
        r = runs.run(at, scheme)
        costs = tuple(runs.costs(config.replace(seed=s), scheme) for s in seeds)
        out[scheme] = Entry(scheme, r, seeds, costs)
    return out


def seed_record(
    config: Config, scheme: Scheme, seeds: Sequence[int], costs: Sequence[RunCosts]
) -> dict[str, Any]:
    """Return the pairing-seed summary of one scheme, as ``coal seeds`` writes it.

    Returns
    -------
    dict
        ``scheme``, ``cost``, ``seeds``, per-seed ``accumulated_cost`` and
        ``accumulated_cost_with_chi``, ``table_cost``, and the ``mean``, ``std``
        (ddof=1; 0 for one seed), ``min`` and ``max`` of the cost Table I reports.

    """
    stage = [c.accumulated_cost for c in costs]
    with_chi = [c.accumulated_cost_with_chi for c in costs]
    table = np.asarray([table_value(config, a, b) for a, b in zip(stage, with_chi, strict=True)])
    return {
        "scheme": scheme.rule,
        "cost": scheme.cost,
        "seeds": [int(s) for s in seeds],
        "accumulated_cost": stage,
        "accumulated_cost_with_chi": with_chi,
        "table_cost": config.table_cost,
        "mean": float(table.mean()),
        "std": float(table.std(ddof=1)) if len(costs) > 1 else 0.0,
        "min": float(table.min()),
        "max": float(table.max()),
    }
