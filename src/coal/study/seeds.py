"""Many runs of one scheme that share compiled controllers (pairing seeds, parameter sweeps)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from coal.bank import ControllerBank
from coal.config import Config
from coal.network import network_from_config
from coal.scheme import Scheme
from coal.simulate import simulate

__all__ = ["seed_summary"]


def seed_summary(
    config: Config,
    scheme: Scheme | str,
    seeds: Iterable[int],
    *,
    bank: ControllerBank | None = None,
) -> dict[str, Any]:
    """Run ``scheme`` once per pairing seed and summarise the accumulated costs.

    The controllers are compiled once and shared by all seeds.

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
    stage, with_chi = [], []
    for s in seeds:
        r = simulate(config.replace(seed=s), scheme, bank=bank)
        stage.append(r.accumulated_cost)
        with_chi.append(r.accumulated_cost_with_chi)
    table = np.asarray(with_chi if config.table_cost == "stage_plus_chi" else stage)
    return {
        "scheme": scheme.rule,
        "cost": scheme.cost,
        "seeds": seeds,
        "accumulated_cost": stage,
        "accumulated_cost_with_chi": with_chi,
        "table_cost": config.table_cost,
        "mean": float(table.mean()),
        "std": float(table.std(ddof=1)) if len(seeds) > 1 else 0.0,
        "min": float(table.min()),
        "max": float(table.max()),
        "config": config.to_dict(),
    }
