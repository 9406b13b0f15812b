"""The Section V claims: each margin is positive on real runs, is scale-free, does not move at
rounding level, and turns negative when the behaviour it tests changes."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from coal.config import load_config
from coal.results import SimulationResult
from coal.simulate import ControllerBank, network_from_config, simulate
from coal.study import claims as C
from coal.study.cli import main as study_cli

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
    runs: dict[str, SimulationResult], label: str, **changes: Any
) -> dict[str, SimulationResult]:
    return {**runs, label: dataclasses.replace(runs[label], **changes)}


def test_seven_claims_in_order(runs: dict[str, SimulationResult]) -> None:
    claims = C.evaluate_claims(runs)
    assert [c.id for c in claims] == [1, 2, 3, 4, 5, 6, 7]
    assert all("criterion" in c.evidence for c in claims)
    assert all(c.quote and c.tolerance and np.isfinite(c.margin) for c in claims)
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
    assert claim.evidence["COO(b) gap fraction"] < C.CLOSE_TO_CEN
    cen, dec = runs["CEN"].accumulated_cost, runs["DEC"].accumulated_cost
    far = cen + 0.5 * (dec - cen)  # between, but not close to CEN
    assert not _by_id(C.evaluate_claims(_with(runs, "COO(a)", accumulated_cost=far)))[2].passed
    below = cen - 0.01 * (dec - cen)  # clearly below the CEN bound: not in between
    assert not _by_id(C.evaluate_claims(_with(runs, "COO(b)", accumulated_cost=below)))[2].passed
    # within one printed unit of Table I below CEN is a tie with CEN, not a violation
    tie = cen - 1.0
    assert _by_id(C.evaluate_claims(_with(runs, "COO(b)", accumulated_cost=tie)))[2].passed


def test_claims3_and_7_ordering(runs: dict[str, SimulationResult]) -> None:
    by = _by_id(C.evaluate_claims(runs))
    assert by[3].passed and by[7].passed
    a, b = runs["COO(a)"].accumulated_cost, runs["COO(b)"].accumulated_cost
    swapped = _with(_with(runs, "COO(a)", accumulated_cost=b), "COO(b)", accumulated_cost=a)
    by = _by_id(C.evaluate_claims(swapped))
    assert not by[3].passed and not by[7].passed
    # equal to within Table I's printed resolution is no ordering: both fail, not by rounding
    tied = _with(runs, "COO(b)", accumulated_cost=a - 1e-9)
    by = _by_id(C.evaluate_claims(tied))
    assert by[3].margin == pytest.approx(-1.0) and by[7].margin == pytest.approx(-1.0)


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
    states[10, 3] -= 1e-6 - 1e-10  # a solver-noise difference is not
    assert _by_id(C.evaluate_claims(_with(runs, "CIR(a)", states=states)))[4].passed
    events = list(runs["CIR(b)"].events)
    k = next(i for i, e in enumerate(events) if e.merged)
    events[k] = dataclasses.replace(
        events[k], phi1=(events[k].phi1 or 0.0) + 1.0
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
    rc = study_cli(["claims", "--results", *files, "--json", str(out_json), "--md", str(out_md)])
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
    args = ["claims", "--results", *files, "--json", str(out_json), "--md", str(out_md)]
    assert study_cli(args) == 1
    missing = str(tmp_path / "nope.json")
    assert study_cli(["claims", "--results", missing, "--json", str(out_json), "--md", "x.md"]) == 2


# --- margins: one number per claim, positive iff it holds --------------------------------


def _scale_costs(r: SimulationResult, c: float) -> SimulationResult:
    """``r`` with every cost (stage, chi, Table I, bargaining J's and shares) times ``c``."""

    def times(v: float | None) -> float | None:
        return None if v is None else c * v

    events = [
        dataclasses.replace(
            e,
            J1=c * e.J1,
            J2=c * e.J2,
            J12=c * e.J12,
            chi1=c * e.chi1,
            chi2=c * e.chi2,
            chi12=c * e.chi12,
            phi1=times(e.phi1),
            phi2=times(e.phi2),
            side_payment1=times(e.side_payment1),
            side_payment2=times(e.side_payment2),
        )
        for e in r.events
    ]
    return dataclasses.replace(
        r,
        stage_cost=c * r.stage_cost,
        coop_cost=c * r.coop_cost,
        accumulated_cost=c * r.accumulated_cost,
        accumulated_cost_with_chi=c * r.accumulated_cost_with_chi,
        events=events,
    )


def _relevel(r: SimulationResult, scale: float, offset: float) -> SimulationResult:
    """``r`` in another level unit: ``x -> scale * x + offset``, set-point and x0 included."""
    config = dict(r.config)
    config["setpoint"] = scale * float(config["setpoint"]) + offset
    config["initial_state"] = scale * float(config["initial_state"]) + offset
    return dataclasses.replace(r, config=config, states=scale * r.states + offset)


def test_margin_is_the_verdict(runs: dict[str, SimulationResult]) -> None:
    claims = C.evaluate_claims(runs)
    margins = C.claim_margins(runs)
    assert margins == {c.id: c.margin for c in claims}
    assert all(c.passed == (c.margin > 0) for c in claims)
    # the calibrated point's margins (results/claims.md), each with its own unit
    assert margins[1] == pytest.approx(1.0)  # DEC: both sides saturate (1e-16 and 1)
    assert margins[2] == pytest.approx(1 - 0.0314829 / C.CLOSE_TO_CEN, abs=1e-4)
    assert margins[3] == pytest.approx(margins[7])  # (b) vs (a) is the tightest ordering
    assert margins[4] == pytest.approx(1.0)  # CIR is bitwise COO
    assert 0.0 < margins[5] < 0.1  # the weakest: COO(b)'s two equal waves of cooperation
    assert 0.0 < margins[6] < 0.2  # COO(b): only the source node is ahead by > eta
    bad = _with(runs, "DEC", states=np.full_like(runs["DEC"].states, 0.5))
    claim = _by_id(C.evaluate_claims(bad))[1]
    assert claim.margin < 0 and not claim.passed


@settings(max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(c=st.floats(min_value=1e-3, max_value=1e3))
def test_margins_do_not_depend_on_the_cost_unit(
    runs: dict[str, SimulationResult], c: float
) -> None:
    base = C.claim_margins(runs)
    scaled = C.claim_margins({k: _scale_costs(r, c) for k, r in runs.items()})
    assert scaled == pytest.approx(base, rel=1e-9, abs=1e-9)


@settings(max_examples=10, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(scale=st.floats(min_value=0.1, max_value=10.0), offset=st.floats(-5.0, 5.0))
def test_margins_do_not_depend_on_the_level_unit(
    runs: dict[str, SimulationResult], scale: float, offset: float
) -> None:
    base = C.claim_margins(runs)
    moved = C.claim_margins({k: _relevel(r, scale, offset) for k, r in runs.items()})
    assert moved == pytest.approx(base, rel=1e-9, abs=1e-6)


@settings(max_examples=50, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(a=st.floats(0.0, 0.5), b=st.floats(0.0, 0.5))
def test_cost_margins_against_their_definition(
    runs: dict[str, SimulationResult], a: float, b: float
) -> None:
    # independent statement of claims 2, 3 and 7 in gap fractions f = (J - CEN) / (DEC - CEN)
    delta = C.TABLE_RESOLUTION
    for edge in (a - b - delta, b - delta, a - C.CLOSE_TO_CEN, b - C.CLOSE_TO_CEN):
        assume(abs(edge) > 1e-9)  # exactly at a tolerance the sign is the rounding's
    cen, dec = runs["CEN"].accumulated_cost, runs["DEC"].accumulated_cost
    costs = {"COO(a)": cen + a * (dec - cen), "COO(b)": cen + b * (dec - cen)}
    moved = {**runs, **{k: _with(runs, k, accumulated_cost=v)[k] for k, v in costs.items()}}
    m = C.claim_margins(moved, ids=[2, 3, 7])
    assert (m[2] > 0) == (max(a, b) < C.CLOSE_TO_CEN)
    assert (m[3] > 0) == (a - b > delta)
    assert (m[7] > 0) == (b > delta and a - b > delta)


def test_claim6_not_decided_at_rounding_level(runs: dict[str, SimulationResult]) -> None:
    # the failure the old check had: errors nearly flat beyond the source, one distance class
    # a hair (2.5e-9) below the previous one, while the trend is clear
    G = int(runs["COO(a)"].config["grid_size"])
    d = np.add.outer(np.arange(G), np.arange(G)).ravel()
    final = 0.5 - np.where(d == 0, 0.0, 0.004 + 1e-4 * d)
    final[d == 4] = 0.5 - (0.004 + 1e-4 * 3) + 2.5e-9  # class 4 just above (error below) class 3
    states = runs["COO(a)"].states.copy()
    states[-1] = final
    ok = _with(_with(runs, "COO(a)", states=states), "COO(b)", states=states)
    claim = _by_id(C.evaluate_claims(ok))[6]
    per_d = claim.evidence["(a) mean error / gap by distance"]
    assert per_d[4] < per_d[3]  # not monotone, as before
    assert claim.passed and claim.margin > 0.1
    # and on the real runs, a 1e-9 shift of one distance class moves the margin by < 1e-6
    for label in ("COO(a)", "COO(b)"):
        states = runs[label].states.copy()
        states[-1, d == 3] -= 1e-9
        moved = C.claim_margins(_with(runs, label, states=states), ids=[6])[6]
        assert moved == pytest.approx(C.claim_margins(runs, ids=[6])[6], abs=1e-6)


@settings(max_examples=50, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    errors=st.lists(st.floats(0.0, 0.25), min_size=16, max_size=16),
    node=st.integers(0, 15),
    eps=st.floats(-1e-9, 1e-9),
)
def test_claim6_margin_is_lipschitz(
    runs: dict[str, SimulationResult], errors: list[float], node: int, eps: float
) -> None:
    # each pair weighs clip(de / eta): moving one level by eps moves the margin <= |eps|/(eta gap)
    states = runs["COO(a)"].states.copy()
    states[-1] = 0.5 - np.asarray(errors)
    base = C.claim_margins(_with(runs, "COO(a)", states=states), ids=[6])[6]
    states[-1, node] += eps
    moved = C.claim_margins(_with(runs, "COO(a)", states=states), ids=[6])[6]
    assert abs(moved - base) <= abs(eps) / ((C.REACHED_FRACTION - C.LEVEL_NOISE) * 0.25) + 1e-15


@settings(max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(noise=st.lists(st.floats(-1e-10, 1e-10), min_size=16, max_size=16))
def test_claim6_flat_errors_fail_whatever_the_rounding(
    runs: dict[str, SimulationResult], noise: list[float]
) -> None:
    # every node at the same error up to solver noise: no trend, margin exactly 0, not a coin toss
    states = runs["COO(a)"].states.copy()
    states[-1] = 0.49 + np.asarray(noise)
    claim = _by_id(C.evaluate_claims(_with(runs, "COO(a)", states=states), ids=[6]))[6]
    assert claim.evidence["(a) concordance(distance, error)"] == 0.0
    assert claim.margin == 0.0 and not claim.passed


def test_claim1_margin_is_continuous_at_the_threshold(runs: dict[str, SimulationResult]) -> None:
    gap = 0.25
    margins = []
    for e in (0.5, 0.99, 1.01, 2.0):  # top-left final error, in units of REACHED_FRACTION
        states = runs["DEC"].states.copy()
        states[-1, 0] = 0.5 - e * C.REACHED_FRACTION * gap
        margins.append(C.claim_margins(_with(runs, "DEC", states=states), ids=[1])[1])
    assert margins[0] > margins[1] > 0 > margins[2] > margins[3]
    assert abs(margins[1]) < 0.01 and abs(margins[2]) < 0.01


def test_claim5_margin_parts(runs: dict[str, SimulationResult]) -> None:
    T = runs["COO(a)"].stage_cost.shape[0]
    never = _with(_with(runs, "COO(a)", links=_links([0] * T)), "COO(b)", links=_links([0] * T))
    claim = _by_id(C.evaluate_claims(never))[5]
    assert claim.margin == 0.0 and not claim.passed  # no cooperation: nothing falls
    falling = [max(12 - k // 3, 0) for k in range(T)]
    ok = _with(_with(runs, "COO(a)", links=_links(falling)), "COO(b)", links=_links(falling))
    late = [*falling[:-3], 0, 0, 1]  # a link enabled at the last step
    assert C.claim_margins(_with(ok, "COO(b)", links=_links(late)), ids=[5])[5] == 0.0


def test_seed_runs(runs: dict[str, SimulationResult]) -> None:
    # a sequence of runs per COO/CIR label: one per pairing seed
    twice: dict[str, C.Runs] = {
        k: [r, r] if k.startswith(("COO", "CIR")) else r for k, r in runs.items()
    }
    assert C.claim_margins(twice) == pytest.approx(C.claim_margins(runs))
    # trajectory claims: the mean of the seeds' margins
    G = int(runs["COO(a)"].config["grid_size"])
    d = np.add.outer(np.arange(G), np.arange(G)).ravel()
    shrinks = runs["COO(b)"].states.copy()
    shrinks[-1] = 0.5 - 0.01 * (d.max() - d)
    broken = dataclasses.replace(runs["COO(b)"], states=shrinks)
    one = C.claim_margins({**runs, "COO(b)": broken}, ids=[6])[6]
    mixed = C.claim_margins({**runs, "COO(b)": [runs["COO(b)"], broken]}, ids=[6])[6]
    ev = _by_id(C.evaluate_claims(runs))[6].evidence
    good_a, good_b = ev["(a) concordance(distance, error)"], ev["(b) concordance(distance, error)"]
    assert one == pytest.approx(-1.0)  # every farther node is closer to the set-point by > eta
    assert mixed == pytest.approx(min(good_a, 0.5 * (good_b - 1.0)))
    # cost claims: the margin of the seed-mean cost
    a = runs["COO(a)"]
    costs = [a.accumulated_cost - 50.0, a.accumulated_cost + 50.0]
    seeded: dict[str, C.Runs] = {
        **runs,
        "COO(a)": [dataclasses.replace(a, accumulated_cost=v) for v in costs],
    }
    assert C.claim_margins(seeded, ids=[2, 3, 7]) == pytest.approx(
        C.claim_margins(runs, ids=[2, 3, 7])
    )
    with pytest.raises(ValueError, match="pair by seed"):
        C.evaluate_claims({**runs, "COO(a)": [a, a]}, ids=[4])
