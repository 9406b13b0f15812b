"""The identification census: presets, cells, staging, chunk invariance, resume, verdicts."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from coal.bank import ControllerBank
from coal.config import load_config
from coal.scheme import Scheme
from coal.simulate import network_from_config, simulate
from coal.study.identification import cells as K
from coal.study.identification.census import PlantRuns, evaluate_cell
from coal.study.identification.cli import main as ident_cli
from coal.study.identification.lattice import BOUNDS, Cell, PresetError, load_preset
from coal.study.identification.verdicts import holm, splits, word

REPO = Path(__file__).resolve().parents[2]
TINY = REPO / "config/identification/tiny.yaml"


def _preset_copy(tmp: Path, **changes: Any) -> Path:
    d = yaml.safe_load(TINY.read_text())
    d.update(changes)
    p = tmp / f"tiny_{abs(hash(json.dumps(changes, sort_keys=True)))}.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


@pytest.mark.parametrize("name", ["tiny", "laptop", "full"])
def test_presets_load_and_lie_inside_the_bounds(name: str) -> None:
    p = load_preset(REPO / f"config/identification/{name}.yaml")
    for k, values in p.axes.items():
        assert all(BOUNDS[k].allows(v) for v in values), k
    cells = p.stage1()
    assert len(set(cells)) == len(cells) == math.prod(len(v) for v in p.axes.values())


def test_preset_errors_name_key_and_value(tmp_path: Path) -> None:
    bad = yaml.safe_load(TINY.read_text())
    bad["axes"]["horizon"] = [1]
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(PresetError, match=r"axes.horizon value 1 is not allowed"):
        load_preset(tmp_path / "b.yaml")
    bad = yaml.safe_load(TINY.read_text())
    bad["colour"] = 1
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(PresetError, match="'colour' is not allowed"):
        load_preset(tmp_path / "c.yaml")


def _default_plant() -> PlantRuns:
    config = load_config()
    bank = ControllerBank(network_from_config(config), config)
    cen = simulate(config, Scheme("cen"), bank=bank).accumulated_cost
    dec = simulate(config, Scheme("dec"), bank=bank).accumulated_cost
    row = {
        "state_weight": config.state_weight,
        "source_max": config.source_max,
        "CEN": cen,
        "DEC": dec,
        "claim_1": 1.0,
        "status": "ok",
    }
    plant = (config.steps, config.horizon, config.input_weight, config.input_max)
    return PlantRuns(plant, row, config, bank)


def _default_cell() -> Cell:
    c = load_config()
    return Cell(
        c.steps,
        c.horizon,
        c.input_weight,
        c.input_max,
        c.pairing,
        c.standing_chi,
        c.bargaining_period,
        c.coalition_lifetime,
    )


def test_the_default_points_margins_are_the_pipelines() -> None:
    claims = json.loads((REPO / "results/claims.json").read_text())
    rows = evaluate_cell(_default_plant(), _default_cell(), load_preset(TINY), 1)
    row = next(r for r in rows if r["table_cost"] == "stage")
    for i in (2, 3, 5, 6, 7):
        assert row[f"claim_{i}"] == pytest.approx(claims["margins"][str(i)], rel=1e-5), i
    assert row["status"] == "ok" and row["seeds"] == 1


def test_a_failed_cell_keeps_its_row() -> None:
    pr = _default_plant()

    def broken(*_: Any) -> Any:
        raise RuntimeError("QP status: NumericalError")

    pr.run = broken  # type: ignore[method-assign,assignment]
    rows = evaluate_cell(pr, _default_cell(), load_preset(TINY), 1)
    assert len(rows) == 2
    assert all(r["status"] == "failed: RuntimeError: QP status: NumericalError" for r in rows)


def test_early_rejection_skips_coo_b(tmp_path: Path) -> None:
    strict = load_preset(_preset_copy(tmp_path, reject_above=1e-4))
    rows = evaluate_cell(_default_plant(), _default_cell(), strict, 1)
    assert all(r["status"] == "rejected" for r in rows)
    assert all(math.isnan(r.get("COO(b)", math.nan)) for r in rows)
    assert all(r["COO(a)"] > 0 for r in rows)


def _census(tmp: Path, preset: Path, chunk: int, parts: int) -> dict[str, bytes]:
    p = load_preset(preset)
    n = len(p.plants(p.stage1()))
    s1, a = [], []
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        out = tmp / f"s1_{start}.csv"
        rc = ident_cli(
            [
                "chunk",
                "--preset",
                str(preset),
                "--stage",
                "1",
                "--plants",
                f"{start}:{stop}",
                "--out",
                str(out),
                "--anchors",
                str(tmp / f"a1_{start}.csv"),
                "--timings",
                str(tmp / f"t1_{start}.csv"),
            ]
        )
        assert rc == 0
        s1.append(str(out))
        a.append(str(tmp / f"a1_{start}.csv"))
    assert (
        ident_cli(["merge", "--kind", "cells", "--chunks", *s1, "--out", str(tmp / "stage1.csv")])
        == 0
    )
    s2 = []
    for i in range(parts):
        out = tmp / f"s2_{i}.csv"
        assert (
            ident_cli(
                [
                    "chunk",
                    "--preset",
                    str(preset),
                    "--stage",
                    "2",
                    "--stage1",
                    str(tmp / "stage1.csv"),
                    "--part",
                    f"{i}/{parts}",
                    "--out",
                    str(out),
                    "--anchors",
                    str(tmp / f"a2_{i}.csv"),
                    "--timings",
                    str(tmp / f"t2_{i}.csv"),
                ]
            )
            == 0
        )
        s2.append(str(out))
        a.append(str(tmp / f"a2_{i}.csv"))
    assert (
        ident_cli(
            [
                "summarize",
                "--preset",
                str(preset),
                "--cells",
                str(tmp / "stage1.csv"),
                *s2,
                "--anchors",
                *a,
                "--dir",
                str(tmp),
                "--curve",
                str(tmp / "curve.png"),
                "--islands",
                str(tmp / "islands.png"),
            ]
        )
        == 0
    )
    names = [
        "cells.csv",
        "anchors.csv",
        "consistent.csv",
        "summary.json",
        "summary.md",
        "stage1.csv",
        "curve.png",
        "islands.png",
    ]
    return {n: (tmp / n).read_bytes() for n in names}


def test_census_is_byte_identical_across_chunk_sizes(tmp_path: Path) -> None:
    # the tiny lattice, one chunk per plant and two stage-2 jobs, against one job each
    (tmp_path / "x").mkdir()
    (tmp_path / "y").mkdir()
    x = _census(tmp_path / "x", TINY, chunk=1, parts=2)
    y = _census(tmp_path / "y", TINY, chunk=2, parts=1)
    assert x == y
    s = json.loads(x["summary.json"])
    rows = K.read_rows(tmp_path / "x/cells.csv")
    assert s["rows"] == len(rows) and s["cells"] * 2 == len(rows)
    assert {r["stage"] for r in rows} == {1, 2}
    rnd = [r for r in rows if r["pairing"] == "random" and r["status"] == "ok"]
    assert rnd and all(r["seeds"] >= 2 for r in rnd)
    assert s["runs"] == sum(
        int(r["runs"]) for r in K.read_rows(tmp_path / "x/anchors.csv", K.ANCHOR_COLUMNS)
    )


def test_a_killed_chunk_leaves_no_output_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "s.csv"
    args = [
        sys.executable,
        "-m",
        "coal.study.identification.cli",
        "chunk",
        "--preset",
        str(TINY),
        "--stage",
        "1",
        "--plants",
        "0:2",
        "--out",
        str(out),
        "--anchors",
        str(tmp_path / "a.csv"),
        "--timings",
        str(tmp_path / "t.csv"),
    ]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    assert proc.stdout is not None
    proc.stdout.readline()  # the first plant is done: killed mid-chunk
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert subprocess.run(args, capture_output=True).returncode == 0
    again = tmp_path / "again.csv"
    args2 = [
        *args[:-6],
        "--out",
        str(again),
        "--anchors",
        str(tmp_path / "a2.csv"),
        "--timings",
        str(tmp_path / "t2.csv"),
    ]
    assert subprocess.run(args2, capture_output=True).returncode == 0
    assert out.read_bytes() == again.read_bytes()


def test_words_come_from_the_numbers() -> None:
    assert word(5, 5).startswith("robust")
    assert word(0, 5) == "fails on every consistent reading"
    assert word(3, 5) == "depends on the reading: holds on 3 of 5"
    assert word(0, 0).startswith("undecided")


def test_holm_and_fisher_splits() -> None:
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    rows = [
        {
            "claim_6": 1.0 if i < 10 else -1.0,
            "pairing": "random" if i < 10 else "imbalance",
            "standing_chi": "zero",
            "table_cost": "stage",
            **{
                k: 1
                for k in (
                    "steps",
                    "horizon",
                    "input_weight",
                    "bargaining_period",
                    "coalition_lifetime",
                )
            },
            "input_max": None,
        }
        for i in range(20)
    ]
    t = splits(rows, [6])
    assert t and all(x["p_holm"] < 1e-4 for x in t)
    assert {x["parameter"] for x in t} == {"pairing"}


def test_readme_section_identification(tmp_path: Path) -> None:
    from coal.study.cli import main as study_cli
    from coal.study.identification.report import README_END, README_START

    doc = tmp_path / "page.md"
    doc.write_text(f"# x\n\n{README_START}\nold\n{README_END}\n")
    block = tmp_path / "summary.md"
    block.write_text("**Census `tiny`**: 2 cells\n")
    args = [
        "readme",
        "--section",
        "identification",
        "--table",
        str(block),
        "--readme",
        str(doc),
        "--stamp",
        str(tmp_path / "stamp.md"),
    ]
    assert study_cli(args) == 0
    assert "**Census `tiny`**: 2 cells" in doc.read_text() and "old" not in doc.read_text()
