"""The Snakemake workflow's configuration: typed, validated, and what each job reads.

Snakemake merges ``coal/config/defaults.yaml`` (the experiment's parameters, shared
with ``coal run``), ``config/workflow.yaml`` (the workflow's settings) and every
``--config KEY=VALUE`` into one mapping. :func:`check_config` types that mapping as
``coal run --set`` does and validates it before any job runs, failing in one line
that names the key, the value and what is allowed; :func:`job_config` is the part
the simulations read (the file ``--config FILE`` of ``coal run`` and ``coal seeds``).

The workflow (``workflow/rules/common.smk``) calls both at parse time; the paths of
the schemas come in as arguments, so this module reads no file of the repository
by itself.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from coal.config import ConfigError, load_schema, validate_mapping

__all__ = ["WorkflowConfigError", "check_config", "job_config", "yaml_typed"]

#: Where a user reads the experiment's keys (named in the unknown-key hint).
EXPERIMENT_SCHEMA_HINT = "src/coal/config/schema.yaml"


class WorkflowConfigError(ValueError):
    """A workflow configuration that is not allowed (the message is one line)."""


def yaml_typed(value: Any) -> Any:
    """Read text from ``--config`` as YAML, as ``coal run --set`` does.

    Snakemake parses ``--config`` values as int, float or bool, and otherwise keeps
    text, also inside lists (``pairing_seeds=[0,1]`` gives ``['0', '1']``) and for
    ``null``. Text that YAML reads as something else takes that type; text stays
    text (``pairing=random``), and so does text that is not valid YAML.
    """
    if isinstance(value, list):
        return [yaml_typed(v) for v in value]
    if isinstance(value, dict):
        return {k: yaml_typed(v) for k, v in value.items()}
    if isinstance(value, str):
        try:
            return yaml.safe_load(value) if value.strip() else value
        except yaml.YAMLError:
            return value
    return value


def check_config(config: Mapping[str, Any], workflow_schema: str | Path) -> dict[str, Any]:
    """Return the merged workflow configuration, typed and validated.

    Parameters
    ----------
    config
        Snakemake's merged ``config``: the experiment's keys
        (``coal/config/schema.yaml``) and the workflow's (``workflow_schema``).
    workflow_schema
        The JSON Schema file of the workflow's keys (``workflow/schemas/workflow.schema.yaml``).

    Returns
    -------
    dict
        Every key of ``config`` in its order, each value typed by :func:`yaml_typed`.

    Raises
    ------
    WorkflowConfigError
        On the first bad key, in one line: an unknown key with the nearest valid ones
        (a typo: ``horizn`` -> ``horizon``), a bad value with the key, the value and what
        is allowed. The schemas are never printed.

    """
    import jsonschema  # Snakemake's own dependency; imported only when the workflow runs

    schema = yaml.safe_load(Path(workflow_schema).read_text())
    workflow_keys = list(schema["properties"])
    experiment_keys = list(load_schema()["properties"])
    typed = {k: yaml_typed(v) for k, v in config.items()}
    allowed = sorted([*experiment_keys, *workflow_keys])
    for key in sorted(set(typed) - set(allowed), key=str):
        near = difflib.get_close_matches(str(key), allowed, n=3, cutoff=0.6)
        hint = f"did you mean {' or '.join(map(repr, near))}?" if near else "no key is close"
        raise WorkflowConfigError(
            f"unknown config key {key!r}: {hint} (keys: {EXPERIMENT_SCHEMA_HINT}, "
            f"{workflow_schema}; `coal keys` lists the experiment's)"
        )
    workflow_part = {k: v for k, v in typed.items() if k in workflow_keys}
    errors = jsonschema.Draft202012Validator(schema).iter_errors(workflow_part)
    # the first error by key, so that the message does not depend on the validator's order
    error = min(errors, key=lambda e: [str(p) for p in e.absolute_path], default=None)
    if error is not None:
        if not error.absolute_path:  # a required key is missing
            raise WorkflowConfigError(f"{error.message} ({workflow_schema})")
        key = error.absolute_path[0]
        desc = schema["properties"][key].get("description", "")
        raise WorkflowConfigError(
            f"config key {key!r} = {workflow_part[key]!r} is not allowed: {error.message} ({desc})"
        )
    # The package's own check: the same wording as `coal run`, and what JSON Schema
    # cannot say (NaN, inf).
    try:
        validate_mapping({k: v for k, v in typed.items() if k in experiment_keys})
    except ConfigError as exc:
        raise WorkflowConfigError(str(exc)) from None
    return typed


def job_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """Return the experiment's keys of a checked configuration, in the schema's order.

    This is what a simulation reads (``coal run --config FILE``): the workflow's own
    keys (seeds, figures, presets) are left out, so changing one reruns no simulation.
    """
    return {k: config[k] for k in load_schema()["properties"] if k in config}
