"""The robustness study's parameter spaces (coal.study.robustness.space, config/sweep/*.yaml).

A space file is validated once, at the boundary: every bad file of issue 10 is
refused with a message naming the key and what is allowed, by ``load_space``
and by ``coal sweep`` (which then writes nothing). The designs are checked
against the libraries that define them (SALib, scipy.stats.qmc) and the
anchored mode against the calibration's closed forms.
"""

from __future__ import annotations

import math
from pathlib import Path

import jsonschema
import numpy as np
import pytest
import yaml

from coal.cli import main as coal_main
from coal.config import load_config, load_schema
from coal.study.calibration import physical_start
from coal.study.robustness.space import (
    DERIVED,
    SCHEMA_FILE,
    Levels,
    Range,
    SpaceError,
    load_space,
    write_design,
)
from coal.study.tables import load_references

REPO = Path(__file__).resolve().parents[2]
SWEEP = REPO / "config" / "sweep"
PRESETS = ("smoke", "laptop", "laptop_free", "full")
SCHEMA = yaml.safe_load(SCHEMA_FILE.read_text())
REFS = str(REPO / "references.yaml")


def _write(tmp_path: Path, body: dict) -> Path:
    body = {"references": REFS, **body}
    p = tmp_path / "space.yaml"
    p.write_text(yaml.safe_dump(body, sort_keys=False))
    return p


# ---------------------------------------------------------------- presets


@pytest.mark.parametrize("preset", PRESETS)
def test_presets_load_and_follow_the_schema(preset: str) -> None:
    path = SWEEP / f"{preset}.yaml"
    jsonschema.validate(yaml.safe_load(path.read_text()), SCHEMA)
    space = load_space(path)
    assert space.preset == preset
    assert space.n_points() == len(space.points()) == len(space.unit_design())
    assert space.unit_design().shape[1] == len(space.varying)


def test_schema_lists_exactly_the_config_keys() -> None:
    names = SCHEMA["properties"]["parameters"]["propertyNames"]["enum"]
    assert names == list(load_schema()["properties"])


#: The unstated parameters that issue 10 asks the study to cover.
UNSTATED = {
    "horizon", "coalition_lifetime", "bargaining_period", "pairing", "standing_chi",
    "table_cost", "steps", "state_weight", "source_max", "input_weight", "input_max",
}  # fmt: skip


@pytest.mark.parametrize("preset", ["laptop", "laptop_free"])
def test_laptop_is_a_morris_screening_of_every_unstated_parameter(preset: str) -> None:
    space = load_space(SWEEP / f"{preset}.yaml")
    # anchored: q and the pump bound follow from steps, every other one is screened
    required = UNSTATED - set(DERIVED) if space.mode == "anchored" else UNSTATED
    assert space.method == "morris" and space.samples >= 10
    assert required <= set(space.varying)
    assert len(space.pairing_seeds) >= 10
    assert space.n_points() == space.samples * (len(space.varying) + 1)
    points = space.points()
    assert {p["pairing"] for p in points} == {"sequential", "imbalance", "random"}
    if space.mode == "anchored":
        assert len({p["state_weight"] for p in points}) > 1  # derived, and it does vary
    # Morris: consecutive points of a trajectory differ in exactly one parameter
    d = len(space.varying)
    design = space.unit_design()
    for t in range(space.samples):
        steps = np.diff(design[t * (d + 1) : (t + 1) * (d + 1)], axis=0)
        assert (np.count_nonzero(steps, axis=1) == 1).all()


def test_full_is_sized_for_sobol_indices() -> None:
    space = load_space(SWEEP / "full.yaml")
    assert space.method == "saltelli" and space.mode == "anchored"
    assert 1e4 <= space.n_points() <= 1e5
    assert space.n_points() == space.samples * (len(space.varying) + 2)


def test_smoke_is_small_and_covers_both_pairing_kinds() -> None:
    space = load_space(SWEEP / "smoke.yaml")
    points = space.points()
    assert len(points) <= 10
    assert {p["pairing"] for p in points} == {"sequential", "random"}


# ---------------------------------------------------------------- bad files

#: (body, words the message must contain); every one of issue 10's cases and more.
BAD = {
    "unknown parameter": (
        {"method": "grid", "samples": 1, "parameters": {"horizn": [10, 12]}},
        ["parameters.horizn", "allowed", "horizon"],
    ),
    "low > high": (
        {"method": "lhs", "samples": 4, "parameters": {"horizon": {"low": 20, "high": 10}}},
        ["parameters.horizon", "low = 20 > high = 10"],
    ),
    "empty list": (
        {"method": "grid", "samples": 1, "parameters": {"pairing": []}},
        ["parameters.pairing", "empty list"],
    ),
    "non-integer level": (
        {"method": "grid", "samples": 1, "parameters": {"horizon": [10, 12.5]}},
        ["parameters.horizon", "12.5", "integer key"],
    ),
    "non-integer range": (
        {"method": "lhs", "samples": 4, "parameters": {"steps": {"low": 30, "high": 40.5}}},
        ["parameters.steps", "integer"],
    ),
    "samples = 0": (
        {"method": "lhs", "samples": 0, "parameters": {}},
        ["samples", "= 0", "integer >= 1"],
    ),
    "samples < 0": (
        {"method": "lhs", "samples": -3, "parameters": {}},
        ["samples", "= -3", "integer >= 1"],
    ),
    "samples not an integer": (
        {"method": "lhs", "samples": 2.5, "parameters": {}},
        ["samples", "= 2.5", "integer >= 1"],
    ),
    "unknown method": (
        {"method": "halton", "samples": 4, "parameters": {}},
        ["method", "'halton'", "grid, sobol, lhs, morris, saltelli"],
    ),
    "log range from 0": (
        {
            "method": "lhs",
            "samples": 4,
            "mode": "free",
            "parameters": {"input_weight": {"low": 0, "high": 10, "log": True}},
        },
        ["parameters.input_weight", "log range", "low > 0"],
    ),
    "log range below 0": (
        {
            "method": "lhs",
            "samples": 4,
            "mode": "free",
            "parameters": {"input_weight": {"low": -1.0, "high": 10.0, "log": True}},
        },
        ["parameters.input_weight", "low > 0"],
    ),
    "out of the config's range": (
        {"method": "grid", "samples": 2, "parameters": {"horizon": {"low": 0, "high": 10}}},
        ["parameters.horizon", "horizon", ">= 1"],
    ),
    "bad level of a categorical": (
        {"method": "grid", "samples": 1, "parameters": {"pairing": ["sequential", "greedy"]}},
        ["parameters.pairing", "'greedy'", "'random', 'imbalance', 'sequential'"],
    ),
    "range of a categorical": (
        {"method": "lhs", "samples": 4, "parameters": {"pairing": {"low": 0, "high": 1}}},
        ["parameters.pairing", "not numeric"],
    ),
    "unknown range key": (
        {"method": "lhs", "samples": 4, "parameters": {"horizon": {"low": 5, "hi": 9}}},
        ["parameters.horizon", "'hi'", "low, high, log, integer"],
    ),
    "derived key in anchored mode": (
        {"method": "grid", "samples": 1, "mode": "anchored", "parameters": {"state_weight": 5.0}},
        ["parameters.state_weight", "anchored", "mode: free"],
    ),
    "sobol needs a power of 2": (
        {"method": "sobol", "samples": 6, "parameters": {"horizon": {"low": 5, "high": 9}}},
        ["samples", "power of 2"],
    ),
    "unknown top-level key": (
        {"method": "grid", "samples": 1, "sample": 3, "parameters": {}},
        ["'sample'", "allowed"],
    ),
    "unknown mode": (
        {"method": "grid", "samples": 1, "mode": "loose", "parameters": {}},
        ["mode", "'loose'", "anchored, free"],
    ),
    "repeated level": (
        {"method": "grid", "samples": 1, "parameters": {"horizon": [10, 10]}},
        ["parameters.horizon", "distinct"],
    ),
    "bad pairing seeds": (
        {"method": "grid", "samples": 1, "pairing_seeds": 0, "parameters": {}},
        ["pairing_seeds", "= 0", "integer >= 1 or a non-empty list"],
    ),
    "num_levels without morris": (
        {"method": "grid", "samples": 1, "num_levels": 4, "parameters": {}},
        ["num_levels", "morris setting"],
    ),
    "second_order without saltelli": (
        {"method": "lhs", "samples": 4, "second_order": True, "parameters": {}},
        ["second_order", "saltelli setting"],
    ),
    "NaN range end": (
        {
            "method": "lhs",
            "samples": 4,
            "parameters": {"input_weight": {"low": 0.1, "high": math.nan}},
        },
        ["parameters.input_weight.high", "nan", "finite"],
    ),
    "range without high": (
        {"method": "lhs", "samples": 4, "parameters": {"horizon": {"low": 5}}},
        ["parameters.horizon", "'high'"],
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_space_is_refused_naming_the_key(case: str, tmp_path: Path) -> None:
    body, words = BAD[case]
    path = _write(tmp_path, body)
    with pytest.raises(SpaceError) as info:
        load_space(path)
    for w in words:
        assert w in str(info.value), (case, str(info.value))


@pytest.mark.parametrize("case", list(BAD))
def test_coal_sweep_refuses_a_bad_space_and_writes_nothing(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    body, words = BAD[case]
    path = _write(tmp_path, body)
    out = tmp_path / "out" / "points.csv"
    timings = tmp_path / "out" / "timings.csv"
    status = coal_main(
        ["sweep", "--space", str(path), "--out", str(out), "--timings", str(timings)]
    )
    err = capsys.readouterr().err
    assert status == 2
    assert words[0] in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["space.yaml"]


@pytest.mark.parametrize(
    "case",
    ["unknown parameter", "empty list", "samples = 0", "unknown method", "unknown range key"],
)
def test_the_json_schema_refuses_the_structural_cases_too(case: str) -> None:
    body, _ = BAD[case]
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(body, SCHEMA)


# ---------------------------------------------------------------- where the files are (issue 18)


@pytest.mark.parametrize("mode", ["anchored", "free"])
def test_a_missing_references_file_is_one_line_naming_the_key_and_the_path(
    mode: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    body = {"method": "grid", "samples": 1, "mode": mode, "parameters": {}}
    path = _write(tmp_path, {**body, "references": "nowhere/references.yaml"})
    missing = str(tmp_path / "nowhere" / "references.yaml")
    with pytest.raises(SpaceError) as info:
        load_space(path)
    message = str(info.value)
    assert "references" in message and repr(missing) in message and "\n" not in message
    out = tmp_path / "points.csv"
    assert coal_main(["sweep", "--space", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and repr(missing) in err and "Traceback" not in err
    assert not out.exists()
    # the same file, with a references file that exists, loads: the check is not always on
    (tmp_path / "nowhere").mkdir()
    (tmp_path / "nowhere" / "references.yaml").write_text(Path(REFS).read_text())
    assert load_space(path).references == tmp_path / "nowhere" / "references.yaml"


def test_a_space_file_anywhere_resolves_its_paths_from_itself(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    own = tmp_path / "mine" / "spaces"
    own.mkdir(parents=True)
    (tmp_path / "mine" / "references.yaml").write_text(Path(REFS).read_text())
    path = own / "tiny.yaml"
    body = {
        "method": "grid",
        "samples": 1,
        "mode": "free",
        "references": "../references.yaml",  # relative to the space file, not the cwd
        "parameters": {"steps": 10, "horizon": 4, "pairing": "sequential"},
    }
    path.write_text(yaml.safe_dump(body, sort_keys=False))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # no references.yaml here, no config/sweep/
    space = load_space(path.resolve())
    assert space.references == own / "../references.yaml"
    assert space.references.resolve() == (tmp_path / "mine" / "references.yaml").resolve()
    out = elsewhere / "points.csv"
    assert coal_main(["sweep", "--space", str(path.resolve()), "--out", str(out)]) == 0
    assert out.read_text().count("\n") == 2  # the header and the one point


def test_the_packaged_schema_is_the_one_load_space_uses() -> None:
    import coal.study.robustness.space as space_module

    assert SCHEMA_FILE.parent == Path(space_module.__file__).parent
    assert SCHEMA["required"] == ["method", "samples"]  # no parameters: the default point
    assert not (REPO / "config" / "sweep.schema.yaml").exists()  # one copy, the package's


# ---------------------------------------------------------------- one point


@pytest.mark.parametrize("method", ["grid", "sobol", "lhs", "morris", "saltelli"])
def test_a_space_with_every_parameter_fixed_is_one_point(method: str, tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        {
            "method": method,
            "samples": 8,
            "mode": "free",
            "parameters": {"horizon": 12, "pairing": ["random"], "steps": {"low": 30, "high": 30}},
        },
    )
    space = load_space(path)
    assert space.varying == []
    assert space.unit_design().shape == (1, 0)
    assert space.points() == [{"horizon": 12, "pairing": "random", "steps": 30}]
    assert space.salib_problem() == {"num_vars": 0, "names": [], "bounds": []}


def test_an_empty_free_space_is_the_default_point(tmp_path: Path) -> None:
    space = load_space(_write(tmp_path, {"method": "grid", "samples": 1, "mode": "free"}))
    assert space.points() == [{}]
    assert space.configs() == [load_config()]


# ---------------------------------------------------------------- decoding


def test_levels_map_bins_of_the_unit_interval() -> None:
    lv = Levels(("a", "b", "c"))
    assert [lv.decode(u) for u in (0.0, 0.33, 0.34, 0.66, 0.67, 1.0)] == list("aabbcc")
    assert [lv.decode(u) for u in lv.grid(99)] == ["a", "b", "c"]


def test_integer_range_gives_every_integer_the_same_share() -> None:
    r = Range(5, 9, integer=True)
    u = (np.arange(10_000) + 0.5) / 10_000
    values, counts = np.unique([r.decode(x) for x in u], return_counts=True)
    assert values.tolist() == [5, 6, 7, 8, 9]
    assert (counts == 2000).all()
    assert r.decode(0.0) == 5 and r.decode(1.0) == 9
    assert [r.decode(x) for x in r.grid(2)] == [5, 9]
    assert [r.decode(x) for x in r.grid(10)] == [5, 6, 7, 8, 9]


def test_log_ranges_hit_their_ends_and_their_geometric_middle() -> None:
    r = Range(0.01, 100.0, log=True)
    assert r.decode(0.0) == 0.01 and r.decode(1.0) == 100.0
    assert math.isclose(r.decode(0.5), 1.0, rel_tol=1e-11)
    ri = Range(1, 100, log=True, integer=True)
    assert ri.decode(0.0) == 1 and ri.decode(1.0) == 100
    for v in (1, 7, 50, 100):
        assert ri.decode(ri._unit_of(v)) == v


def test_decoded_floats_are_rounded_to_the_written_precision() -> None:
    v = Range(0.03, 0.5, log=True).decode(1 / 3)
    assert v == float(f"{v:.6g}") and v != 0.03 * (0.5 / 0.03) ** (1 / 3)


def test_grid_is_the_full_product_in_file_order(tmp_path: Path) -> None:
    space = load_space(
        _write(
            tmp_path,
            {
                "method": "grid",
                "samples": 3,
                "mode": "free",
                "parameters": {
                    "pairing": ["sequential", "random"],
                    "horizon": {"low": 10, "high": 14},
                    "input_weight": {"low": 0.1, "high": 10.0, "log": True},
                },
            },
        )
    )
    points = space.points()
    assert len(points) == 2 * 3 * 3
    assert [p["pairing"] for p in points[:9]] == ["sequential"] * 9
    assert [p["horizon"] for p in points[:3]] == [10] * 3
    assert sorted({p["horizon"] for p in points}) == [10, 12, 14]
    assert [p["input_weight"] for p in points[:3]] == [0.1, 1.0, 10.0]


def test_morris_and_saltelli_designs_are_salibs(tmp_path: Path) -> None:
    from SALib.sample import morris, sobol

    params = {"horizon": {"low": 5, "high": 25}, "pairing": ["sequential", "random"]}
    m = load_space(
        _write(
            tmp_path,
            {"method": "morris", "samples": 4, "seed": 3, "num_levels": 6, "parameters": params},
        )
    )
    expect = morris.sample(m.salib_problem(), 4, num_levels=6, seed=3)
    np.testing.assert_array_equal(m.unit_design(), expect)
    s = load_space(
        _write(tmp_path, {"method": "sobol_indices", "samples": 8, "seed": 3, "parameters": params})
    )
    assert s.method == "saltelli"
    expect = sobol.sample(s.salib_problem(), 8, calc_second_order=False, seed=3)
    np.testing.assert_array_equal(s.unit_design(), expect)


def test_space_filling_designs_are_scipys_and_reproducible(tmp_path: Path) -> None:
    from scipy.stats import qmc

    params = {"horizon": {"low": 5, "high": 25}, "coalition_lifetime": {"low": 1, "high": 16}}
    for method, engine in (("sobol", qmc.Sobol), ("lhs", qmc.LatinHypercube)):
        space = load_space(
            _write(tmp_path, {"method": method, "samples": 16, "seed": 7, "parameters": params})
        )
        expect = engine(2, rng=7).random(16)
        np.testing.assert_array_equal(space.unit_design(), expect)
        np.testing.assert_array_equal(space.unit_design(), load_space(space.path).unit_design())


# ---------------------------------------------------------------- anchored mode


def test_anchored_mode_applies_the_calibrations_closed_forms(tmp_path: Path) -> None:
    space = load_space(
        _write(
            tmp_path,
            {"method": "grid", "samples": 3, "parameters": {"steps": {"low": 30, "high": 100}}},
        )
    )
    refs = {k: r.value for k, r in load_references(REFS).items()}
    for p in space.points():
        start = physical_start(p["steps"], refs)
        # the closed forms, at the precision the sweep writes (6 significant digits)
        assert p["state_weight"] == float(f"{start['state_weight']:.6g}")
        assert p["source_max"] == float(f"{start['water_per_step']:.6g}")
        assert set(DERIVED) <= set(p)
    assert [p["steps"] for p in space.points()] == [30, 65, 100]


def test_anchored_q_at_the_default_steps_is_the_default_q(tmp_path: Path) -> None:
    space = load_space(_write(tmp_path, {"method": "grid", "samples": 1, "parameters": {}}))
    (p,) = space.points()
    assert p["state_weight"] == load_config().state_weight  # 998.4: the documented closed form
    assert abs(p["source_max"] - load_config().source_max) < 1e-4  # 0.0986 is it to 3 digits


# ---------------------------------------------------------------- design files


def _morris(tmp_path: Path) -> Path:
    return _write(
        tmp_path,
        {
            "method": "morris",
            "samples": 2,
            "seed": 3,
            "mode": "anchored",
            "parameters": {
                "steps": {"low": 12, "high": 16, "integer": True},
                "horizon": 4,
                "coalition_lifetime": [3, 5],
                "input_weight": {"low": 0.5, "high": 2.0, "log": True},
            },
        },
    )


@pytest.mark.parametrize("preset", ["laptop", "smoke", "full"])
def test_a_design_file_gives_the_points_of_the_space_bit_for_bit(
    preset: str, tmp_path: Path
) -> None:
    path = SWEEP / f"{preset}.yaml"
    drawn = load_space(path)
    write_design(drawn, tmp_path / "design.json")
    read = load_space(path, design=tmp_path / "design.json")
    assert read.unit_design().tobytes() == drawn.unit_design().tobytes()
    assert read.points() == drawn.points()


def test_a_design_is_refused_for_another_text_of_its_space(tmp_path: Path) -> None:
    path = _morris(tmp_path)
    write_design(load_space(path), tmp_path / "design.json")
    # the same parameters with another seed: another design, refused
    path.write_text(path.read_text().replace("seed: 3", "seed: 4"))
    with pytest.raises(SpaceError, match=r"design file .*design\.json' was drawn for another"):
        load_space(path, design=tmp_path / "design.json")


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("{not json", "is not valid JSON"),
        ('{"format": 2}', "format 2 is not allowed: must be 1"),
        ("[1, 2]", "format 'list' is not allowed"),
        ("ROWS_CUT", "rows are not allowed: must be 8 rows of the 3 columns"),
        ("ROWS_OUT", "in \\[0, 1\\]"),
        ("COLUMNS", "rows are not allowed"),
    ],
)
def test_a_bad_design_file_is_refused_naming_it(text: str, words: str, tmp_path: Path) -> None:
    import json

    path = _morris(tmp_path)
    design = tmp_path / "design.json"
    write_design(load_space(path), design)
    record = json.loads(design.read_text())
    if text == "ROWS_CUT":
        record["rows"] = record["rows"][:-1]
    elif text == "ROWS_OUT":
        record["rows"][0][0] = 1.5
    elif text == "COLUMNS":
        record["columns"] = record["columns"][::-1]
    if text.isupper():
        text = json.dumps(record)
    design.write_text(text)
    with pytest.raises(SpaceError, match=rf"design file .*design\.json'.*{words}"):
        load_space(path, design=design)


def test_coal_sweep_with_a_design_never_imports_salib_and_gives_the_same_rows(
    tmp_path: Path,
) -> None:
    import subprocess

    from conftest import PY

    path = _morris(tmp_path)
    design = tmp_path / "design.json"
    assert coal_main(["design", "--space", str(path), "--out", str(design)]) == 0
    code = (
        "import sys\nfrom coal.cli import main\n"
        f"assert main(['sweep', '--space', {str(path)!r}, '--design', {str(design)!r}, "
        f"'--points', '1:2', '--out', {str(tmp_path / 'with.csv')!r}, '--no-progress']) == 0\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('SALib', 'pandas'))\n"
        "assert not bad, bad\n"
    )
    proc = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    args = ["sweep", "--space", str(path), "--points", "1:2", "--no-progress"]
    assert coal_main([*args, "--out", str(tmp_path / "without.csv")]) == 0

    def rows(name: str) -> list[str]:  # runtime_s aside (it differs on every run)
        lines = (tmp_path / name).read_text().splitlines()
        col = lines[0].split(",").index("runtime_s")
        return [",".join(v for j, v in enumerate(ln.split(",")) if j != col) for ln in lines]

    assert rows("with.csv") == rows("without.csv")
