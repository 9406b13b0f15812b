"""The seven claims of Sec. V: each margin fails where the claim fails and holds where it holds."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coal.config import load_config
from coal.results import SimulationResult
from coal.scheme import SCHEMES, Scheme
from coal.simulate import ControllerBank, network_from_config, simulate
from coal.study import claims as C
from coal.study.claims.classify import box_minimum, classify
from coal.study.claims.costs import LOOSEST_TOLERANCE, box_extremes, gap_fraction
from coal.study.claims.trajectory import cooperation_margin, distance_margin
from coal.study.cli import main as study_cli
from coal.study.tables import REFERENCES_PATH, load_references

REF = {k: v.value for k, v in load_references(REFERENCES_PATH).items()}
COO_A, COO_B = Scheme("coo", "a"), Scheme("coo", "b")


@pytest.fixture(scope="module")
def runs() -> dict[Scheme, SimulationResult]:
    config = load_config()
    bank = ControllerBank(network_from_config(config), config)
    return {s: simulate(config, s, bank=bank) for s in SCHEMES}


def _by_id(claims: list[C.Claim]) -> dict[int, C.Claim]:
    return {c.id: c for c in claims}


def _with(runs: dict[Scheme, Any], scheme: Scheme, **changes: Any) -> dict[Scheme, Any]:
    return {**runs, scheme: dataclasses.replace(runs[scheme], **changes)}


def _links(counts: list[int]) -> list[list[tuple[int, int]]]:
    return [[(0, 1)] * n for n in counts]


def test_registry_and_order(runs: dict[Scheme, SimulationResult]) -> None:
    claims = C.evaluate_claims(runs)
    assert [c.id for c in claims] == list(range(1, 8))
    assert all(isinstance(s, Scheme) for spec in C.CLAIMS.values() for s in spec.needs)
    # labels parse at the boundary: the same margins
    by_label = {s.label: r for s, r in runs.items()}
    assert C.claim_margins(by_label) == C.claim_margins(runs)


def test_default_point_verdicts(runs: dict[Scheme, SimulationResult]) -> None:
    m = C.claim_margins(runs)
    assert m[1] > 0 and m[4] > 0  # identities of the implementation
    assert m[2] > 0 and m[3] > 0 and m[7] > 0  # forced by Table I within 1 %
    assert m[5] < 0  # COO(a)'s far nodes stay 50 % off: the set-point is never reached
    assert m[6] < 0  # COO(b)'s errors at 1-6 hops span 8e-5 of the gap: no real gradient


def test_missing_result_is_refused(runs: dict[Scheme, SimulationResult]) -> None:
    with pytest.raises(ValueError, match="missing: DEC"):
        C.evaluate_claims({s: r for s, r in runs.items() if s != Scheme("dec")})


# --- claim 6 ------------------------------------------------------------------------------


def test_claim6_fails_on_dec(runs: dict[Scheme, SimulationResult]) -> None:
    dec = runs[Scheme("dec")]
    as_coo = {**runs, COO_A: dec, COO_B: dec}
    assert C.claim_margins(as_coo, ids=[6])[6] <= 0.0


def test_claim6_gradient_and_permuted_control(runs: dict[Scheme, SimulationResult]) -> None:
    d = runs[COO_A].network.hop_distance
    gradient = 0.05 * d.astype(float)  # final error rises 5 % of the gap per hop
    assert distance_margin(d, gradient)[0] > 0.5
    perm = d.copy()
    perm[d > 0] = (d.max() + 1 - d)[d > 0]  # distances permuted among the other nodes
    assert distance_margin(perm, gradient)[0] < 0
    rng = np.random.default_rng(0)
    shuffled = d.copy()
    shuffled[d > 0] = rng.permutation(d[d > 0])
    assert distance_margin(shuffled, gradient)[0] < distance_margin(d, gradient)[0]
    # the source node alone makes no gradient: 0 at the source, flat 1 % elsewhere
    flat = np.where(d == 0, 0.0, 0.02)
    assert distance_margin(d, flat)[0] <= 0
    # a rise below the stated resolution fails
    assert distance_margin(d, 0.02 + 1e-4 * d)[0] < 0
    # through the registry: constructed final states
    states = runs[COO_B].states.copy()
    states[-1] = 0.5 - 0.25 * gradient
    ok = _with(_with(runs, COO_B, states=states), COO_A, states=states)
    assert C.claim_margins(ok, ids=[6])[6] > 0


# --- claim 5 ------------------------------------------------------------------------------


def _settling(r: SimulationResult, settle_at: int) -> np.ndarray:
    T = r.states.shape[0] - 1
    frac = np.clip(1.0 - np.arange(T + 1) / settle_at, 0.0, 1.0)
    return 0.5 - 0.25 * frac[:, None] * np.ones(r.states.shape[1])


def test_claim5_fails_when_links_persist(runs: dict[Scheme, SimulationResult]) -> None:
    r = runs[COO_B]
    T = r.states.shape[0] - 1
    states = _settling(r, 30)  # the error falls to 0 at step 30
    falling = [max(15 - k // 2, 0) for k in range(T)]  # links gone by step 30
    good = dataclasses.replace(r, states=states, links=_links(falling))
    assert cooperation_margin(good)[0] > 0
    persist = [*falling[:30], *([2] * (T - 30))]  # links stay after the error has fallen
    bad = dataclasses.replace(r, states=states, links=_links(persist))
    assert persist[-1] == 2 and cooperation_margin(bad)[0] < 0
    # no link at the last step is not enough: links at steps 35-48
    late = [*falling[:35], *([1] * (T - 36)), 0]
    assert cooperation_margin(dataclasses.replace(r, states=states, links=_links(late)))[0] < 0
    # the error must fall: links gone but the error stays at 50 %
    stuck = dataclasses.replace(r, states=_settling(r, 10**6), links=_links(falling))
    assert cooperation_margin(stuck)[0] < 0


# --- claims 2, 3, 7 -----------------------------------------------------------------------


def test_claim3_ignores_chi_and_claim7_follows_table_cost(
    runs: dict[Scheme, SimulationResult],
) -> None:
    a = runs[COO_A]
    config = {**a.config, "table_cost": "stage_plus_chi"}
    chi_heavy = _with(runs, COO_A, config=config, accumulated_cost_with_chi=1.0e6)
    base = C.claim_margins(runs)
    moved = C.claim_margins(chi_heavy)
    assert moved[3] == base[3]  # performance: eq. (16) without chi
    assert moved[7] < 0 < base[7]  # the table as read: chi puts COO(a) above DEC
    # stage costs equal: claim 3 fails whatever chi does
    b = runs[COO_B]
    equal = _with(runs, COO_A, accumulated_cost=b.accumulated_cost)
    assert C.claim_margins(equal, ids=[3])[3] == -1.0


def test_claim2_tolerance_from_the_paper() -> None:
    # F is the largest gap fraction of COO(a) with Table I read to the loosest tolerance
    hi = box_extremes(REF, LOOSEST_TOLERANCE, lambda c, d, a, b: gap_fraction(a, c, d))[1]
    assert C.CLOSE_TO_CEN == hi
    f_paper = gap_fraction(REF["COO(a)"], REF["CEN"], REF["DEC"])
    assert f_paper < C.CLOSE_TO_CEN < 0.1


@pytest.mark.parametrize(
    ("f", "holds"), [(0.02, True), (0.05, True), (0.055, False), (-0.001, True), (-0.004, False)]
)
def test_claim2_margin_sign(runs: dict[Scheme, SimulationResult], f: float, holds: bool) -> None:
    cen, dec = runs[Scheme("cen")].accumulated_cost, runs[Scheme("dec")].accumulated_cost
    cost = cen + f * (dec - cen)
    moved = _with(_with(runs, COO_A, accumulated_cost=cost), COO_B, accumulated_cost=cost)
    assert (C.claim_margins(moved, ids=[2])[2] > 0) is holds


# --- classification -----------------------------------------------------------------------


def test_classes() -> None:
    stage = C.claim_classes(0.01, "stage")
    assert stage == {
        1: "identity",
        2: "implied",
        3: "implied",
        4: "identity",
        5: "informative",
        6: "informative",
        7: "implied",
    }
    # under stage_plus_chi the table does not report the stage cost: claim 3 is not forced
    assert C.claim_classes(0.01, "stage_plus_chi")[3] == "informative"
    # a box wide enough lets Table I's entries tie: nothing is implied
    assert classify(C.CLAIMS[3], 0.05, ("stage",))["stage"] == "informative"


_box = st.floats(-0.01, 0.01, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(_box, _box, _box, _box)
def test_claims_2_3_7_implied_in_the_one_percent_box(
    ec: float, ed: float, ea: float, eb: float
) -> None:
    c, d = REF["CEN"] * (1 + ec), REF["DEC"] * (1 + ed)
    a, b = REF["COO(a)"] * (1 + ea), REF["COO(b)"] * (1 + eb)
    for i in (2, 3, 7):
        spec = C.CLAIMS[i]
        assert spec.box is not None
        m = spec.box(c, d, a, b, "stage")
        lower = box_minimum(spec, 0.01, "stage")
        assert m is not None and lower is not None
        assert m >= lower - 1e-12 > 0


# --- seeds --------------------------------------------------------------------------------


def test_random_pairing_claims_are_seed_averages(runs: dict[Scheme, SimulationResult]) -> None:
    a, b = runs[COO_A], runs[COO_B]
    cen = runs[Scheme("cen")].accumulated_cost
    a2 = dataclasses.replace(a, accumulated_cost=cen)  # seed 2: COO(a) at CEN
    states = b.states.copy()
    d = b.network.hop_distance
    states[-1] = 0.5 - 0.25 * 0.05 * d
    b2 = dataclasses.replace(b, states=states)
    one = C.claim_margins(runs)
    two = C.claim_margins({**runs, COO_A: a2, COO_B: b2})
    both = C.claim_margins(
        {
            **runs,
            COO_A: [a, a2],
            COO_B: [b, b2],
            Scheme("cir", "a"): [runs[Scheme("cir", "a")]] * 2,
            Scheme("cir", "b"): [runs[Scheme("cir", "b")]] * 2,
        }
    )
    for i in (2, 3, 5, 6, 7):
        assert both[i] == pytest.approx(0.5 * (one[i] + two[i]))
    ev = _by_id(C.evaluate_claims({**runs, COO_A: [a, a2], COO_B: [b, b2]}, ids=[6]))[6].evidence
    assert ev["seeds"] == 2 and len(ev["margin per seed"]) == 2
    with pytest.raises(ValueError, match="pair by seed"):
        C.evaluate_claims({**runs, COO_A: [a, a]}, ids=[4])
    # seed summaries feed the cost claims per seed
    summaries = {
        COO_A: {"table_cost": "stage", "accumulated_cost": [a.accumulated_cost, cen]},
        COO_B: {"table_cost": "stage", "accumulated_cost": [b.accumulated_cost] * 2},
    }
    assert C.claim_margins(runs, summaries, ids=[3])[3] == pytest.approx(
        0.5 * (one[3] + C.claim_margins({**runs, COO_A: a2}, ids=[3])[3])
    )


def test_margins_do_not_depend_on_the_cost_unit(runs: dict[Scheme, SimulationResult]) -> None:
    scaled = {
        s: dataclasses.replace(
            r,
            accumulated_cost=3.0 * r.accumulated_cost,
            accumulated_cost_with_chi=3.0 * r.accumulated_cost_with_chi,
        )
        for s, r in runs.items()
    }
    m0, m1 = C.claim_margins(runs, ids=[2, 3, 7]), C.claim_margins(scaled, ids=[2, 3, 7])
    assert m1 == pytest.approx(m0, rel=1e-12)


# --- report and command line --------------------------------------------------------------


def test_write_and_cli(runs: dict[Scheme, SimulationResult], tmp_path: Path) -> None:
    files = []
    for s, r in runs.items():
        p = tmp_path / f"{s.run_id}.json"
        r.to_json(p)
        files.append(str(p))
    out_json, out_md = tmp_path / "claims.json", tmp_path / "claims.md"
    args = ["claims", "--results", *files, "--json", str(out_json), "--md", str(out_md)]
    assert study_cli(args) == 0  # informative claims 5 and 6 fail: findings, not errors
    data = json.loads(out_json.read_text())
    assert data["n_claims"] == 7 and data["classes"]["6"] == "informative"
    assert [c["passed"] for c in data["claims"]] == [c.passed for c in C.evaluate_claims(runs)]
    assert "| step | P1 | P2 | J1* | J2* | J12* | phi1 | phi2 |" in out_md.read_text()
    # a failing identity makes the command fail
    bad = runs[Scheme("dec")].states.copy()
    bad[-1, 5] = 0.5
    dataclasses.replace(runs[Scheme("dec")], states=bad).to_json(tmp_path / "dec.json")
    assert study_cli(args) == 1
    missing = str(tmp_path / "nope.json")
    assert study_cli(["claims", "--results", missing, "--json", str(out_json), "--md", "x.md"]) == 2
