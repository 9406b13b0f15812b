"""Shared fixtures: small, fast configurations and cached closed-loop runs.

Hypothesis profiles (select with ``HYPOTHESIS_PROFILE``):

* ``default``: no deadline (the first solve of a player compiles its QP, so
  timings vary widely on a busy machine), random examples;
* ``ci``: no deadline, derandomized, so a CI failure replays on any machine.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from functools import cache

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from coal import Config, SimulationResult, load_config, simulate
from coal.network import FlowNetwork, grid_network

# The SLURM tests (tests/slurm/) need a SLURM controller, which tests/slurm/cluster.sh
# brings up, and take minutes: only `make test-slurm` (COAL_SLURM_TESTS=1) collects them.
# (A second conftest.py in tests/slurm/ would shadow this one's `from conftest import`.)
if os.environ.get("COAL_SLURM_TESTS") != "1":
    collect_ignore = ["slurm"]

settings.register_profile(
    "default",
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "ci",
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

#: A 3x3 grid, short horizon and few steps: every scheme runs in about a second.
#: The pump is unbounded; q = 30 makes the cooperation costs matter, so coalitions
#: form, are refused and dissolve within 12 steps, and indices (a) and (b) differ.
SMALL = {
    "grid_size": 3,
    "state_weight": 30.0,
    "horizon": 5,
    "steps": 12,
    "coalition_lifetime": 4,
    "bargaining_period": 1,
    "source_max": None,
    "pairing": "random",
    "seed": 3,
}


def small_config(**changes: object) -> Config:
    """The :data:`SMALL` configuration with ``changes`` applied (validated)."""
    return load_config(overrides={**SMALL, **changes})


@pytest.fixture(scope="session")
def small() -> Config:
    """A 3x3, horizon-5, 12-step configuration."""
    return small_config()


@pytest.fixture(scope="session")
def paper_config() -> Config:
    """The packaged defaults: the paper's 4x4 grid over 50 steps."""
    return load_config()


@cache
def _cached_run(config: Config, scheme: str, cost: str | None) -> SimulationResult:
    return simulate(config, scheme, cost)


@pytest.fixture(scope="session")
def run() -> Callable[[Config, str, str | None], SimulationResult]:
    """``run(config, scheme, cost)``: a closed-loop run, cached for the whole session.

    Results are shared between tests, so tests must not modify their arrays.
    """
    return _cached_run


@pytest.fixture(scope="session")
def grid3() -> FlowNetwork:
    """The 3x3 grid with Ts = 1 and no bounds."""
    return grid_network(3)


@pytest.fixture
def rng() -> np.random.Generator:
    """A fixed-seed generator for test data."""
    return np.random.default_rng(20150701)
