"""The Section V claims: each passes on real runs and flips when the behaviour it tests changes."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from coal.config import load_config
from coal.results import SimulationResult
from coal.simulate import ControllerBank, network_from_config, simulate
from coal.study import claims as C

#: The calibrated point (notebooks/calibration.ipynb), deterministic pairing: quick, fixed runs.
OVERRIDES = {
    "sampling_time": 1.0,
    "horizon": 14,
    "state_weight": 998.4,
    "input_weight": 1.0,
    "source_max": 0.0986,
    "input_max": None,
    "steps": 50,
    "bargaining_period": 1,
    "coalition_lifetime": 6,
    "standing_chi": "zero",
    "table_cost": "stage",
    "pairing": "sequential",
}


@pytest.fixture(scope="module")
def runs() -> dict[str, SimulationResult]:
    config = load_config(overrides=OVERRIDES)
    bank = ControllerBank(network_from_config(config), config)
    out = {}
    for scheme, cost in [
        ("cen", None),
        ("dec", None),
        ("coo", "a"),
        ("coo", "b"),
        ("cir", "a"),
        ("cir", "b"),
    ]:
        r = simulate(config, scheme, cost, bank=bank)
        out[r.label] = r
    return out


def _by_id(claims: list[C.Claim]) -> dict[int, C.Claim]:
    return {c.id: c for c in claims}


def _with(
    runs: dict[str, SimulationResult], label: str, **changes: object
) -> dict[str, SimulationResult]:
    return {**runs, label: dataclasses.replace(runs[label], **changes)}


def test_seven_claims_in_order(runs: dict[str, SimulationResult]) -> None:
    claims = C.evaluate_claims(runs)
    assert [c.id for c in claims] == [1, 2, 3, 4, 5, 6, 7]
    assert all("criterion" in c.evidence for c in claims)
    json.dumps([c.to_dict() for c in claims])  # evidence is JSON-serialisable


def test_all_claims_hold_at_the_calibrated_point(runs: dict[str, SimulationResult]) -> None:
    # regression: the calibration's chosen set must reproduce every claim of Section V
    failed = [c.id for c in C.evaluate_claims(runs) if not c.passed]
    assert failed == []


def test_subset_of_claims(runs: dict[str, SimulationResult]) -> None:
    no_cir = {k: v for k, v in runs.items() if not k.startswith("CIR")}
    assert [c.id for c in C.evaluate_claims(no_cir, ids=[6, 1])] == [1, 6]
    with pytest.raises(ValueError, match="CIR"):
        C.evaluate_claims(no_cir, ids=[4])
    with pytest.raises(ValueError, match="unknown claim"):
        C.evaluate_claims(runs, ids=[8])


def test_missing_result_is_refused(runs: dict[str, SimulationResult]) -> None:
    partial = {k: v for k, v in runs.items() if k != "CIR(b)"}
    with pytest.raises(ValueError, match=r"CIR\(b\)"):
        C.evaluate_claims(partial)


def test_claim1_dec_only_top_left(runs: dict[str, SimulationResult]) -> None:
    assert _by_id(C.evaluate_claims(runs))[1].passed
    states = runs["DEC"].states.copy()
    states[-1, 5] = 0.5  # another node reaching the setpoint breaks the claim
    assert not _by_id(C.evaluate_claims(_with(runs, "DEC", states=states)))[1].passed


def test_claim2_between_and_close(runs: dict[str, SimulationResult]) -> None:
    claim = _by_id(C.evaluate_claims(runs))[2]
    assert claim.passed
    assert claim.evidence["COO(b) max gap fraction"] < C.CLOSE_TO_CEN
    cen, dec = runs["CEN"].accumulated_cost, runs["DEC"].accumulated_cost
    far = cen + 0.5 * (dec - cen)  # between, but not close to CEN
    assert not _by_id(C.evaluate_claims(_with(runs, "COO(a)", accumulated_cost=far)))[2].passed
    below = cen - 1.0
    assert not _by_id(C.evaluate_claims(_with(runs, "COO(b)", accumulated_cost=below)))[2].passed


def test_claims3_and_7_ordering(runs: dict[str, SimulationResult]) -> None:
    by = _by_id(C.evaluate_claims(runs))
    assert by[3].passed and by[7].passed
    a, b = runs["COO(a)"].accumulated_cost, runs["COO(b)"].accumulated_cost
    swapped = _with(_with(runs, "COO(a)", accumulated_cost=b), "COO(b)", accumulated_cost=a)
    by = _by_id(C.evaluate_claims(swapped))
    assert not by[3].passed and not by[7].passed


def test_claims3_and_7_use_the_seed_spread(runs: dict[str, SimulationResult]) -> None:
    a, b = runs["COO(a)"].accumulated_cost, runs["COO(b)"].accumulated_cost
    summaries = {
        "COO(a)": {
            "scheme": "coo",
            "cost": "a",
            "table_cost": "stage",
            "accumulated_cost": [a, a + 10],
        },
        "COO(b)": {
            "scheme": "coo",
            "cost": "b",
            "table_cost": "stage",
            "accumulated_cost": [b, b + 10],
        },
    }
    assert _by_id(C.evaluate_claims(runs, summaries))[3].passed
    # the figures' run still has (b) < (a), but over the seeds (b) is worse on average
    summaries["COO(b)"]["accumulated_cost"] = [b, 2 * a]
    by = _by_id(C.evaluate_claims(runs, summaries))
    assert not by[3].passed and not by[7].passed


def test_claim4_cir_equals_coo_and_shapley(runs: dict[str, SimulationResult]) -> None:
    claim = _by_id(C.evaluate_claims(runs))[4]
    assert claim.passed
    rows = C.shapley_table(runs["CIR(b)"])
    assert rows and all(r["phi1"] + r["phi2"] == pytest.approx(r["J12"]) for r in rows)
    assert len(rows) == sum(e.merged for e in runs["CIR(b)"].events)
    states = runs["CIR(a)"].states.copy()
    states[10, 3] += 1e-6  # a trajectory that drifts from COO's by 1e-6 is caught
    assert not _by_id(C.evaluate_claims(_with(runs, "CIR(a)", states=states)))[4].passed
    events = list(runs["CIR(b)"].events)
    k = next(i for i, e in enumerate(events) if e.merged)
    events[k] = dataclasses.replace(
        events[k], phi1=events[k].phi1 + 1.0
    )  # breaks phi1 + phi2 = J12
    assert not _by_id(C.evaluate_claims(_with(runs, "CIR(b)", events=events)))[4].passed


def _links(counts: list[int]) -> list[list[tuple[int, int]]]:
    return [[(0, 1)] * n for n in counts]


def test_claim5_cooperation_falls(runs: dict[str, SimulationResult]) -> None:
    T = runs["COO(a)"].stage_cost.shape[0]
    falling = [max(12 - k // 3, 0) for k in range(T)]
    falling[-1] = 0
    ok = _with(_with(runs, "COO(a)", links=_links(falling)), "COO(b)", links=_links(falling))
    assert _by_id(C.evaluate_claims(ok))[5].passed
    rising = falling[::-1]  # cooperation grows while the error falls
    bad = _with(ok, "COO(b)", links=_links(rising))
    assert not _by_id(C.evaluate_claims(bad))[5].passed
    not_dec = [*falling[:-1], 1]  # a link still enabled at the end
    bad = _with(ok, "COO(a)", links=_links(not_dec))
    assert not _by_id(C.evaluate_claims(bad))[5].passed


def test_claim6_error_grows_with_distance(runs: dict[str, SimulationResult]) -> None:
    G = int(runs["COO(a)"].config["grid_size"])
    d = np.add.outer(np.arange(G), np.arange(G)).ravel()
    grows = runs["COO(a)"].states.copy()
    grows[-1] = 0.5 - 0.01 * d
    ok = _with(_with(runs, "COO(a)", states=grows), "COO(b)", states=grows)
    claim = _by_id(C.evaluate_claims(ok))[6]
    assert claim.passed
    assert claim.evidence["(a) spearman(distance, error)"] == pytest.approx(1.0)
    shrinks = grows.copy()
    shrinks[-1] = 0.5 - 0.01 * (d.max() - d)
    assert not _by_id(C.evaluate_claims(_with(ok, "COO(b)", states=shrinks)))[6].passed


def test_write_and_cli(runs: dict[str, SimulationResult], tmp_path: Path) -> None:
    files = []
    for label, r in runs.items():
        p = tmp_path / f"{label}.json"
        r.to_json(p)
        files.append(str(p))
    out_json, out_md = tmp_path / "claims.json", tmp_path / "claims.md"
    claims = C.evaluate_claims(runs)
    rc = C.main(["--results", *files, "--json", str(out_json), "--md", str(out_md)])
    assert all(c.passed for c in claims)
    assert rc == 0
    data = json.loads(out_json.read_text())
    assert data["n_claims"] == 7
    assert [c["passed"] for c in data["claims"]] == [c.passed for c in claims]
    md = out_md.read_text()
    assert "| step | P1 | P2 | J1* | J2* | J12* | phi1 | phi2 |" in md
    # a failing claim makes the command fail and name it
    bad = runs["DEC"].states.copy()
    bad[-1, 5] = 0.5
    dataclasses.replace(runs["DEC"], states=bad).to_json(tmp_path / "DEC.json")
    assert C.main(["--results", *files, "--json", str(out_json), "--md", str(out_md)]) == 1
    assert (
        C.main(
            ["--results", str(tmp_path / "nope.json"), "--json", str(out_json), "--md", str(out_md)]
        )
        == 2
    )
