"""The robustness study's analysis (coal.study.robustness, issue 10 items 4-5).

Theory first: the Wilson interval against Newcombe's published values and an
independent implementation; the consistent set on crafted rows, at both
tolerances and on their boundaries; Morris and Sobol indices of functions whose
ranking is known. Then the bookkeeping: failed points are counted, the verdict
follows the margins, the summary is byte-stable. Last, the notebook through the
workflow on the smoke preset (slow).
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from SALib.sample import morris as morris_sample
from SALib.sample import sobol as sobol_sample
from scipy.stats import binomtest

from coal.study import stats
from coal.study.cli import main as study_cli
from coal.study.precision import DIGITS
from coal.study.robustness import plots, sets
from coal.study.robustness import points as P
from coal.study.robustness import sensitivity as SA
from coal.study.robustness import summary as S
from coal.study.robustness import verdicts as V
from coal.study.tables import Reference, load_references

REPO = Path(__file__).resolve().parents[2]
#: SALib's bootstrap as the study runs it.
SALIB: dict[str, Any] = {"confidence": V.CONFIDENCE, "seed": sets.SEED}

#: Crafted references (not the file's): round numbers make the boundaries exact.
REFS = {
    "CEN": Reference("CEN", 1.40e4, "test", 0.005),
    "DEC": Reference("DEC", 4.68e4, "test", 0.005),
    "COO(a)": Reference("COO(a)", 1.51e4, "test", 0.005),
    "COO(b)": Reference("COO(b)", 1.46e4, "test", 0.005),
}


def _row(i: int, *, status: str = "ok", margin: float = 1.0, **costs: float) -> dict[str, Any]:
    """A points.csv row at the published values unless ``costs`` says otherwise."""
    row: dict[str, Any] = {"point": i, "horizon": 10 + i % 2, "pairing": "sequential"}
    for label, col in P.TABLE1_COLUMNS.items():
        row[col] = costs.get(col, REFS[label].value)
        row[f"err_{col}"] = (row[col] - REFS[label].value) / REFS[label].value
    row["max_abs_err"] = max(abs(row[f"err_{c}"]) for c in P.TABLE1_COLUMNS.values())
    for c in P.CLAIMS:
        row[c] = margin
    if status != "ok":
        for c in (*P.TABLE1_COLUMNS.values(), *P.OUTPUTS):
            row[c] = None
    row["status"] = status
    return row


# ---------------------------------------------------------------- Wilson


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [
        # Newcombe (1998), Stat. Med. 17:857, Table I, method 3 (Wilson score)
        (81, 263, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0000, 0.1611),
        (1, 29, 0.0061, 0.1718),
    ],
)
def test_wilson_matches_newcombe(k: int, n: int, low: float, high: float) -> None:
    lo, hi = stats.wilson_interval(k, n, V.CONFIDENCE)
    assert lo == pytest.approx(low, abs=5e-5)
    assert hi == pytest.approx(high, abs=5e-5)


@pytest.mark.parametrize(("k", "n"), [(0, 1), (3, 7), (50, 100), (119, 120), (45, 45)])
def test_wilson_matches_scipy(k: int, n: int) -> None:
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert stats.wilson_interval(k, n, V.CONFIDENCE) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_wilson_edges() -> None:
    assert stats.wilson_interval(0, 10, V.CONFIDENCE)[0] == 0.0
    assert stats.wilson_interval(10, 10, V.CONFIDENCE)[1] == 1.0
    assert all(math.isnan(v) for v in stats.wilson_interval(0, 0, V.CONFIDENCE))
    with pytest.raises(ValueError, match="successes = 3, n = 2"):
        stats.wilson_interval(3, 2, V.CONFIDENCE)


# ---------------------------------------------------------------- consistent set


def test_printed_interval_is_half_a_last_digit() -> None:
    assert stats.printed_interval(1.40e4, sets.PRINTED_DIGITS) == (13950.0, 14050.0)
    assert stats.printed_interval(4.68e4, sets.PRINTED_DIGITS) == (46750.0, 46850.0)
    assert stats.printed_interval(0.0123, sets.PRINTED_DIGITS) == pytest.approx(
        (0.01225, 0.01235), rel=1e-15
    )


def test_consistent_set_membership_and_boundaries() -> None:
    cen_lo, cen_hi = stats.printed_interval(REFS["CEN"].value, sets.PRINTED_DIGITS)
    one_hi = REFS["COO(a)"].value * (1 + sets.RELATIVE_TOL)
    eps = 1e-6
    rows = [
        _row(0),  # the paper exactly: in both
        _row(1, cen=cen_hi),  # on the printed boundary: in both
        _row(2, cen=cen_lo),  # on the lower printed boundary: in both
        _row(3, cen=cen_hi + eps),  # just past it: 1 % only
        _row(4, coo_a=one_hi),  # on the 1 % boundary: 1 % only (1.51 % rounds to 1.53)
        _row(5, coo_a=one_hi * (1 + eps)),  # just past the 1 % boundary: neither
        _row(6, status="qp failed"),  # no costs: neither
        _row(7, dec=REFS["DEC"].value * 0.995),  # 0.5 % low: prints 4.66 -> 1 % only
    ]
    masks = sets.consistent_masks(P.Points.from_rows(rows), REFS)
    assert np.flatnonzero(masks["printed"]).tolist() == [0, 1, 2]
    assert np.flatnonzero(masks["within_1pct"]).tolist() == [0, 1, 2, 3, 4, 7]


def test_intervals_come_from_the_references() -> None:
    shifted = {**REFS, "CEN": Reference("CEN", 2.00e4, "test", 0.005)}
    iv = sets.tolerance_intervals(shifted)
    assert iv["printed"]["CEN"] == (19950.0, 20050.0)
    assert iv["within_1pct"]["CEN"] == pytest.approx((19800.0, 20200.0))


# ---------------------------------------------------------------- claims, failures


def test_failed_rows_are_counted_not_dropped() -> None:
    rows = [_row(i, margin=1.0 if i < 6 else -1.0) for i in range(8)]
    rows += [_row(8 + i, status="solver: infeasible") for i in range(3)]
    pts = P.Points.from_rows(rows)
    f = V.claim_fraction(pts, "claim_1")
    assert (f.n_points, f.n_failed, f.n_missing, f.n_evaluated, f.n_holds) == (11, 3, 0, 8, 6)
    assert f.fraction == pytest.approx(6 / 8)
    assert (f.bound_low, f.bound_high) == pytest.approx((6 / 11, 9 / 11))
    summary = S.build_summary(
        pts, REFS, preset="test", method="grid", parameters=["horizon"], sens=None
    )
    assert summary["n_points"] == 11 and summary["n_ok"] == 8
    assert summary["failures"] == {"solver: infeasible": 3}
    md = S.summary_markdown(summary)
    assert "failed: 3 × solver: infeasible" in md
    assert "6/8 = 75 % [41 %, 93 %] (+3 failed)" in md


def test_ok_row_without_margin_is_counted_as_missing() -> None:
    rows = [_row(0), _row(1)]
    rows[1]["claim_2"] = None
    f = V.claim_fraction(P.Points.from_rows(rows), "claim_2")
    assert (f.n_failed, f.n_missing, f.n_evaluated) == (0, 1, 1)


def _flip_points(fails_above: int | None) -> P.Points:
    """24 consistent points; claim 5 fails where horizon > ``fails_above`` (None: never)."""
    rows = []
    for i in range(24):
        r = _row(i)
        r["horizon"] = 5 + i % 8
        if fails_above is not None and r["horizon"] > fails_above:
            r["claim_5"] = -0.3
        rows.append(r)
    return P.Points.from_rows(rows)


def _verdict(pts: P.Points, claim: str = "claim_5") -> V.ClaimVerdict:
    mask = sets.consistent_masks(pts, REFS)["within_1pct"]
    stmts = {"claim_5": "Cooperation falls as the error falls."}
    return {v.claim: v for v in V.verdicts(pts, mask, ["horizon"], None, stmts)}[claim]


def test_verdict_follows_the_margins() -> None:
    holds = _verdict(_flip_points(None))
    assert holds.category == "robust"
    assert holds.sentence.startswith("Claim 5 (Cooperation falls as the error falls) is robust")
    assert "24 of 24 points of the 1 % consistent set" in holds.sentence

    fails = _verdict(_flip_points(4))  # horizon is 5..12: fails everywhere
    assert fails.category == "refuted"
    assert "does not survive" in fails.sentence and "0 of 24" in fails.sentence

    split = _verdict(_flip_points(8))  # holds for horizon 5..8, fails for 9..12
    assert split.category == "depends"
    assert split.split is not None and split.split.parameter == "horizon"
    assert split.split.where["threshold"] == 8.0
    assert "depends on an unstated choice" in split.sentence
    assert "horizon <= 8 (n = 12) and on 0 % above (n = 12)" in split.sentence
    assert len({holds.sentence, fails.sentence, split.sentence}) == 3
    # the other claims did not move
    assert _verdict(_flip_points(8), "claim_1").category == "robust"


def test_too_few_points_are_inconclusive() -> None:
    rows = [_row(i, margin=1.0 if i else -1.0) for i in range(8)]  # 7/8: [53 %, 98 %]
    v = _verdict(P.Points.from_rows(rows), "claim_1")
    assert v.category == "inconclusive" and "Too few points" in v.sentence


def test_small_consistent_set_falls_back_to_the_whole_space() -> None:
    rows = [_row(i, coo_b=2e4 if i > 2 else REFS["COO(b)"].value) for i in range(20)]
    v = _verdict(P.Points.from_rows(rows), "claim_1")
    assert v.basis == "whole space" and v.fraction.n_evaluated == 20


def test_closest_point_ignores_failed_runs() -> None:
    rows = [_row(0, cen=1.5e4), _row(1, cen=1.42e4), _row(2, status="qp failed")]
    pts = P.Points.from_rows(rows)
    point, err = sets.closest_point(pts)  # type: ignore[misc]
    assert point == 1 and err == pytest.approx(0.02 / 1.4)
    text = sets.pinning_text([], 0, (point, err))
    assert text.startswith("No point reproduces") and "(point 1) is off by 1.4 % at most." in text
    assert sets.pinning_text([], 1, (point, err)).startswith("Only one point reproduces")
    assert sets.pinning_text([], 3, (point, err)).startswith("Only 3 points reproduce")


# ---------------------------------------------------------------- pinning


def test_pinning_sees_a_pinned_and_a_free_parameter() -> None:
    rng = np.random.default_rng(1)
    rows = []
    for i in range(200):
        h, w = int(rng.integers(5, 26)), float(rng.uniform(0.01, 100))
        # Table I fits only at horizons 13-15, whatever the input weight
        r = _row(i, coo_a=REFS["COO(a)"].value * (1 if 13 <= h <= 15 else 1.1))
        r["horizon"], r["input_weight"] = h, w
        r["pairing"] = ["sequential", "random"][i % 2]
        rows.append(r)
    pts = P.Points.from_rows(rows)
    mask = sets.consistent_masks(pts, REFS)["within_1pct"]
    h = sets.pinning(pts, "horizon", mask)
    assert h.verdict == "pinned" and h.inside == [13.0, 15.0] and h.statistic > 0.5
    assert h.p_value == pytest.approx(1 / (sets.N_PERMUTATIONS + 1))
    assert sets.pinning(pts, "input_weight", mask).verdict == "free"
    pairing = sets.pinning(pts, "pairing", mask)
    assert not pairing.ordered and pairing.verdict == "free"
    assert sum(pairing.whole.values()) == 200
    pins = [h, sets.pinning(pts, "input_weight", mask)]
    text = sets.pinning_text(pins, int(mask.sum()))
    assert "pins down horizon; leaves free input_weight." in text
    assert "too few" in sets.pinning_text(pins, sets.MIN_SET_SIZE - 1)


# ---------------------------------------------------------------- sensitivity

PROBLEM = {"num_vars": 3, "names": ["x0", "x1", "x2"], "bounds": [[0.0, 1.0]] * 3}


def _linear(x: np.ndarray) -> np.ndarray:
    return 10 * x[:, 0] + x[:, 1]  # x2 inert


def _points_for(y: np.ndarray, failed: tuple[int, ...] = ()) -> P.Points:
    rows = [
        {"point": i, "status": "qp failed" if i in failed else "ok", "claim_1": v}
        for i, v in enumerate(y.tolist())
    ]
    for i in failed:
        rows[i]["claim_1"] = None
    return P.Points.from_rows(rows)


def test_morris_ranks_a_known_function() -> None:
    x = morris_sample.sample(PROBLEM, 12, num_levels=4, seed=3)
    out = SA.indices("morris", PROBLEM, x, _points_for(_linear(x)), ("claim_1",), **SALIB)
    assert out is not None
    s = out["claim_1"]
    assert [p for p, _ in s.ranking()] == ["x0", "x1", "x2"]
    # a linear function: every elementary effect is its coefficient
    assert s.indices["mu_star"] == pytest.approx([10.0, 1.0, 0.0], abs=1e-9)
    assert s.indices["sigma"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    assert (s.n_groups, s.n_dropped) == (12, 0)
    ranked = SA.influence(out)
    assert [p for p, _ in ranked] == ["x0", "x1", "x2"]
    assert [v for _, v in ranked] == pytest.approx([1.0, 0.1, 0.0], abs=1e-12)
    assert "most influential parameters are x0 (1.00), x1 (0.10)" in SA.influence_text(
        SA.influence(out), "morris"
    )


def test_morris_drops_incomplete_trajectories_and_counts_them() -> None:
    x = morris_sample.sample(PROBLEM, 12, num_levels=4, seed=3)
    y = _linear(x)
    y[5] = np.nan  # trajectory 1 (rows 4-7): an ok point without a value
    pts = _points_for(y, failed=(0, 13))  # trajectories 0 and 3: failed runs
    s = SA.indices("morris", PROBLEM, x, pts, ("claim_1",), **SALIB)["claim_1"]  # type: ignore[index]
    assert (s.n_groups, s.n_dropped) == (12, 3)
    assert s.indices["mu_star"] == pytest.approx([10.0, 1.0, 0.0], abs=1e-9)


def test_sobol_ranks_a_known_function() -> None:
    x = sobol_sample.sample(PROBLEM, 512, calc_second_order=False, seed=3)
    out = SA.indices("saltelli", PROBLEM, x, _points_for(_linear(x)), ("claim_1",), **SALIB)
    assert out is not None
    s = out["claim_1"]
    assert [p for p, _ in s.ranking()] == ["x0", "x1", "x2"]
    # variance shares of 10 x0 + x1 with uniform inputs: 100/101, 1/101, 0
    assert s.indices["S1"] == pytest.approx([100 / 101, 1 / 101, 0.0], abs=0.05)
    assert s.indices["ST"] == pytest.approx([100 / 101, 1 / 101, 0.0], abs=0.05)
    assert all(c > 0 for c in s.indices["ST_conf"][:2])


def test_designs_without_sensitivity_give_none() -> None:
    x = np.random.default_rng(0).random((8, 3))
    assert SA.indices("lhs", PROBLEM, x, _points_for(_linear(x)), **SALIB) is None
    with pytest.raises(ValueError, match="does not match"):
        SA.indices("morris", PROBLEM, x[:, :2], _points_for(_linear(x)), **SALIB)


def _laptop_rows() -> tuple[Any, list[dict[str, Any]]]:
    """The laptop preset's design, with outputs made up from its unit coordinates."""
    from coal.study.robustness.space import load_space

    space = load_space(REPO / "config" / "sweep" / "laptop.yaml")
    u = space.unit_design()
    col = {n: u[:, i] for i, n in enumerate(space.varying)}
    rows = []
    for i, p in enumerate(space.points()):
        r = _row(i)
        r.update({k: ("" if v is None else v) for k, v in p.items()})
        r["err_coo_a"] = 0.05 * col["coalition_lifetime"][i]  # lifetime drives COO(a)
        r["claim_5"] = 0.5 - col["steps"][i]  # steps decides claim 5
        rows.append(r)
    return space, rows


def test_analyse_the_laptop_design() -> None:
    space, rows = _laptop_rows()
    summary = S.analyse(space, P.Points.from_rows(rows), REFS)
    assert summary["method"] == "morris" and summary["n_points"] == len(rows)
    assert summary["sensitivity"]["err_coo_a"]["ranking"][0][0] == "coalition_lifetime"
    assert summary["sensitivity"]["claim_5"]["ranking"][0][0] == "steps"
    five = {v["claim"]: v for v in summary["verdicts"]}["claim_5"]
    assert five["split"]["parameter"] == "steps"


def test_analyse_refuses_rows_out_of_design_order() -> None:
    space, rows = _laptop_rows()
    rows[0], rows[1] = {**rows[1], "point": 0}, {**rows[0], "point": 1}
    with pytest.raises(ValueError, match=r"points\.csv row 0: "):
        S.analyse(space, P.Points.from_rows(rows), REFS)
    with pytest.raises(ValueError, match=r"points\.csv has 3 rows"):
        S.analyse(space, P.Points.from_rows(rows[:3]), REFS)


# ---------------------------------------------------------------- the summary files


def test_summary_is_byte_stable_at_the_committed_precision(tmp_path: Path) -> None:
    rows = [_row(i, margin=(-1) ** i / 3) for i in range(10)]
    pts = P.Points.from_rows(rows)
    summary = S.build_summary(pts, REFS, preset="t", method="grid", parameters=[], sens=None)
    a, b = tmp_path / "a", tmp_path / "b"
    S.write_summary(summary, a / "s.json", a / "s.md")
    S.write_summary(summary, b / "s.json", b / "s.md")
    assert (a / "s.json").read_bytes() == (b / "s.json").read_bytes()
    assert (a / "s.md").read_bytes() == (b / "s.md").read_bytes()
    text = (a / "s.json").read_text()
    assert "NaN" not in text
    floats = re.findall(r"(?<![\w.])-?\d+\.\d+(?:e[-+]?\d+)?", text)
    assert floats, "the summary holds floats"
    digits = [len(re.sub(r"e.*|[-.]", "", f).lstrip("0")) for f in floats]
    # Wilson bounds are irrational: they show that floats are cut at the committed precision
    assert max(digits) == DIGITS
    data = json.loads(text)
    assert data["claims"]["claim_1"]["whole_space"]["n_holds"] == 5


def test_read_points_refuses_a_shuffled_file(tmp_path: Path) -> None:
    path = tmp_path / "points.csv"
    rows = [_row(1), _row(0)]
    cols = list(rows[0])
    path.write_text(
        ",".join(cols)
        + "\n"
        + "\n".join(",".join("" if r[c] is None else str(r[c]) for c in cols) for r in rows)
        + "\n"
    )
    with pytest.raises(ValueError, match="'point' must be 0, 1"):
        P.read_points(path)


def test_readme_injection(tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n{S.README_START}\nold\n{S.README_END}\n\nrest\n")
    summary = tmp_path / "summary.md"
    summary.write_text("new block\n")
    stamp = tmp_path / "stamp.md"
    args = ["readme", "--section", "robustness", "--table", str(summary), "--readme", str(readme),
            "--stamp", str(stamp)]  # fmt: skip
    assert study_cli(args) == 0
    assert readme.read_text() == f"# x\n\n{S.README_START}\nnew block\n{S.README_END}\n\nrest\n"
    assert stamp.read_text() == "new block\n"


# ---------------------------------------------------------------- the figures draw the summary


def _drawn_labels(fig: Any) -> dict[str, list[str]]:
    """Parameter -> the lines drawn above its points (``[distance, verdict]`` or ``[verdict]``)."""
    return {
        str(t.get_gid()).split(":", 1)[1]: t.get_text().splitlines()
        for ax in fig.axes
        for t in ax.texts
        if str(t.get_gid()).startswith("verdict:")
    }


def _laptop_summary() -> tuple[P.Points, dict[str, Any], dict[str, Any]]:
    root = REPO / "results" / "robustness" / "laptop"
    rows = P.read_points(root / "points.csv")
    refs = load_references(REPO / "references.yaml")
    return rows, sets.consistent_masks(rows, refs), json.loads((root / "summary.json").read_text())


def test_the_consistent_set_figure_draws_the_summary_tables_verdicts() -> None:
    """figures/robustness_space.png labels each parameter as the summary's table does."""
    import matplotlib.pyplot as plt

    rows, masks, summary = _laptop_summary()
    basis = S.pinning_basis(summary)
    assert basis == "within_5pct"  # no point within 1 %: the table is on the near set
    table = {p["parameter"]: p for p in summary["pinning"][basis]}
    fig = plots.plot_consistent_set(rows, masks, summary)
    drawn = _drawn_labels(fig)
    assert {k: v[-1] for k, v in drawn.items()} == {k: p["verdict"] for k, p in table.items()}
    assert {k: v[0] for k, v in drawn.items()} == {
        k: f"{p['statistic']:.2f}" for k, p in table.items()
    }
    assert sorted(k for k, p in table.items() if p["verdict"] == "pinned") == [
        "bargaining_period",
        "table_cost",
    ]  # issue 18: the figure called every parameter undetermined
    md = (REPO / "results" / "robustness" / "laptop" / "summary.md").read_text()
    for name, p in table.items():  # the Markdown table, row by row
        assert re.search(rf"^\| `{name}` \|.*\| {p['verdict']} \|$", md, re.M), name
    assert {ax.get_xlabel() for ax in fig.axes[:3]} == {"horizon"}
    plt.close(fig)


def test_the_consistent_set_figure_follows_the_summary_to_the_1pct_set() -> None:
    """With enough points within 1 %, table and figure both show the 1 % set's verdicts."""
    import matplotlib.pyplot as plt

    rows, masks, summary = _laptop_summary()
    summary["consistent_set"]["within_1pct"]["n"] = sets.MIN_SET_SIZE
    summary["pinning"]["within_1pct"] = [
        {**p, "verdict": "constrained", "statistic": 0.42}
        for p in summary["pinning"]["within_5pct"]
    ]
    assert S.pinning_basis(summary) == "within_1pct"
    fig = plots.plot_consistent_set(rows, masks, summary)
    assert set(map(tuple, _drawn_labels(fig).values())) == {("0.42", "constrained")}
    assert "| constrained |" in S.summary_markdown(summary)
    plt.close(fig)


def test_the_heat_maps_x_axis_is_a_parameter_the_design_varies() -> None:
    rows = P.Points.from_rows(
        [
            {
                "point": i,
                "horizon": 8,
                "steps": 16 + 8 * (i % 2),
                "pairing": "random",
                "status": "ok",
            }
            for i in range(4)
        ]
    )
    smoke = {"parameters": ["steps", "coalition_lifetime", "pairing"]}
    assert plots.heatmap_x(rows, smoke, exclude=("coalition_lifetime", "pairing")) == "steps"
    laptop = {"parameters": ["steps", "horizon", "pairing"]}
    assert plots.heatmap_x(rows, laptop, exclude=("pairing",)) == "horizon"


# ---------------------------------------------------------------- through the workflow


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["smoke", "laptop"])
def test_the_documented_robustness_commands_leave_a_fresh_clone_clean(
    preset: str, tmp_path: Path
) -> None:
    """`snakemake -j2 robustness [--config sweep=smoke]` in a fresh clone: `git status` clean.

    laptop is committed whole (its wall times are a log), smoke is ignored whole.
    """
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True, timeout=300)
    env = {k: v for k, v in os.environ.items() if not k.startswith("SNAKEMAKE")}
    env["PYTHONPATH"] = str(clone / "src")
    env["JUPYTER_PATH"] = str(Path(sys.prefix) / "share" / "jupyter")
    config = [] if preset == "laptop" else ["--config", f"sweep={preset}"]
    proc = subprocess.run(
        [sys.executable, "-m", "snakemake", "-j2", "robustness", *config],
        cwd=clone,
        env=env,
        capture_output=True,
        text=True,
        timeout=3600,
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    for path in (
        f"results/robustness/{preset}/summary.json",
        f"results/notebooks/robustness_{preset}.html",
        f"results/logs/sweep_{preset}.timings.csv",
    ):
        assert (clone / path).is_file(), path
    status = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=all"],
        cwd=clone,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert status == "", status


@pytest.mark.slow
def test_notebook_runs_on_the_smoke_preset(tmp_path: Path) -> None:
    """`snakemake robustness --config sweep=smoke` in a copy: summary, figures, HTML."""
    ignore = shutil.ignore_patterns(
        ".git", ".venv", ".snakemake", "results", "figures", "__pycache__", ".*_cache"
    )
    root = tmp_path / "repo"
    shutil.copytree(REPO, root, ignore=ignore)
    env = {k: v for k, v in os.environ.items() if not k.startswith("SNAKEMAKE")}
    env["PYTHONPATH"] = str(root / "src")
    env["JUPYTER_PATH"] = str(Path(sys.prefix) / "share" / "jupyter")
    readme = (root / "README.md").read_text()
    proc = subprocess.run(
        [sys.executable, "-m", "snakemake", "-j2", "--config", "sweep=smoke", "--", "robustness"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    out = root / "results" / "robustness" / "smoke"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["preset"] == "smoke"
    assert summary["n_points"] == len((out / "points.csv").read_text().splitlines()) - 1
    assert len(summary["verdict"]) == 7
    for name in ("robustness_space.png", "robustness_claims.png", "sensitivity.png"):
        assert (out / "figures" / name).stat().st_size > 0
    assert (root / "results" / "notebooks" / "robustness_smoke.html").stat().st_size > 0
    # a smoke run writes neither the committed figures nor the README
    assert not (root / "figures" / "sensitivity.png").exists()
    assert (root / "README.md").read_text() == readme
