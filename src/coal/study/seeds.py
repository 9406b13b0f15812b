"""Many runs of one scheme that share compiled controllers (pairing seeds, parameter sweeps)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from coal.bank import ControllerBank
from coal.config import Config
from coal.network import network_from_config
from coal.scheme import Scheme
from coal.simulate import simulate
from coal.study.batch import RunCosts, seed_record

__all__ = ["seed_summary"]


def seed_summary(
    config: Config,
    scheme: Scheme | str,
    seeds: Iterable[int],
    *,
    bank: ControllerBank | None = None,
) -> dict[str, Any]:
    """Run ``scheme`` once per pairing seed and summarise the accumulated costs.

    The controllers are compiled once and shared by all seeds; the record is
    :func:`coal.study.batch.seed_record`'s, the one the sweep builds too.

    Returns
    -------
    dict
        ``seeds``, per-seed ``accumulated_cost`` and ``accumulated_cost_with_chi``,
        their ``mean``, ``std`` (ddof=1), ``min`` and ``max`` for the cost Table I
        reports (``config.table_cost``), and the resolved ``config``.

    """
    scheme = Scheme.parse(scheme)
    seeds = [int(s) for s in seeds]
    if bank is None:
        bank = ControllerBank(network_from_config(config), config)
    # every seed is run, as asked (the workflow asks a deterministic pairing for one seed)
    costs = [RunCosts.of(simulate(config.replace(seed=s), scheme, bank=bank)) for s in seeds]
    return {**seed_record(config, scheme, seeds, costs), "config": config.to_dict()}
