"""Calibration: objective math, the closed forms behind the starting point, the search plumbing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coal.config import Config, load_config
from coal.simulate import simulate
from coal.study import calibration as cal


def test_relative_errors_signed_and_exact() -> None:
    table = {"CEN": 14140.0, "DEC": 46800.0, "COO(a)": 14949.0, "COO(b)": 14600.0}
    err = cal.relative_errors(table)
    assert err["CEN"] == pytest.approx(0.01)
    assert err["DEC"] == 0.0
    assert err["COO(a)"] == pytest.approx(-0.01)
    assert err["COO(b)"] == 0.0


def test_relative_errors_rejects_unknown_entry() -> None:
    with pytest.raises(KeyError):
        cal.relative_errors({"COO(c)": 1.0})


def test_objective_max_and_rms() -> None:
    errors = {"CEN": 0.03, "DEC": -0.04, "COO(a)": 0.0, "COO(b)": 0.0}
    assert cal.objective(errors, "max") == pytest.approx(0.04)
    assert cal.objective(errors, "rms") == pytest.approx(math.sqrt((0.03**2 + 0.04**2) / 4))
    # the sign must not matter: a -1% miss is as bad as a +1% miss
    flipped = {k: -v for k, v in errors.items()}
    assert cal.objective(flipped, "max") == cal.objective(errors, "max")


def test_objective_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="kind"):
        cal.objective({"CEN": 0.1}, "mean")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="empty"):
        cal.objective({})


def test_grid_is_cartesian_product() -> None:
    pts = cal.grid(horizon=[5, 10], pairing=["random", "sequential", "imbalance"])
    assert len(pts) == 6
    assert {"horizon": 10, "pairing": "imbalance"} in pts
    assert len({tuple(sorted(p.items())) for p in pts}) == 6


def test_dec_estimate_closed_form() -> None:
    # 15 nodes at 0.25 below the set-point for 50 steps with q = 1000
    assert cal.dec_estimate(1000.0, 50) == pytest.approx(15 * 1000 * 0.0625 * 50)


def test_cen_estimate_closed_form() -> None:
    # s = 0.1: the deficit 4 - 0.1 k falls to 0 at k = 40; sum_{j=1}^{40} (0.1 j)^2 = 221.4
    assert cal.cen_estimate(1000.0, 0.1, 50) == pytest.approx(1000 * 221.4 / 16)
    # more water per step can only make CEN cheaper
    assert cal.cen_estimate(1000.0, 0.2, 50) < cal.cen_estimate(1000.0, 0.1, 50)


def test_physical_start_inverts_the_closed_forms() -> None:
    start = cal.physical_start(50)
    q, s = start["state_weight"], start["water_per_step"]
    assert cal.dec_estimate(q, 50) == pytest.approx(cal.PAPER_TABLE1["DEC"])
    assert cal.cen_estimate(q, s, 50) == pytest.approx(cal.PAPER_TABLE1["CEN"], rel=1e-6)
    # CEN/DEC ~ 0.3 means the pump needs ~81% of the run to bring in the 4 missing units
    assert 0.75 < start["fill_steps"] / 50 < 0.85


def test_closed_forms_predict_the_simulation() -> None:
    # The estimates neglect only input costs and DEC's top-left transient.
    c = load_config(overrides={"state_weight": 998.4, "source_max": 0.0986, "input_weight": 1.0})
    cen = simulate(c, "cen").accumulated_cost
    dec = simulate(c, "dec").accumulated_cost
    assert cen == pytest.approx(cal.cen_estimate(998.4, 0.0986, c.steps), rel=2e-3)
    assert dec == pytest.approx(cal.dec_estimate(998.4, c.steps), rel=3e-3)


def _small_base() -> Config:
    return load_config(
        overrides={
            "grid_size": 2,
            "steps": 8,
            "horizon": 3,
            "source_max": 0.2,
            "coalition_lifetime": 3,
        }
    )


def test_evaluate_point_deterministic_pairing_runs_once() -> None:
    ev = cal.evaluate_point(_small_base(), {"pairing": "sequential"}, seeds=range(5))
    assert ev.seeds == (0,)
    assert all(len(v) == 1 for v in ev.per_seed.values())
    assert all(s == 0.0 for s in ev.spread.values())
    assert ev.errors == cal.relative_errors(ev.table)
    assert ev.table["CEN"] <= ev.table["COO(b)"] <= ev.table["DEC"]


def test_evaluate_point_random_pairing_averages_seeds() -> None:
    base = _small_base()
    ev = cal.evaluate_point(base, {"pairing": "random"}, seeds=[0, 1, 2], entries=("COO(a)",))
    assert ev.seeds == (0, 1, 2)
    assert ev.table["COO(a)"] == pytest.approx(np.mean(ev.per_seed["COO(a)"]))
    singles = [
        simulate(base.replace(pairing="random", seed=s), "coo", "a").table_cost for s in (0, 1, 2)
    ]
    assert ev.per_seed["COO(a)"] == pytest.approx(singles, rel=1e-12)


@pytest.mark.slow
def test_evaluate_points_parallel_matches_serial() -> None:
    base = _small_base()
    pts = [{"horizon": 2}, {"horizon": 4}]
    serial = cal.evaluate_points(base, pts, entries=("CEN", "DEC"), processes=1)
    parallel = cal.evaluate_points(base, pts, entries=("CEN", "DEC"), processes=2)
    for a, b in zip(serial, parallel, strict=True):
        assert a.overrides == b.overrides
        assert a.table == pytest.approx(b.table, rel=1e-12)


def test_refine_keeps_improvements_only() -> None:
    base = _small_base()
    start = cal.evaluate_point(base, {"horizon": 3, "pairing": "sequential"}, entries=cal.LABELS)
    best, evaluated = cal.refine(base, start, {"horizon": [2, 4]}, processes=1, min_gain=0.0)
    assert len(evaluated) == 2
    assert cal.rank_key(best) <= cal.rank_key(start)
    assert cal.rank_key(best) == min(cal.rank_key(e) for e in [start, *evaluated])
    # a gain below min_gain is not taken: the start point is kept
    kept, _ = cal.refine(base, start, {"horizon": [2, 4]}, processes=1, min_gain=10.0)
    assert kept is start or cal.rank_key(kept)[0] < cal.rank_key(start)[0]


def test_rank_key_puts_feasible_points_first() -> None:
    def point(err: float, claims: dict[str, bool]) -> cal.PointEvaluation:
        table = {k: v * (1 + err) for k, v in cal.PAPER_TABLE1.items()}
        return cal.PointEvaluation({}, table, {}, {}, (0,), cal.relative_errors(table), {}, claims)

    good_fit_bad_claims = point(0.001, {"5": False, "6": True})
    worse_fit_good_claims = point(0.004, {"5": True, "6": True})
    unscreened = point(0.0, {})
    assert worse_fit_good_claims.feasible and not good_fit_bad_claims.feasible
    assert not unscreened.feasible
    ranked = sorted([good_fit_bad_claims, unscreened, worse_fit_good_claims], key=cal.rank_key)
    assert ranked[0] is worse_fit_good_claims
    assert ranked[1] is unscreened  # 0.0 misfit beats 0.001 among the infeasible
    assert good_fit_bad_claims.score() == pytest.approx(0.001)


def test_evaluate_point_screens_claims() -> None:
    ev = cal.evaluate_point(_small_base(), {"pairing": "sequential"})
    assert set(ev.claims) == {str(i) for i in cal.SCREENED_CLAIMS}
    cen_dec = cal.evaluate_point(_small_base(), {}, entries=("CEN", "DEC"))
    assert cen_dec.claims == {} and not cen_dec.feasible


def test_calibrated_point_reproduces_table1_within_half_percent() -> None:
    # regression on the notebook's chosen set: one parameter set for all four entries
    chosen = {
        "sampling_time": 1.0,
        "horizon": 14,
        "input_weight": 1.0,
        "bargaining_period": 1,
        "state_weight": 998.4,
        "source_max": 0.0986,
        "input_max": None,
        "steps": 50,
        "coalition_lifetime": 6,
        "standing_chi": "zero",
        "table_cost": "stage",
        "pairing": "sequential",
    }
    ev = cal.evaluate_point(load_config(), chosen)
    assert ev.score("max") <= 0.005, ev.errors
    # the identity and the claims Table I forces hold; the informative claims 5 and 6 fail
    # there (COO(a)'s far nodes never settle; COO(b)'s errors have no gradient beyond 1 %)
    assert ev.claims == {"1": True, "2": True, "3": True, "5": False, "6": False, "7": True}
    assert not ev.feasible


def test_paper_table1_reads_the_given_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from coal.study.tables import REFERENCES_PATH

    text = REFERENCES_PATH.read_text().replace("value: 1.40e+4", "value: 1.41e+4")
    (tmp_path / "refs.yaml").write_text(text)
    assert cal.paper_table1(tmp_path / "refs.yaml")["CEN"] == 14100.0
    assert cal.PAPER_TABLE1["CEN"] != 14100.0  # the packaged one is untouched
    swapped = text.replace("  CEN:", "  XEN:")
    (tmp_path / "bad.yaml").write_text(swapped)
    with pytest.raises(ValueError, match=r"entries \['XEN'.*Table I has \['CEN'"):
        cal.paper_table1(tmp_path / "bad.yaml")


@pytest.mark.slow
def test_the_notebook_takes_its_numbers_from_the_references_parameter(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    from coal.study.tables import REFERENCES_PATH

    repo = Path(__file__).resolve().parents[2]
    refs = tmp_path / "refs.yaml"
    refs.write_text(REFERENCES_PATH.read_text().replace("value: 4.68e+4", "value: 4.70e+4"))
    out = tmp_path / "calibration.json"
    env = {**os.environ, "JUPYTER_PATH": str(Path(sys.prefix) / "share" / "jupyter"),
           "JUPYTER_PLATFORM_DIRS": "1", "MPLBACKEND": "Agg"}  # fmt: skip
    subprocess.run(
        [sys.executable, "-m", "papermill", "-k", "coal", "--no-progress-bar",
         str(repo / "notebooks/calibration.ipynb"), str(tmp_path / "out.ipynb"),
         "-p", "quick", "True", "-p", "n_seeds", "1", "-p", "processes", "1",
         "-p", "out_json", str(out), "-p", "references", str(refs)],
        check=True, capture_output=True, cwd=tmp_path, env=env, timeout=600,
    )  # fmt: skip
    record = json.loads(out.read_text())
    assert record["reference"]["DEC"] == 47000.0
    dec = record["table"]["DEC"]
    # The record is written at 6 significant digits: DEC ~ 4.7e4 to +-0.05, i.e. 1.1e-6 in the
    # relative error; the paper's 4.68e4 would put it 4.3e-3 away.
    assert record["relative_errors"]["DEC"] == pytest.approx(dec / 47000.0 - 1, abs=2e-6)


def test_the_committed_record_is_byte_stable() -> None:
    """results/calibration.json holds no wall time and every float at the committed precision,
    so a rerun of the rule rewrites it byte for byte (a float printed with every digit, or a
    runtime, would dirty the tree on every run and on every CPU)."""
    import json
    from pathlib import Path

    from coal.study.precision import stable_json

    path = Path(__file__).resolve().parents[2] / "results" / "calibration.json"
    text = path.read_text()
    record = json.loads(text)
    assert not [k for k in record if "runtime" in k or k.endswith("_s")], sorted(record)
    assert stable_json(record) == text
