"""Checks for the parameters that papermill passes into the notebooks.

Each notebook validates its parameters in its first cell after the injected
ones, so a wrong type or a missing file fails at once with a message naming
the parameter, its value and what is allowed, instead of deep in a plot.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

__all__ = ["ParameterError", "require_files", "require_int", "require_output"]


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
