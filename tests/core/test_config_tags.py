"""Each config key is tagged once with the part of the model that reads it; the key lists follow.

The expected lists are the hand-kept ones the tags replaced (issue 15): a wrong tag
changes a derived list and fails here. The behavioural tests check the tags against
the model itself: a key that is not tagged for the plant or the MPC never changes a
compiled player's QP, and one that is always can.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from coal.bank import ControllerBank
from coal.config import PARTS, Config, ConfigError, load_config
from coal.network import FlowNetwork
from coal.simulate import GRID_KEYS, network_from_config, simulate
from coal.study import batch
from coal.study import calibration as cal

#: The lists as they were kept by hand before the tags.
MPC_KEYS = {
    "grid_size", "sampling_time", "input_max", "source_max", "horizon", "state_weight",
    "input_weight", "setpoint", "polish", "qp_backend",
}  # fmt: skip
PLANT_KEYS = {
    "sampling_time", "horizon", "state_weight", "input_weight", "source_max", "input_max",
    "steps",
}  # fmt: skip
COO_KEYS = {"bargaining_period", "coalition_lifetime", "standing_chi", "table_cost", "pairing"}
NOT_READ_BY_CEN_DEC = {
    "bargaining_period", "coalition_lifetime", "pairing", "seed", "standing_chi", "table_cost",
}  # fmt: skip
GRID = {"grid_size", "input_max", "source_max"}


def test_every_field_has_exactly_one_known_tag() -> None:
    for f in dataclasses.fields(Config):
        assert set(f.metadata) == {"part"}, f.name
        assert f.metadata["part"] in PARTS, (f.name, f.metadata["part"])
        assert Config.part_of(f.name) == f.metadata["part"]
    tagged = [k for p in PARTS for k in Config.keys_read_by(p)]
    assert sorted(tagged) == sorted(f.name for f in dataclasses.fields(Config))


def test_every_part_reads_some_key() -> None:
    assert all(Config.keys_read_by(p) for p in PARTS)


def test_derived_lists_equal_the_hand_kept_ones() -> None:
    assert set(ControllerBank.MPC_KEYS) == MPC_KEYS
    assert len(ControllerBank.MPC_KEYS) == len(MPC_KEYS)
    assert set(GRID_KEYS) == GRID
    assert set(cal.PLANT_KEYS) == PLANT_KEYS
    assert set(cal.COO_KEYS) == COO_KEYS
    assert set(batch._NOT_READ_BY_CEN_DEC) == NOT_READ_BY_CEN_DEC


def test_the_calibration_variables_are_split_by_the_tags() -> None:
    assert set(cal.PLANT_KEYS) | set(cal.COO_KEYS) == set(cal.VARIABLES)
    assert not set(cal.PLANT_KEYS) & set(cal.COO_KEYS)
    assert tuple(cal.start_point()) == cal.VARIABLES


def test_unknown_key_or_part_is_refused_with_the_allowed_ones() -> None:
    with pytest.raises(ConfigError, match=r"'horizn'.*allowed keys: grid_size"):
        Config.part_of("horizn")
    with pytest.raises(ConfigError, match=r"'solver'.*allowed: 'grid'"):
        Config.keys_read_by("solver")  # type: ignore[arg-type]


# ---------------------------------------------------------------- the tags against the model

#: A second valid value of every key, on a small grid with bounds (so every bound is real).
BASE = {"grid_size": 3, "horizon": 3, "steps": 4, "input_max": 0.5, "source_max": 0.3}
OTHER: dict[str, Any] = {
    "grid_size": 4,
    "sampling_time": 0.5,
    "horizon": 4,
    "state_weight": 3.0,
    "input_weight": 0.2,
    "setpoint": 0.7,
    "initial_state": 0.1,
    "input_max": 0.25,
    "source_max": 0.6,
    "steps": 7,
    "bargaining_period": 3,
    "coalition_lifetime": 2,
    "pairing": "imbalance",
    "seed": 17,
    "standing_chi": "index",
    "table_cost": "stage_plus_chi",
    "polish": False,
    "qp_backend": "cvxpy",
}
PLAYERS = ((0,), (1,), (0, 1), (0, 1, 3, 4))


def _players(config: Config) -> tuple[FlowNetwork, list[tuple[Any, ...]]]:
    """The plant and each compiled player: its QP data (as bytes, so exact) and solve route."""
    bank = ControllerBank(network_from_config(config), config)
    data = []
    for key in PLAYERS:
        mpc = bank.controller(key)
        qp = mpc.qp
        data.append(
            (
                qp.P.toarray().tobytes(), qp.c.tobytes(), qp.A.toarray().tobytes(),
                qp.b0.tobytes(), np.asarray(qp.Bx).tobytes(), qp.n_zero, qp.n_nonneg,
                mpc.polish, mpc.qp_backend,
            )
        )  # fmt: skip
    return bank.network, data


def test_other_covers_every_key() -> None:
    base = load_config(overrides=BASE)
    assert set(OTHER) == {f.name for f in dataclasses.fields(Config)}
    for key, value in OTHER.items():
        assert getattr(base, key) != value, key


@pytest.mark.parametrize(
    "key", sorted(set(OTHER) - set(Config.keys_read_by("grid", "plant", "mpc")))
)
def test_a_key_not_tagged_for_the_plant_or_mpc_never_changes_a_player(key: str) -> None:
    base = load_config(overrides=BASE)
    assert _players(base.replace(**{key: OTHER[key]})) == _players(base)


@pytest.mark.parametrize("key", sorted(Config.keys_read_by("grid", "plant", "mpc")))
def test_a_key_tagged_for_the_plant_or_mpc_changes_the_plant_or_a_player(key: str) -> None:
    # the converse: the test above can fail, and no key is tagged for the MPC in vain
    base = load_config(overrides=BASE)
    assert _players(base.replace(**{key: OTHER[key]})) != _players(base)


@pytest.mark.parametrize("key", sorted(Config.keys_read_by("bargaining", "report")))
def test_cen_and_dec_never_read_a_bargaining_or_report_key(key: str) -> None:
    base = load_config(overrides=BASE)
    other = base.replace(**{key: OTHER[key]})
    for scheme in ("cen", "dec"):
        a, b = simulate(base, scheme), simulate(other, scheme)
        assert a.states.tobytes() == b.states.tobytes(), (scheme, key)
        assert a.accumulated_cost == b.accumulated_cost
