"""The one 'Table I at this point' engine (coal.study.batch).

Theory first: a run shared between two configurations must be the run each would
have had alone; the seed record is the mean and spread of the costs it lists.
Then the three callers: the calibration, the sweep and ``coal seeds`` read the
same engine and agree with each other and with plain simulations.
"""

from __future__ import annotations

import numpy as np
import pytest

from coal.config import Config, load_config
from coal.mpc import SolverError
from coal.scheme import Scheme
from coal.simulate import simulate
from coal.study import batch as B
from coal.study import calibration as cal
from coal.study.seeds import seed_summary

SMALL = {"grid_size": 3, "steps": 8, "horizon": 3, "source_max": 0.2, "coalition_lifetime": 3}
CEN, COO_A = Scheme("cen"), Scheme("coo", "a")


def _base(**kw: object) -> Config:
    return load_config(overrides={**SMALL, **kw})


def test_runs_that_read_the_same_inputs_are_simulated_once() -> None:
    runs = B.RunCache()
    base = _base(pairing="sequential")
    a = runs.run(base, CEN)
    # CEN reads no bargaining or report key, a sequential COO no seed
    b = runs.run(base.replace(coalition_lifetime=5, table_cost="stage_plus_chi", seed=3), CEN)
    runs.run(base, COO_A)
    runs.run(base.replace(seed=7), COO_A)
    assert runs.n_simulations == 2 and runs.n_banks == 1
    assert a.accumulated_cost == b.accumulated_cost
    assert b.config["coalition_lifetime"] == 5  # the record is the asking config's
    # ... and a key the run reads is never shared
    runs.run(base.replace(coalition_lifetime=5), COO_A)
    runs.run(base.replace(pairing="random", seed=7), COO_A)
    assert runs.n_simulations == 4


def test_a_shared_run_is_the_run_it_would_be_alone() -> None:
    base = _base(pairing="random")
    runs = B.RunCache()
    runs.run(base.replace(table_cost="stage_plus_chi"), COO_A)
    shared = runs.run(base, COO_A)
    alone = simulate(base, COO_A)
    assert shared.states.tobytes() == alone.states.tobytes()
    assert shared.table_cost == alone.table_cost


def test_a_new_bank_only_when_the_mpc_data_change() -> None:
    runs = B.RunCache()
    base = _base()
    bank = runs.bank(base)
    assert runs.bank(base.replace(seed=4, steps=5)) is bank
    assert runs.bank(base.replace(horizon=4)) is not bank
    assert runs.n_banks == 2


def test_table1_at_averages_random_pairing_over_the_seeds() -> None:
    base = _base(pairing="random", seed=5)
    at = B.table1_at(base, [CEN, COO_A], B.RunCache(), [0, 1, 2])
    assert at[CEN].seeds == (5,) and len(at[CEN].costs) == 1
    assert at[COO_A].seeds == (0, 1, 2)
    singles = [simulate(base.replace(seed=s), COO_A).accumulated_cost for s in (0, 1, 2)]
    assert [c.accumulated_cost for c in at[COO_A].costs] == pytest.approx(singles, rel=1e-12)
    assert at[COO_A].run.config["seed"] == 5  # the trajectory run is the point's own seed
    first = B.table1_at(base, [COO_A], B.RunCache(), [0, 1, 2], trajectory_seed=0)
    assert first[COO_A].run.config["seed"] == 0


def test_table1_at_runs_a_deterministic_pairing_once() -> None:
    base = _base(pairing="sequential", seed=2)
    runs = B.RunCache()
    at = B.table1_at(base, [COO_A], runs, [0, 1, 2, 3])
    assert at[COO_A].seeds == (2,) and runs.n_simulations == 1


def test_table1_at_refuses_random_pairing_without_seeds() -> None:
    with pytest.raises(ValueError, match="at least one seed"):
        B.table1_at(_base(pairing="random"), [COO_A], B.RunCache(), [])


def test_a_failed_run_is_kept_and_raised_again(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []

    def failing(config, scheme, cost=None, **kw):  # type: ignore[no-untyped-def]
        calls.append(scheme)
        raise SolverError((0,), "MaxIterations", step=1, scheme="CEN")

    monkeypatch.setattr(B, "simulate", failing)
    runs = B.RunCache()
    for _ in range(2):
        with pytest.raises(SolverError, match="MaxIterations"):
            runs.run(_base(), CEN)
    assert len(calls) == 1


@pytest.mark.parametrize("table_cost", ["stage", "stage_plus_chi"])
def test_the_seed_record_summarises_its_costs(table_cost: str) -> None:
    config = _base(table_cost=table_cost)
    costs = [B.RunCosts(10.0, 12.0, 1.0), B.RunCosts(14.0, 15.0, 2.0), B.RunCosts(12.0, 12.0, 0.0)]
    rec = B.seed_record(config, COO_A, [0, 1, 2], costs)
    table = [12.0, 15.0, 12.0] if table_cost == "stage_plus_chi" else [10.0, 14.0, 12.0]
    assert rec["mean"] == pytest.approx(np.mean(table))
    assert rec["std"] == pytest.approx(np.std(table, ddof=1))
    assert (rec["min"], rec["max"]) == (min(table), max(table))
    assert rec["accumulated_cost"] == [10.0, 14.0, 12.0]
    assert B.seed_record(config, COO_A, [0], costs[:1])["std"] == 0.0


def test_the_callers_agree() -> None:
    """The calibration, the sweep's engine and `coal seeds` give the same numbers."""
    base = _base(pairing="random")
    seeds = [0, 1, 2]
    ev = cal.evaluate_point(base, {}, seeds=seeds, entries=("CEN", "COO(a)"))
    summary = seed_summary(base, "coo_a", seeds)
    at = B.table1_at(base, [CEN, COO_A], B.RunCache(solution_cache=1000), seeds)
    assert ev.per_seed["COO(a)"] == summary["accumulated_cost"]
    assert ev.table["COO(a)"] == summary["mean"]
    assert [c.accumulated_cost for c in at[COO_A].costs] == pytest.approx(
        summary["accumulated_cost"], rel=1e-12
    )
    assert ev.table["CEN"] == at[CEN].costs[0].accumulated_cost
