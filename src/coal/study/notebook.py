"""The parameters that papermill passes into the notebooks, and the configuration they show.

Each notebook validates its parameters in its first cell after the injected
ones, so a wrong type or a missing file fails at once with a message naming
the parameter, its value and what is allowed, instead of deep in a plot.

A notebook opened in JupyterLab and run with "Run All" gets no parameters
(every one is ``None``) and its kernel runs in ``notebooks/``:
:func:`reference_parameters` then fills in the reference paths, resolved from
the repository root, so the notebook reads and writes what the workflow's
reference run does. :func:`configuration` is the table at the top of every
rendered notebook: the configuration that produced it, each value that differs
from the reference flagged.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from coal.study.experiment import differences, project_root, reference_config

__all__ = [
    "REFERENCE_PARAMETERS",
    "ParameterError",
    "configuration",
    "reference_parameters",
    "require_file",
    "require_files",
    "require_int",
    "require_output",
    "run_description",
]

_RUNS = ("cen", "dec", "coo_a", "coo_b", "cir_a", "cir_b")

#: What the workflow passes each notebook in the reference run (notebooks.smk), relative
#: to the repository root; ``None`` means "the reference configuration's value".
REFERENCE_PARAMETERS: dict[str, dict[str, Any]] = {
    "table1": {
        "sims": {r: f"results/sim/{r}.json" for r in _RUNS},
        "seeds": {r: f"results/seeds/{r}.json" for r in _RUNS if "_" in r},
        "references": "references.yaml",
        "out_json": "results/table1.json",
        "out_csv": "results/table1.csv",
        "out_md": "results/table1.md",
    },
    "fig_states": {
        "sims": {r: f"results/sim/{r}.json" for r in ("cen", "dec", "coo_a", "coo_b")},
        "out_png": "figures/states.png",
        "out_pdf": "figures/states.pdf",
    },
    "fig_coalitions": {
        "sim": "results/sim/coo_b.json",
        "n_snapshots": None,
        "out_png": "figures/coalitions.png",
        "out_pdf": "figures/coalitions.pdf",
    },
}


class ParameterError(ValueError):
    """A notebook parameter that is not allowed."""


def _fail(name: str, value: object, allowed: str) -> ParameterError:
    return ParameterError(f"notebook parameter {name!r} = {value!r} is not allowed: {allowed}")


def _path(name: str, value: object, suffix: str | None) -> Path:
    want = "a path (str)" + (f" ending in {suffix!r}" if suffix else "")
    if not isinstance(value, str) or not value:
        raise _fail(name, value, f"must be {want}")
    if suffix and not value.endswith(suffix):
        raise _fail(name, value, f"must be {want}")
    return Path(value)


def require_output(name: str, value: object, suffix: str | None = None) -> Path:
    """Check an output path: a non-empty string with ``suffix``; returns it as a Path."""
    return _path(name, value, suffix)


def require_file(name: str, value: object, suffix: str | None = None) -> Path:
    """Check an input path: as :func:`require_output`, and the file must exist."""
    path = _path(name, value, suffix)
    if not path.is_file():
        raise _fail(name, value, "must be an existing file")
    return path


def require_files(
    name: str, value: object, keys: Iterable[str], suffix: str | None = None
) -> dict[str, Path]:
    """Check a mapping of exactly ``keys`` to existing files; returns key -> Path."""
    keys = list(keys)
    if not isinstance(value, Mapping) or sorted(map(str, value)) != sorted(keys):
        raise _fail(name, value, f"must be a mapping with exactly the keys {', '.join(keys)}")
    return {k: require_file(f"{name}[{k!r}]", value[k], suffix) for k in keys}


def require_int(name: str, value: object, minimum: int | None = None) -> int:
    """Check an integer parameter (not a bool), optionally ``>= minimum``."""
    if (
        not isinstance(value, int)
        or isinstance(value, bool)
        or (minimum is not None and value < minimum)
    ):
        bound = "" if minimum is None else f" >= {minimum}"
        raise _fail(name, value, f"must be an integer{bound}")
    return int(value)


def _resolve(value: Any, root: Path) -> Any:
    if isinstance(value, str):
        return str(root / value)
    if isinstance(value, Mapping):
        return {k: _resolve(v, root) for k, v in value.items()}
    return value


def reference_parameters(notebook: str, **given: Any) -> dict[str, Any]:
    """Fill the parameters left ``None`` with the reference run's.

    Parameters
    ----------
    notebook
        The notebook's name, a key of :data:`REFERENCE_PARAMETERS` (``'table1'``).
    **given
        The notebook's parameters as papermill injected them (or ``None``).

    Returns
    -------
    dict
        Each parameter: the given value, or else the reference path as an absolute
        path under the repository root, or a workflow setting of the reference
        configuration (``n_snapshots``). ``config`` defaults to the reference
        configuration and ``experiment`` stays ``None``.

    """
    if notebook not in REFERENCE_PARAMETERS:
        raise ParameterError(
            f"unknown notebook {notebook!r}: must be one of {', '.join(REFERENCE_PARAMETERS)}"
        )
    defaults = {**REFERENCE_PARAMETERS[notebook], "config": None, "experiment": None}
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise ParameterError(f"notebook {notebook!r} has no parameter {unknown[0]!r}")
    out: dict[str, Any] = {}
    reference = reference_config()
    for name, default in defaults.items():
        value = given.get(name)
        if value is None and name == "config":
            value = reference
        elif value is None and default is None and name in reference:
            value = reference[name]
        elif value is None:
            value = _resolve(default, project_root())
        out[name] = value
    return out


def _show(value: Any) -> str:
    return f"`{json.dumps(value)}`"  # as the config files spell it: null, true, "text"


def configuration(config: Mapping[str, Any] | None, experiment: str | None = None) -> str:
    """Markdown: the configuration of a rendered notebook, flagging what differs from the reference.

    Parameters
    ----------
    config
        The run's configuration (experiment and workflow keys), as the workflow
        passes it; ``None`` means the reference configuration.
    experiment
        The experiment's name (its directory under ``experiments/``), or
        ``None`` for the reference.

    Returns
    -------
    str
        A heading sentence and a table ``key | value | reference``, with every
        value that differs from the reference in bold and flagged.

    """
    reference = reference_config()
    config = reference if config is None else dict(config)
    diff = differences(config, reference)
    if experiment is None and not diff:
        head = (
            "**Configuration: the reference.** Every value is the default "
            "(`src/coal/config/defaults.yaml`, `config/workflow.yaml`)."
        )
    else:
        where = f"`experiments/{experiment}/`" if experiment else "an experiment"
        keys = ", ".join(f"`{k}`" for k in diff) or "none"
        head = (
            f"**Configuration: experiment {experiment or ''}** (written to {where}, not the "
            f"reference). {len(diff)} value(s) differ from the reference defaults: {keys}."
        )
    lines = [head, "", "| key | value | reference | |", "|---|---|---|---|"]
    for key in sorted(config.keys() | reference.keys()):
        value, ref = config.get(key), reference.get(key)
        if key in diff:
            lines.append(f"| **{key}** | **{_show(value)}** | {_show(ref)} | ⚠ differs |")
        else:
            lines.append(f"| {key} | {_show(value)} | {_show(ref)} | |")
    return "\n".join(lines) + "\n"


def run_description(config: Mapping[str, Any] | None, experiment: str | None = None) -> str:
    """One line naming the configuration of a run, for a figure's metadata.

    ``'coal reference configuration'``, or ``'coal experiment NAME (experiments/NAME/):
    horizon=12, steps=30 differ from the reference'`` with each differing key and value.
    """
    reference = reference_config()
    diff = differences(reference if config is None else config, reference)
    if experiment is None and not diff:
        return "coal reference configuration"
    changed = ", ".join(f"{k}={json.dumps(v)}" for k, (v, _) in diff.items()) or "nothing"
    where = f" (experiments/{experiment}/)" if experiment else ""
    return f"coal experiment {experiment or ''}{where}: {changed} differ from the reference"
