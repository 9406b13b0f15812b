"""The reference configuration, and where a run that departs from it writes.

The reference is what the committed ``results/``, ``figures/`` and README show:
the packaged experiment defaults (``coal/config/defaults.yaml``) together with
the workflow settings of ``config/workflow.yaml``. A workflow run with any other
configuration is an *experiment*: it writes the same layout under
``experiments/<name>/``, where the name is given (``--config experiment=NAME``)
or is a short hash of the configuration, so the reference is never overwritten.

The workflow (``workflow/rules/common.smk``) and the notebooks
(:func:`coal.study.notebook.configuration`) both decide "reference or not" here,
so the two can never disagree.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from coal.config import DEFAULTS_PATH

__all__ = [
    "CONTROL_KEYS",
    "EXPERIMENTS_DIR",
    "PROJECT_MARKERS",
    "WORKFLOW_DEFAULTS",
    "config_hash",
    "differences",
    "experiment_name",
    "output_config",
    "project_root",
    "reference_config",
]

#: The files that mark a checkout's root: the workflow and its settings. The package never
#: climbs from its own file to find them (an installed wheel has no checkout around it).
PROJECT_MARKERS = ("Snakefile", "config/workflow.yaml")
#: The workflow settings of the reference, relative to the project root.
WORKFLOW_DEFAULTS = Path("config/workflow.yaml")
#: Where experiments write, relative to the repository root (gitignored).
EXPERIMENTS_DIR = Path("experiments")

#: Workflow keys that say where and how to run, not what is computed: they never
#: make a run an experiment. The robustness and census presets write per preset already
#: (``results/robustness/<sweep>/``, ``results/identification/<preset>/``), so their keys
#: are here too.
CONTROL_KEYS = frozenset({"experiment", "strict", "sweep", "sweep_chunk_size", "preset"})

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def _read(path: Path) -> dict[str, Any]:
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path} must hold a mapping of keys to values")
    return data


def output_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """Return the keys of ``config`` that shape the outputs, sorted (no :data:`CONTROL_KEYS`)."""
    return {k: config[k] for k in sorted(config) if k not in CONTROL_KEYS}


def project_root(start: str | Path | None = None) -> Path:
    """Return the checkout that holds the workflow: ``start`` or its nearest parent with it.

    Parameters
    ----------
    start
        Where to look from; default the working directory (the repository root in the
        workflow, ``notebooks/`` in JupyterLab).

    Raises
    ------
    FileNotFoundError
        If no directory at or above ``start`` holds every one of :data:`PROJECT_MARKERS`.

    """
    here = (Path.cwd() if start is None else Path(start)).resolve()
    for folder in (here, *here.parents):
        if all((folder / marker).is_file() for marker in PROJECT_MARKERS):
            return folder
    raise FileNotFoundError(
        f"no coal checkout at or above {here}: none holds {' and '.join(PROJECT_MARKERS)} "
        "(run from the repository, or pass the paths explicitly)"
    )


def reference_config(workflow_defaults: str | Path | None = None) -> dict[str, Any]:
    """Return the reference configuration: packaged experiment defaults + workflow settings.

    Parameters
    ----------
    workflow_defaults
        The workflow settings file; default :data:`WORKFLOW_DEFAULTS` under
        :func:`project_root`.

    Returns
    -------
    dict
        Every key that shapes the outputs (:func:`output_config`), sorted.

    """
    path = Path(workflow_defaults) if workflow_defaults else project_root() / WORKFLOW_DEFAULTS
    return output_config({**_read(DEFAULTS_PATH), **_read(path)})


def _same(a: Any, b: Any) -> bool:
    # 14 and 14.0 are the same setting (YAML and --config may spell a number either way).
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, int | float) and isinstance(b, int | float):
        return float(a) == float(b)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)


def differences(
    config: Mapping[str, Any], reference: Mapping[str, Any] | None = None
) -> dict[str, tuple[Any, Any]]:
    """Keys whose value differs from the reference: key -> (value, reference value).

    A key missing on one side counts as different (its value there is ``None``).
    :data:`CONTROL_KEYS` are ignored.
    """
    ref = reference_config() if reference is None else output_config(reference)
    mine = output_config(config)
    return {
        k: (mine.get(k), ref.get(k))
        for k in sorted(mine.keys() | ref.keys())
        if k not in mine or k not in ref or not _same(mine[k], ref[k])
    }


def config_hash(config: Mapping[str, Any]) -> str:
    """Return a short, stable hash (10 hex digits) of the keys that shape the outputs."""
    canon = json.dumps(output_config(config), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(canon.encode()).hexdigest()[:10]


def experiment_name(
    config: Mapping[str, Any],
    name: str | None = None,
    reference: Mapping[str, Any] | None = None,
) -> str | None:
    """Return the experiment a configuration belongs to; ``None`` for the reference.

    Parameters
    ----------
    config
        The full (validated) configuration.
    name
        A name given by the user (``--config experiment=NAME``): always an
        experiment, even with the reference's values.
    reference
        The reference configuration; default :func:`reference_config`.

    Returns
    -------
    str or None
        ``name``, else ``config_hash(config)`` if any value differs from the
        reference, else ``None``.

    Raises
    ------
    ValueError
        If ``name`` is not a plain directory name (letters, digits, ``_.-``).

    """
    if name is not None and name != "":
        if not isinstance(name, str) or not _NAME.match(name):
            raise ValueError(
                f"config key 'experiment' = {name!r} is not allowed: must be a directory name "
                "(letters, digits, '_', '.', '-'; not starting with '.' or '-')"
            )
        return name
    return config_hash(config) if differences(config, reference) else None
