"""The workflow's configuration, without Snakemake: typing, validation, the jobs' file.

:func:`coal.study.workflow.check_config` is what ``workflow/rules/common.smk`` runs at
parse time; ``tests/workflow/test_workflow.py`` and ``tests/workflow/test_experiments.py``
check the same messages through ``snakemake``. Here: the function itself, the file each
simulation reads (``--config FILE``) and the chunks of a sweep. That editing a claim
reruns no simulation is ``tests/workflow/test_workflow.py``'s (a dry run in a copy).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from coal.config import ConfigError, load_config, load_schema, parse_overrides
from coal.study.robustness.space import SpaceError, chunk_ranges, load_space
from coal.study.workflow import WorkflowConfigError, check_config, job_config, yaml_typed

REPO = Path(__file__).resolve().parents[2]
SCHEMA = "workflow/schemas/workflow.schema.yaml"


def merged(**overrides: Any) -> dict[str, Any]:
    """Snakemake's merged config: the two configfiles, then ``--config`` (as text)."""
    defaults = yaml.safe_load((REPO / "src/coal/config/defaults.yaml").read_text())
    workflow = yaml.safe_load((REPO / "config/workflow.yaml").read_text())
    return {**defaults, **workflow, **overrides}


def check(config: dict[str, Any]) -> dict[str, Any]:
    return check_config(config, REPO / SCHEMA)


def test_the_reference_passes_unchanged() -> None:
    config = merged()
    assert check(config) == config
    assert list(check(config)) == list(config)  # the key order too


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("12", 12),
        ("0.5", 0.5),
        ("null", None),
        ("true", True),
        ("random", "random"),  # text stays text
        ("[0, 1]", [0, 1]),
        ("{a: 1}", {"a": 1}),
        ("", ""),
        ("[unclosed", "[unclosed"),  # not YAML: kept as it was given
    ],
)
def test_config_text_is_read_as_yaml(text: str, value: Any) -> None:
    assert yaml_typed(text) == value


def test_typing_reaches_into_lists_and_leaves_numbers_alone() -> None:
    # Snakemake keeps the items of `pairing_seeds=[0,1]` as text
    assert yaml_typed(["0", "1"]) == [0, 1]
    assert yaml_typed({"k": ["null"]}) == {"k": [None]}
    assert yaml_typed(3) == 3 and yaml_typed(True) is True
    typed = check(merged(pairing_seeds=["0", "1"], horizon="12", pairing="random"))
    assert typed["pairing_seeds"] == [0, 1] and typed["horizon"] == 12


@pytest.mark.parametrize(
    ("key", "message"),
    [
        ("horizn", "unknown config key 'horizn': did you mean 'horizon'?"),
        ("pairing_seed", "did you mean 'pairing_seeds' or 'pairing'?"),
        ("zzz", "unknown config key 'zzz': no key is close"),
    ],
)
def test_an_unknown_key_names_the_nearest_keys_and_the_schemas(key: str, message: str) -> None:
    with pytest.raises(WorkflowConfigError) as err:
        check(merged(**{key: "1"}))
    text = str(err.value)
    assert message in text and "\n" not in text
    assert "src/coal/config/schema.yaml" in text and SCHEMA in text and "coal keys" in text


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"n_snapshots": "0"}, "config key 'n_snapshots' = 0 is not allowed: 0 is less than"),
        ({"sweep_chunk_size": "x"}, "config key 'sweep_chunk_size' = 'x' is not allowed"),
        ({"pairing_seeds": ["1", "1"]}, "config key 'pairing_seeds' = [1, 1] is not allowed"),
        ({"strict": "maybe"}, "config key 'strict' = 'maybe' is not allowed"),
        ({"experiment": "../up"}, "config key 'experiment' = '../up' is not allowed"),
    ],
)
def test_a_bad_workflow_value_names_key_value_and_meaning(
    override: dict[str, Any], message: str
) -> None:
    with pytest.raises(WorkflowConfigError) as err:
        check(merged(**override))
    text = str(err.value)
    assert message in text and "\n" not in text, text
    key = next(iter(override))
    description = yaml.safe_load((REPO / SCHEMA).read_text())["properties"][key]["description"]
    assert f"({description})" in text
    assert "additionalProperties" not in text and "$schema" not in text


def test_a_missing_workflow_key_names_it_and_the_schema() -> None:
    config = merged()
    del config["n_snapshots"]
    with pytest.raises(WorkflowConfigError) as err:
        check(config)
    assert "'n_snapshots' is a required property" in str(err.value) and SCHEMA in str(err.value)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"horizon": "-1"}, "config key 'horizon' = -1 is not allowed: must be >= 1"),
        ({"horizon": "2.5"}, "config key 'horizon' = 2.5 is not allowed"),
        ({"setpoint": ".nan"}, "config key 'setpoint' = nan is not allowed: must be a finite"),
        ({"pairing": "round_robin"}, "config key 'pairing' = 'round_robin' is not allowed"),
    ],
)
def test_a_bad_experiment_value_has_the_wording_of_coal_run(
    override: dict[str, Any], message: str
) -> None:
    with pytest.raises(WorkflowConfigError) as err:
        check(merged(**override))
    assert message in str(err.value) and "\n" not in str(err.value)


def test_the_workflow_keys_are_checked_before_the_experiments() -> None:
    """Both bad: the message is about the workflow key, so it does not depend on dict order."""
    with pytest.raises(WorkflowConfigError, match="'n_snapshots'"):
        check(merged(horizon="-1", n_snapshots="0"))


def _write(path: Path, job: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(job, sort_keys=False))  # as rule job_config writes it
    return path


def test_the_jobs_file_holds_exactly_the_experiment_and_reads_back_as_the_set_flags(
    tmp_path: Path,
) -> None:
    """``coal run --config FILE`` gets the Config that the 17 ``--set`` flags gave it."""
    job = job_config(check(merged(horizon="12", pairing="random", state_weight=1000.5)))
    assert list(job) == list(load_schema()["properties"])  # schema order, no workflow key
    assert "n_snapshots" not in job and "pairing_seeds" not in job
    path = _write(tmp_path / "config.yaml", job)
    flags = [f"{k}={json.dumps(job[k])}" for k in load_schema()["properties"]]
    assert load_config(path) == load_config(None, parse_overrides(flags))
    assert load_config(path).horizon == 12 and load_config(path).state_weight == 1000.5


def test_the_jobs_file_keeps_a_small_float_that_the_json_flags_lost(tmp_path: Path) -> None:
    """Snakemake reads ``state_weight=1e-5`` as a float. JSON wrote it ``1e-05``, which YAML
    1.1 reads as text (the old ``--set`` flags failed the job); YAML writes ``1.0e-05``."""
    job = job_config(check(merged(state_weight=1e-5)))
    assert load_config(_write(tmp_path / "config.yaml", job)).state_weight == 1e-5
    with pytest.raises(ConfigError, match="'state_weight' = '1e-05' is not allowed"):
        load_config(None, parse_overrides([f"state_weight={json.dumps(1e-5)}"]))


def test_a_figure_setting_leaves_the_jobs_file_unchanged() -> None:
    assert job_config(check(merged(n_snapshots="4"))) == job_config(check(merged()))
    assert job_config(check(merged(horizon="12"))) != job_config(check(merged()))


# ---------------------------------------------------------------- the sweep's chunks


@pytest.mark.parametrize("size", [1, 3, 10, 1000])
def test_chunks_cover_every_point_once_in_order(size: int) -> None:
    space = REPO / "config/sweep/smoke.yaml"
    n = len(load_space(space).points())
    ranges = chunk_ranges(space, size)
    assert [i for a, b in ranges for i in range(a, b)] == list(range(n))
    assert all(b - a == size for a, b in ranges[:-1]) and 0 < ranges[-1][1] - ranges[-1][0] <= size


@pytest.mark.parametrize("size", [0, -1, True, 2.5])
def test_a_bad_chunk_size_is_refused(size: Any) -> None:
    with pytest.raises(SpaceError, match=r"chunk size .* is not allowed: must be an integer >= 1"):
        chunk_ranges(REPO / "config/sweep/smoke.yaml", size)


# ---------------------------------------------------------------- the workflow's shape


def test_the_workflow_holds_no_import_tracker_and_no_set_flags() -> None:
    text = "".join(p.read_text() for p in (REPO / "workflow/rules").glob("*.smk"))
    for gone in ("import ast", "sources(", "SET_ARGS", "--set", "sys.path", "papermill_args"):
        assert gone not in text, gone
    lines = len((REPO / "workflow/rules/common.smk").read_text().splitlines())
    assert lines <= 150, f"common.smk has {lines} lines"


def _run_notebook() -> Any:
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "run_notebook", REPO / "workflow/scripts/run_notebook.py"
    )
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_notebook_parameters_keep_the_order_and_types_of_papermills_command_line() -> None:
    """The injected cell of a committed notebook: YAML values first (mappings sorted, as
    ``-y`` gave them), then text (``-r``), each group in the rule's order."""
    order = _run_notebook().papermill_order
    given = {"sims": {"dec": "d.json", "cen": "c.json"}, "out": "t.json", "n": 4, "e": None}
    injected = order(given)
    assert list(injected) == ["sims", "n", "e", "out"]
    assert list(injected["sims"]) == ["cen", "dec"] and injected == given
    assert order({"a": "x", "b": "y"}) == {"a": "x", "b": "y"}


def test_the_notebook_kernel_check_names_the_fix(monkeypatch: pytest.MonkeyPatch) -> None:
    module = _run_notebook()
    assert module.check_kernel() is None  # `make setup` registered the kernel in the venv
    monkeypatch.setattr(module, "KERNEL", "no-such-kernel")
    problem = module.check_kernel()
    assert problem and "Jupyter kernel no-such-kernel is not registered in" in problem
    assert "make reproduce" in problem and "ipykernel install --sys-prefix" in problem
