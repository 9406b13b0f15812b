"""The robustness sweep's sampler (coal.study.robustness.sweep, `coal sweep`, the sweep rules).

The default point's row must equal the main pipeline's Table I and claims; a
point whose QP fails is kept as a row; runs are shared inside a batch without
changing any number; and the workflow's merged ``points.csv`` is byte-identical
whatever the chunk size, ``-j`` or a SIGKILL halfway.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml

import coal.study.batch as batch_engine
from coal.cli import main as coal_main
from coal.config import load_config
from coal.mpc import SolverError
from coal.scheme import Scheme
from coal.study.robustness.points import (
    COLUMNS,
    ENTRIES,
    format_value,
    merge_chunks,
    read_rows,
    write_rows,
)
from coal.study.robustness.space import SpaceError, load_space
from coal.study.robustness.sweep import Batch, parse_selection, run_points, run_sweep
from coal.study.tables import load_references
from conftest import PY, REPO_COPY_IGNORE, run_snakemake, workflow_env

REPO = Path(__file__).resolve().parents[2]
REFS = REPO / "references.yaml"
#: Short runs for the unit tests (plumbing, not the paper's numbers).
SHORT = {"steps": 12, "horizon": 6}


def _space(tmp_path: Path, parameters: dict, **top: object) -> Path:
    body = {"method": "grid", "samples": 1, "mode": "free", "references": str(REFS), **top}
    body["parameters"] = parameters
    p = tmp_path / "space.yaml"
    p.write_text(yaml.safe_dump(body, sort_keys=False))
    return p


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


# ---------------------------------------------------------------- formatting, selection


def test_cells_are_written_at_the_committed_precision() -> None:
    assert format_value(14004.991211194936) == "14005"
    assert format_value(1 / 3) == "0.333333"
    assert format_value(-0.0039571187489) == "-0.00395712"
    assert format_value(3e-13) == format_value(-3e-13) == "0"  # rounding level: zero
    assert format_value(1.0) == "1"
    assert format_value(None) == ""
    assert format_value(True) == "true"
    assert format_value(math.nan) == "nan"
    assert format_value(7) == "7" and format_value("random") == "random"


@pytest.mark.parametrize("n", [0, 1, 7, 120])
@pytest.mark.parametrize("k", [1, 3, 10])
def test_chunks_partition_the_points_in_order(n: int, k: int) -> None:
    got = [i for c in range(k) for i in parse_selection(n, chunk=f"{c}/{k}")]
    assert got == list(range(n))
    sizes = [len(parse_selection(n, chunk=f"{c}/{k}")) for c in range(k)]
    assert max(sizes) - min(sizes) <= 1


def test_point_ranges_are_half_open_and_clipped() -> None:
    assert list(parse_selection(10, points="2:5")) == [2, 3, 4]
    assert list(parse_selection(10, points="8:50")) == [8, 9]
    assert list(parse_selection(10, points=":3")) == [0, 1, 2]


@pytest.mark.parametrize(
    ("points", "chunk", "words"),
    [
        ("5:2", None, "--points"),
        ("x:3", None, "--points"),
        ("3", None, "--points"),
        (None, "3/3", "--chunk"),
        (None, "0/0", "--chunk"),
        (None, "a/b", "--chunk"),
        ("0:1", "0/1", "together"),
    ],
)
def test_bad_selections_are_refused(points: str | None, chunk: str | None, words: str) -> None:
    with pytest.raises(SpaceError, match=words):
        parse_selection(10, points, chunk)


# ---------------------------------------------------------------- the default point


def test_the_default_points_row_is_the_pipelines_table1_and_claims(tmp_path: Path) -> None:
    table = json.loads((REPO / "results/table1.json").read_text())
    claims = json.loads((REPO / "results/claims.json").read_text())
    out = tmp_path / "one.csv"
    assert coal_main(["sweep", "--space", str(_space(tmp_path, {})), "--out", str(out)]) == 0
    (row,) = _rows(out)
    assert row["status"] == "ok" and row["point"] == "0"
    default = load_config().to_dict()
    for key, value in default.items():
        assert row[key] == format_value(value), key
    by_run = {r["run"]: r for r in table["rows"]}
    for col in ("cen", "dec", "coo_a", "coo_b"):
        assert row[col] == format_value(by_run[col]["reproduced"]), col
        assert row[f"err_{col}"] == format_value(by_run[col]["rel_diff"]), col
    for col in ("coo_a", "coo_b"):
        assert row[f"{col}_std"] == format_value(by_run[col]["std"])
    assert float(row["max_abs_err"]) == max(abs(float(row[f"err_{c}"])) for c in ENTRIES)
    if "margins" in claims:  # the claims' own margins (coal.study.claims.claim_margins)
        for i, m in claims["margins"].items():
            assert row[f"claim_{i}"] == format_value(float(m)), i
    for c in claims["claims"]:
        assert (float(row[f"claim_{c['id']}"]) > 0) == c["passed"], c["id"]


def test_errors_are_against_references_yaml(tmp_path: Path) -> None:
    refs = load_references(REFS)
    (row,) = run_sweep(load_space(_space(tmp_path, SHORT)))
    for col, label in (("cen", "CEN"), ("dec", "DEC"), ("coo_a", "COO(a)"), ("coo_b", "COO(b)")):
        assert row[f"err_{col}"] == (row[col] - refs[label].value) / refs[label].value
    assert row["max_abs_err"] == max(abs(row[f"err_{c}"]) for c in ENTRIES)


# ---------------------------------------------------------------- sharing inside a batch


def test_runs_that_read_the_same_inputs_are_simulated_once(tmp_path: Path) -> None:
    base = load_config(overrides=SHORT)
    configs = {
        0: base,
        1: base.replace(table_cost="stage_plus_chi"),  # no run reads table_cost
        2: base.replace(coalition_lifetime=3),  # CEN and DEC do not read the lifetime
        3: base.replace(seed=5),  # sequential pairing does not read the seed
    }
    batch = Batch(REFS, range(3))
    rows = run_points(configs, batch)
    assert batch.n_simulations == 6 + 4  # CEN, DEC, COO(a|b), CIR(a|b); then COO and CIR again
    assert batch.n_banks == 1
    # sharing changes no number: each point alone, in its own batch
    for i, c in configs.items():
        (alone,) = run_points({i: c}, Batch(REFS, range(3)))
        for col in COLUMNS[:-1]:
            assert format_value(rows[i][col]) == format_value(alone[col]), (i, col)
    assert rows[1]["coo_a"] > rows[0]["coo_a"]  # with chi paid
    assert rows[0]["cen"] == rows[1]["cen"] == rows[2]["cen"]


def test_random_pairing_is_the_seed_mean_with_its_spread(tmp_path: Path) -> None:
    import numpy as np

    from coal.simulate import simulate

    config = load_config(overrides={**SHORT, "pairing": "random"})
    (row,) = run_points({0: config}, Batch(REFS, (0, 1, 2)))
    for col, cost in (("coo_a", "a"), ("coo_b", "b")):
        each = [simulate(config.replace(seed=s), "coo", cost).accumulated_cost for s in (0, 1, 2)]
        assert math.isclose(row[col], float(np.mean(each)), rel_tol=1e-12)
        assert math.isclose(row[f"{col}_std"], float(np.std(each, ddof=1)), rel_tol=1e-9)
    assert row["coo_a_std"] > 0  # the seeds do pair differently


def test_a_failing_point_keeps_its_row(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    real = batch_engine.simulate

    def flaky(config, scheme, cost=None, **kw):  # type: ignore[no-untyped-def]
        if config.coalition_lifetime == 3 and Scheme.parse(scheme).rule == "coo":
            raise SolverError((0, 1), "MaxIterations", step=4, scheme="COO(a)")
        return real(config, scheme, cost, **kw)

    monkeypatch.setattr(batch_engine, "simulate", flaky)
    space = load_space(_space(tmp_path, {**SHORT, "coalition_lifetime": [2, 3, 4]}))
    rows = run_sweep(space)
    assert [r["point"] for r in rows] == [0, 1, 2]
    assert [r["status"] for r in rows][::2] == ["ok", "ok"]
    assert rows[1]["status"].startswith("SolverError: ") and "MaxIterations" in rows[1]["status"]
    assert math.isfinite(rows[1]["cen"]) and math.isnan(rows[1]["coo_a"])
    assert all(math.isnan(rows[1][f"claim_{i}"]) for i in range(1, 8))
    out = tmp_path / "rows.csv"
    write_rows(rows, out)
    assert [r["status"][:11] for r in read_rows(out)] == ["ok", "SolverError", "ok"]


# ---------------------------------------------------------------- files


def test_timings_are_kept_apart_from_the_results(tmp_path: Path) -> None:
    space = _space(tmp_path, {**SHORT, "coalition_lifetime": [2, 4]})
    out, timings = tmp_path / "p.csv", tmp_path / "t.csv"
    args = ["sweep", "--space", str(space), "--out", str(out), "--no-progress"]
    assert coal_main([*args, "--timings", str(timings)]) == 0
    first = out.read_bytes()
    assert [r["runtime_s"] for r in read_rows(out)] == ["", ""]
    assert [float(r["runtime_s"]) > 0 for r in _rows(timings)] == [True, True]
    assert [float(r["cpu_s"]) > 0 for r in _rows(timings)] == [True, True]
    assert coal_main([*args, "--timings", str(timings)]) == 0
    assert out.read_bytes() == first  # byte-identical reruns
    assert coal_main(args) == 0
    assert all(float(r["runtime_s"]) > 0 for r in read_rows(out))
    assert list(read_rows(out)[0]) == list(COLUMNS)


def test_merge_is_independent_of_the_chunking(tmp_path: Path) -> None:
    space = _space(
        tmp_path, {**SHORT, "coalition_lifetime": [2, 3, 4], "pairing": ["sequential", "imbalance"]}
    )
    rows = run_sweep(load_space(space))
    merged = []
    for size in (1, 4, 6):
        parts = []
        for a in range(0, len(rows), size):
            p = tmp_path / f"c{size}_{a}.csv"
            write_rows(rows[a : a + size], p, tmp_path / f"c{size}_{a}.t.csv")
            parts.append(p)
        out = tmp_path / f"m{size}.csv"
        merge_chunks(parts[::-1], out, len(rows))
        merged.append(out.read_bytes())
    assert merged[0] == merged[1] == merged[2]
    with pytest.raises(ValueError, match="missing"):
        merge_chunks(parts[1:], tmp_path / "bad.csv", len(rows))
    assert not (tmp_path / "bad.csv").exists()


def test_the_study_cli_merges_chunks_as_the_module_does(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from coal.study.cli import main as study_cli

    space = _space(tmp_path, {**SHORT, "coalition_lifetime": [2, 3]})
    rows = run_sweep(load_space(space))
    parts, times = [], []
    for a in range(len(rows)):
        parts.append(tmp_path / f"c{a}.csv")
        times.append(tmp_path / f"c{a}.t.csv")
        write_rows(rows[a : a + 1], parts[-1], times[-1])
    out, t_out = tmp_path / "points.csv", tmp_path / "timings.csv"
    args = ["merge", "--space", str(space), "--out", str(out), "--timings-out", str(t_out)]
    assert study_cli([*args, "--timings", *map(str, times), "--chunks", *map(str, parts)]) == 0
    merge_chunks(parts, tmp_path / "direct.csv", len(rows))
    assert out.read_bytes() == (tmp_path / "direct.csv").read_bytes()
    assert [r["point"] for r in _rows(t_out)] == ["0", "1"]
    out.unlink()
    assert study_cli([*args, "--chunks", str(parts[1])]) == 2  # point 0 is missing
    err = capsys.readouterr().err
    assert "coal merge: error:" in err and "missing [0]" in err and not out.exists()


def test_sweep_cli_and_module_accept_the_same_options() -> None:
    import argparse

    import coal.cli
    import coal.study.cli
    from coal.study.robustness.commands import add_sweep_arguments

    mod = argparse.ArgumentParser()
    add_sweep_arguments(mod)
    for parser in (coal.cli._parser(), coal.study.cli._parser()):
        cli = parser._subparsers._group_actions[0].choices["sweep"]  # type: ignore[union-attr]
        assert {a.dest for a in mod._actions} == {a.dest for a in cli._actions}


# ---------------------------------------------------------------- the workflow (slow)


@pytest.fixture(scope="module")
def smoke_repo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import shutil

    dst = tmp_path_factory.mktemp("sweep") / "repo"
    shutil.copytree(REPO, dst, ignore=REPO_COPY_IGNORE)
    return dst


def _smoke(root: Path, *args: str) -> None:
    run_snakemake(root, *args, "--", "results/robustness/smoke/points.csv", check=True)


POINTS = "results/robustness/smoke/points.csv"
CHUNKS = "results/robustness/smoke/chunks"


@pytest.mark.slow
def test_smoke_preset_through_the_workflow(smoke_repo: Path) -> None:
    _smoke(smoke_repo, "-j2", "--config", "sweep_chunk_size=3")
    rows = read_rows(smoke_repo / POINTS)
    assert len(rows) == load_space(REPO / "config/sweep/smoke.yaml").n_points()
    assert [r["point"] for r in rows] == [str(i) for i in range(len(rows))]
    assert {r["status"] for r in rows} == {"ok"}
    assert {r["runtime_s"] for r in rows} == {""}
    assert len(_rows(smoke_repo / "results/logs/sweep_smoke.timings.csv")) == len(rows)
    assert sorted(p.name for p in (smoke_repo / CHUNKS).glob("*[0-9].csv")) == [
        "0-3.csv", "3-6.csv", "6-8.csv"
    ]  # fmt: skip


@pytest.mark.slow
def test_points_csv_is_byte_identical_for_chunk_sizes_and_jobs(smoke_repo: Path) -> None:
    _smoke(smoke_repo, "-j2", "--config", "sweep_chunk_size=3")
    reference = (smoke_repo / POINTS).read_bytes()
    (smoke_repo / POINTS).unlink()
    _smoke(smoke_repo, "-j1", "--config", "sweep_chunk_size=5")
    assert (smoke_repo / POINTS).read_bytes() == reference
    assert (smoke_repo / CHUNKS / "5-8.csv").is_file()


@pytest.mark.slow
def test_a_killed_sweep_reruns_only_its_unfinished_chunks(smoke_repo: Path) -> None:
    _smoke(smoke_repo, "-j2", "--config", "sweep_chunk_size=3")
    reference = (smoke_repo / POINTS).read_bytes()
    for p in (smoke_repo / "results/robustness/smoke").iterdir():
        if p.is_dir():
            for f in p.iterdir():
                f.unlink()
        else:
            p.unlink()
    proc = subprocess.Popen(
        [PY, "-m", "snakemake", "-j1", "--config", "sweep_chunk_size=2", "--", POINTS],
        cwd=smoke_repo,
        env=workflow_env(smoke_repo),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    # With -j1 the next chunk starts (its log appears) only once Snakemake has recorded the
    # previous one as finished; a chunk on disk but not yet recorded is rightly rerun.
    deadline = time.monotonic() + 600
    while len(list((smoke_repo / CHUNKS).glob("*.log"))) < 2:
        assert proc.poll() is None, "the sweep ended before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.05)
    done = {p.name: p.stat().st_mtime_ns for p in (smoke_repo / CHUNKS).glob("*[0-9].csv")}
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    assert len(done) == 1 and not (smoke_repo / POINTS).exists()
    run_snakemake(smoke_repo, "--unlock", check=True)
    _smoke(smoke_repo, "-j2", "--config", "sweep_chunk_size=2")
    assert (smoke_repo / POINTS).read_bytes() == reference
    for name, mtime in done.items():  # finished chunks were not run again
        assert (smoke_repo / CHUNKS / name).stat().st_mtime_ns == mtime, name
    assert len(list((smoke_repo / CHUNKS).glob("*[0-9].csv"))) == 4


@pytest.mark.slow
def test_the_workflow_refuses_a_bad_space_before_any_job(smoke_repo: Path) -> None:
    bad = smoke_repo / "config/sweep/bad.yaml"
    bad.write_text("method: grid\nsamples: 1\nparameters:\n  horizn: [10, 12]\n")
    try:
        proc = run_snakemake(smoke_repo, "-j1", "--", "results/robustness/bad/points.csv")
        out = proc.stdout + proc.stderr
        assert proc.returncode != 0
        assert "parameters.horizn" in out and "allowed" in out
        assert not (smoke_repo / "results/robustness/bad").exists()
        proc = run_snakemake(smoke_repo, "-n", "--config", "sweep=nosuch")
        assert proc.returncode != 0 and "sweep = 'nosuch'" in proc.stdout + proc.stderr
    finally:
        bad.unlink()
