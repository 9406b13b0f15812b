"""The parameter space of the robustness study: which unstated parameters vary, and how.

A space file (``config/sweep/*.yaml``, or a user's own anywhere: its relative
paths resolve from its folder) names a sampling ``method``, its size
``samples``, and for any config key a fixed value, a list of levels, or a range
``{low, high, log, integer}``. Every key left out keeps its packaged default
(``src/coal/config/defaults.yaml``). Its format is the JSON Schema shipped with
this package (:data:`SCHEMA_FILE`), which :func:`load_space` applies first;
Python then checks only what the schema cannot state (see :func:`load_space`).

Unit coordinates
----------------
Every design is first drawn in the unit cube, one column per *varying*
parameter (file order), and then decoded, deterministically, point by point:

* levels ``[v_0, ..., v_{n-1}]`` and integer ranges ``low..high``
  (``n = high - low + 1`` levels): ``u`` maps to level
  ``min(floor(u * n), n - 1)``, so a uniform ``u`` gives every level the same
  weight and ``u = 1`` is the last level. A log integer range uses the same
  rule on ``log(low)..log(high + 1)``;
* a float range: ``low + u (high - low)``, or ``low (high / low)^u`` if
  ``log``.

Decoded floats are rounded to 6 significant digits, the precision at which
the sweep writes them, so a row of ``points.csv`` is exactly the point that ran.
A grid puts each level at the centre of its bin, ``(j + 0.5) / n``.

Modes
-----
``anchored`` derives ``state_weight`` and ``source_max`` from ``steps`` with
the calibration's closed forms (:func:`coal.study.calibration.physical_start`,
against the DEC and CEN values of ``references.yaml``); ``free`` lets them be
parameters like any other.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from coal.config import Config, ConfigError, load_config, load_schema, validate_mapping
from coal.results import atomic_write_text
from coal.study import precision

__all__ = [
    "DERIVED",
    "DESIGN_FORMAT",
    "SCHEMA_FILE",
    "Levels",
    "Range",
    "Space",
    "SpaceError",
    "chunk_ranges",
    "load_space",
    "write_design",
]

#: The format of a space file (JSON Schema, shipped with the package).
SCHEMA_FILE = Path(__file__).with_name("sweep.schema.yaml")
#: Keys that ``mode: anchored`` derives from ``steps`` (never sampled there): what
#: :meth:`Space._anchor` returns.
DERIVED: tuple[str, ...] = ("state_weight", "source_max")
#: The format of a design file (:func:`write_design`).
DESIGN_FORMAT = 1


class SpaceError(ValueError):
    """A space file that is not allowed; the message names the key and what is allowed."""


@dataclass(frozen=True)
class Levels:
    """A parameter that takes one of a list of values."""

    values: tuple[Any, ...]

    @property
    def n(self) -> int:
        """Number of levels."""
        return len(self.values)

    def decode(self, u: float) -> Any:
        """Return the level of unit coordinate ``u`` (``min(floor(u n), n - 1)``)."""
        return self.values[_bin(u, self.n)]

    def grid(self, samples: int) -> list[float]:
        """Return the unit coordinates of every level (bin centres); ``samples`` is unused."""
        return [(j + 0.5) / self.n for j in range(self.n)]


@dataclass(frozen=True)
class Range:
    """A numeric parameter drawn from ``[low, high]``, linearly or on a log scale."""

    low: float
    high: float
    log: bool = False
    integer: bool = False

    def decode(self, u: float) -> float | int:
        """Return the value of unit coordinate ``u`` (see the module docstring)."""
        lo, hi = self.low, self.high
        if self.integer:
            ilo, ihi = int(lo), int(hi)
            if not self.log:
                return ilo + _bin(u, ihi - ilo + 1)
            k = math.floor(math.exp(math.log(ilo) + u * (math.log(ihi + 1) - math.log(ilo))))
            return int(min(max(k, ilo), ihi))
        v = lo * (hi / lo) ** u if self.log else lo + u * (hi - lo)
        return _round(min(max(v, lo), hi))

    def grid(self, samples: int) -> list[float]:
        """Return the unit coordinates of ``samples`` levels (all integers if there are fewer)."""
        if self.integer:
            n_int = int(self.high) - int(self.low) + 1
            if n_int <= samples:
                return [(j + 0.5) / n_int for j in range(n_int)]
        if samples == 1:
            return [0.5]
        if self.integer:
            us = [j / (samples - 1) for j in range(samples)]
            values = sorted({self.decode(u) for u in us})
            return [self._unit_of(v) for v in values]
        return [j / (samples - 1) for j in range(samples)]

    def _unit_of(self, v: float) -> float:
        """Return a unit coordinate that decodes to the integer ``v`` (its bin centre)."""
        lo, hi = int(self.low), int(self.high)
        if not self.log:
            return (v - lo + 0.5) / (hi - lo + 1)
        a, b = math.log(lo), math.log(hi + 1)
        return (math.log(v + 0.5) - a) / (b - a)


Spec = Any  # a fixed value, Levels or Range


def _bin(u: float, n: int) -> int:
    return int(min(max(math.floor(u * n), 0), n - 1))


def _round(v: float) -> float:
    # the precision at which the sweep writes floats, so a written row is the point that ran
    return float(f"{v:.{precision.DIGITS}g}")


@dataclass(frozen=True)
class Space:
    """A validated parameter space and its sampling design.

    Attributes
    ----------
    preset
        The space's name (``smoke``, ``laptop``, ``full``, ...).
    method
        Sampling method, one of the schema's (``sobol_indices`` is stored as ``saltelli``).
    samples
        The method's size: levels per range (grid), points (sobol, lhs),
        trajectories (morris) or the base sample ``N`` (saltelli).
    seed
        Seed of the design (scrambling, Latin hypercube, Morris trajectories).
    mode
        ``anchored`` or ``free``.
    pairing_seeds
        Seeds averaged at a ``pairing: random`` point.
    parameters
        Every parameter named in the file: a fixed value, :class:`Levels` or :class:`Range`.
    references
        The ``references.yaml`` that anchors ``state_weight`` and ``source_max``
        and that the sweep's errors are measured against.
    num_levels
        Morris grid levels.
    second_order
        Saltelli design with second-order indices.
    path
        The space file.
    digest
        SHA-256 of the space file's text: what a design file is checked against.

    """

    preset: str
    method: str
    samples: int
    seed: int
    mode: str
    pairing_seeds: tuple[int, ...]
    parameters: dict[str, Spec]
    references: Path
    num_levels: int = 6
    second_order: bool = False
    path: Path | None = None
    digest: str = ""
    _base: dict[str, Any] = field(default_factory=dict, repr=False)
    _cache: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def varying(self) -> list[str]:
        """Names of the varying parameters, in file order: the design's columns."""
        return [k for k, s in self.parameters.items() if isinstance(s, Levels | Range)]

    @property
    def fixed(self) -> dict[str, Any]:
        """The parameters held at one value (defaults excluded)."""
        return {k: s for k, s in self.parameters.items() if not isinstance(s, Levels | Range)}

    def salib_problem(self) -> dict[str, Any]:
        """Return the SALib problem: every varying parameter on ``[0, 1]`` (unit coordinates)."""
        names = self.varying
        return {"num_vars": len(names), "names": names, "bounds": [[0.0, 1.0] for _ in names]}

    def unit_design(self) -> NDArray[np.float64]:
        """Return the design in unit coordinates: one row per point, in canonical order.

        A space with no varying parameter is one point (a ``(1, 0)`` array),
        whatever its method. A design read from a file (``load_space(design=...)``) is
        returned as read: the same floats (:func:`write_design`).
        """
        if "unit_design" in self._cache:
            return np.array(self._cache["unit_design"])
        d = len(self.varying)
        if d == 0:
            return np.zeros((1, 0))
        specs = [self.parameters[k] for k in self.varying]
        if self.method == "grid":
            axes = [s.grid(self.samples) for s in specs]
            return np.array(list(itertools.product(*axes)), dtype=float)
        if self.method == "sobol":
            from scipy.stats import qmc

            m = int(math.log2(self.samples))
            return np.asarray(qmc.Sobol(d, scramble=True, rng=self.seed).random_base2(m))
        if self.method == "lhs":
            from scipy.stats import qmc

            return np.asarray(qmc.LatinHypercube(d, rng=self.seed).random(self.samples))
        if self.method == "morris":
            from SALib.sample import morris

            return np.asarray(
                morris.sample(
                    self.salib_problem(), self.samples, num_levels=self.num_levels, seed=self.seed
                ),
                dtype=float,
            )
        from SALib.sample import sobol

        return np.asarray(
            sobol.sample(
                self.salib_problem(),
                self.samples,
                calc_second_order=self.second_order,
                scramble=True,
                seed=self.seed,
            ),
            dtype=float,
        )

    def decode(self, row: Sequence[float]) -> dict[str, Any]:
        """Return the config overrides of one design row (fixed, decoded and derived keys)."""
        point = dict(self.fixed)
        for name, u in zip(self.varying, row, strict=True):
            point[name] = self.parameters[name].decode(float(u))
        if self.mode == "anchored":
            point.update(self._anchor({**self._base, **point}))
        return point

    def points(self) -> list[dict[str, Any]]:
        """Every point's config overrides (over the packaged defaults), in canonical order.

        Raises
        ------
        SpaceError
            If a point is not a valid configuration; the message names the key.

        """
        if "points" not in self._cache:
            out = []
            for i, row in enumerate(self.unit_design()):
                p = self.decode(row)
                try:
                    validate_mapping({**self._base, **p})
                except ConfigError as exc:
                    raise SpaceError(
                        f"space {self._where()}: point {i} is not valid: {exc}"
                    ) from None
                out.append(p)
            self._cache["points"] = out
        return [dict(p) for p in self._cache["points"]]

    def base_config(self) -> Config:
        """Return the configuration that every point's overrides apply to (the defaults)."""
        return Config(**self._base)

    def configs(self) -> list[Config]:
        """Return every point as a validated :class:`~coal.config.Config`, in canonical order."""
        base = self.base_config()
        return [base.replace(**p) for p in self.points()]

    def n_points(self) -> int:
        """Return the number of points of the design (without decoding it)."""
        d = len(self.varying)
        if d == 0:
            return 1
        if self.method == "grid":
            return math.prod(len(self.parameters[k].grid(self.samples)) for k in self.varying)
        if self.method == "morris":
            return self.samples * (d + 1)
        if self.method == "saltelli":
            return self.samples * (2 * d + 2 if self.second_order else d + 2)
        return self.samples

    def _anchor(self, values: Mapping[str, Any]) -> dict[str, float]:
        gap = float(values["setpoint"]) - float(values["initial_state"])
        q, s = _closed_forms(
            str(self.references), int(values["steps"]), int(values["grid_size"]), gap
        )
        return {"state_weight": q, "source_max": _round(s / float(values["sampling_time"]))}

    def _where(self) -> str:
        return repr(str(self.path)) if self.path is not None else repr(self.preset)


@functools.cache
def _anchor_references(path: str) -> dict[str, float]:
    """Return the published CEN and DEC that the closed forms are anchored to."""
    from coal.study.tables import load_references

    refs = load_references(path)
    return {k: refs[k].value for k in ("CEN", "DEC")}


@functools.cache
def _closed_forms(references: str, steps: int, grid_size: int, gap: float) -> tuple[float, float]:
    """``(q, s)`` of :func:`coal.study.calibration.physical_start` (cached: a bisection)."""
    from coal.study.calibration import physical_start

    start = physical_start(steps, _anchor_references(references), grid_size=grid_size, gap=gap)
    return _round(start["state_weight"]), float(start["water_per_step"])


def _fail(where: str, key: str, msg: str) -> SpaceError:
    return SpaceError(f"space {where}: {key} {msg}")


# ---------------------------------------------------------------- the schema's checks


@functools.cache
def _schema() -> dict[str, Any]:
    schema: dict[str, Any] = yaml.safe_load(SCHEMA_FILE.read_text())
    return schema


_TYPE_WORDS = {
    "integer": "an integer",
    "number": "a number",
    "string": "text",
    "boolean": "true or false",
    "null": "null",
    "array": "a list",
    "object": "a mapping",
}


def _allowed(schema: Mapping[str, Any]) -> str:
    """Say what a (sub)schema allows: ``an integer >= 1``, ``one of grid, lhs``."""
    if "enum" in schema:
        return "one of " + ", ".join(str(v) for v in schema["enum"])
    if "oneOf" in schema:
        return " or ".join(_allowed(b) for b in schema["oneOf"])
    kinds = [schema["type"]] if isinstance(schema.get("type"), str) else schema.get("type", [])
    if kinds == ["array"]:
        text = "a non-empty list" if schema.get("minItems") else "a list"
        if schema.get("uniqueItems"):
            text += " of distinct values"
        items = schema.get("items", {})
        return text + (f" ({_allowed(items)} each)" if items else "")
    if kinds == ["object"] and "properties" in schema:
        return "a mapping {" + ", ".join(schema["properties"]) + "}"
    text = " or ".join(_TYPE_WORDS[k] for k in kinds) or "a value"
    if "minimum" in schema:
        text += f" >= {schema['minimum']}"
    if schema.get("minLength"):
        text = "non-empty " + text
    return text


def _branch(error: Any) -> Any:
    """Return the error inside the ``oneOf`` branch of the value's own type, else ``error``."""
    while error.validator == "oneOf" and error.context:
        # a branch whose only complaint is its type is not the branch the value meant
        meant = [
            e for e in error.context if not (e.validator == "type" and len(e.relative_path) == 0)
        ]
        if not meant:
            break
        error = meant[0]
    return error


def _schema_message(error: Any) -> str:
    """One line naming the key, its value and what the schema allows."""
    path = ".".join(str(p) for p in error.absolute_path)
    top = error.absolute_path[0] if error.absolute_path else None
    if error.validator == "enum" and "propertyNames" in error.relative_schema_path:
        names = ", ".join(str(v) for v in error.validator_value)
        return f"{path}.{error.instance} is not a config key; allowed: {names}"
    if error.validator == "additionalProperties":
        extra = sorted(set(error.instance) - set(error.schema["properties"]), key=str)
        allowed = ", ".join(error.schema["properties"])
        if not path:
            return f"{extra[0]!r} is not a space key; allowed: {allowed}"
        return f"{path} has unknown range key {extra[0]!r}; allowed: {allowed}"
    if error.validator == "required":
        missing = [k for k in error.validator_value if k not in error.instance]
        return f"{path or 'the file'} needs {missing[0]!r} ({_allowed(error.schema)})"
    if error.validator == "minItems" and top == "parameters":
        return f"{path} is an empty list: give at least one level"
    if error.validator == "not":  # an if/then rule: its description says what is wrong
        return f"{path or 'the file'}: {error.schema['description']}"
    # the whole property's rule (e.g. both forms of pairing_seeds), not one branch's
    schema = _schema()["properties"][top] if len(error.absolute_path) == 1 else error.schema
    return f"{path} = {error.instance!r} is not allowed: must be {_allowed(schema)}"


def _check_schema(where: str, raw: Any) -> None:
    """Validate the file's structure with ``sweep.schema.yaml``; the first error, in one line."""
    import jsonschema  # only a space file pays for it

    validator = jsonschema.Draft202012Validator(_schema())
    error = next(iter(validator.iter_errors(raw)), None)
    if error is not None:
        raise SpaceError(f"space {where}: {_schema_message(_branch(error))}")


# ---------------------------------------------------------------- what JSON Schema cannot say


def _is_int(v: Any) -> bool:
    return not isinstance(v, bool) and (
        isinstance(v, int) or (isinstance(v, float) and v.is_integer())
    )


def _check_value(where: str, key: str, value: Any, base: Mapping[str, Any]) -> None:
    """Validate one value of ``key`` through coal.config (so the message names the key)."""
    try:
        load_config(overrides={**base, key: value})
    except ConfigError as exc:
        raise SpaceError(f"space {where}: parameters.{key}: {exc}") from None


def _parse_param(
    where: str, key: str, raw: Any, prop: Mapping[str, Any], base: Mapping[str, Any]
) -> Spec:
    """One parameter's spec, its structure already checked by the schema.

    Left to Python: what the experiment's schema allows for ``key`` (integer
    keys, bounds, categories), finite range ends, ``low <= high``, a log range
    above 0.
    """
    kinds = [prop["type"]] if isinstance(prop.get("type"), str) else list(prop.get("type", []))
    integer = "integer" in kinds
    numeric = integer or "number" in kinds
    name = f"parameters.{key}"
    if isinstance(raw, list):
        for v in raw:
            if integer and not _is_int(v):
                raise _fail(where, name, f"has level {v!r}: {key} is an integer key")
            _check_value(where, key, v, base)
        levels = tuple(int(v) if integer else v for v in raw)
        if len(set(map(repr, levels))) != len(levels):
            raise _fail(where, name, f"repeats a level in {list(raw)!r}: levels must be distinct")
        return levels[0] if len(levels) == 1 else Levels(levels)
    if isinstance(raw, dict):
        if not numeric:
            raise _fail(where, name, "cannot be a range: it is not numeric; give a list of levels")
        for b in ("low", "high"):
            if not math.isfinite(raw[b]):
                raise _fail(
                    where, f"{name}.{b}", f"= {raw[b]!r} is not allowed: must be a finite number"
                )
        lo, hi = raw["low"], raw["high"]
        is_int = bool(raw.get("integer", integer))
        if integer and not is_int:
            raise _fail(
                where, f"{name}.integer", f"= false is not allowed: {key} is an integer key"
            )
        if is_int and not (_is_int(lo) and _is_int(hi)):
            raise _fail(
                where,
                name,
                f"range [{lo!r}, {hi!r}] is not allowed: integer ranges need integer low and high",
            )
        if lo > hi:
            raise _fail(where, name, f"range has low = {lo!r} > high = {hi!r}: need low <= high")
        log = bool(raw.get("log", False))
        if log and lo <= 0:
            raise _fail(
                where, name, f"log range [{lo!r}, {hi!r}] is not allowed: a log range needs low > 0"
            )
        for v in (lo, hi):
            _check_value(where, key, int(v) if is_int else v, base)
        if lo == hi:
            return int(lo) if is_int else lo
        if is_int:
            return Range(int(lo), int(hi), log, True)
        return Range(float(lo), float(hi), log, False)
    if integer and not _is_int(raw):
        raise _fail(where, name, f"= {raw!r} is not allowed: {key} is an integer key")
    _check_value(where, key, raw, base)
    return int(raw) if integer and raw is not None else raw


def _get(raw: Mapping[str, Any], key: str) -> Any:
    """Return a top-level value of the file, or the schema's default for it."""
    return raw.get(key, _schema()["properties"][key]["default"])


def _references(where: str, path: Path, raw: Mapping[str, Any], override: Any) -> Path:
    """Return the references file: the argument, else the file's key (relative to the file).

    Without either, ``references.yaml`` in the working directory. It must exist
    in every mode: the sweep measures its errors against it.
    """
    if override is not None:
        refs, origin = Path(override), "references (argument)"
    elif "references" in raw:
        refs, origin = path.parent / raw["references"], "references"
    else:
        refs, origin = Path("references.yaml"), "references (default)"
    if not refs.is_file():
        raise _fail(where, origin, f"= {str(refs)!r} is not a file: give the references.yaml path")
    return refs


def load_space(
    path: str | Path, references: str | Path | None = None, design: str | Path | None = None
) -> Space:
    """Read and validate a space file.

    Parameters
    ----------
    path
        The space YAML (format: :data:`SCHEMA_FILE`), anywhere: its relative
        paths are resolved from its own folder.
    references
        ``references.yaml`` to use instead of the file's ``references`` key
        (which is relative to the space file; default: ``references.yaml`` in
        the working directory).
    design
        A design file of this space (:func:`write_design`): its unit design is used
        instead of drawing one.

    Returns
    -------
    Space
        The validated space.

    Raises
    ------
    SpaceError
        On the first offending key, naming it and what is allowed. Nothing is written.

    Notes
    -----
    The schema checks the structure: the keys, their types and ranges, the
    methods and modes, the form of each parameter. Python checks the rest: a
    power of 2 for sobol and saltelli, the keys that mode anchored derives, the
    references file on disk, each value against the experiment's schema (integer
    keys, bounds, categories), finite range ends, ``low <= high``, a log range
    above 0, and that every decoded point is a valid configuration.

    """
    path = Path(path)
    where = repr(str(path))
    try:
        text = path.read_text()
        raw = yaml.safe_load(text)
    except OSError as exc:
        raise SpaceError(f"cannot read space file {where}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise SpaceError(f"space file {where} is not valid YAML: {exc}") from None
    if not isinstance(raw, dict):
        raise SpaceError(f"space file {where} must hold a mapping (method, samples, parameters)")
    _check_schema(where, raw)

    method = "saltelli" if raw["method"] == "sobol_indices" else str(raw["method"])
    samples = int(raw["samples"])
    if method in ("sobol", "saltelli") and samples & (samples - 1):
        raise _fail(
            where, "samples", f"= {samples} is not allowed: method {method} needs a power of 2"
        )
    ps = _get(raw, "pairing_seeds")
    pairing_seeds = tuple(int(s) for s in ps) if isinstance(ps, list) else tuple(range(int(ps)))
    mode = str(_get(raw, "mode"))
    refs_path = _references(where, path, raw, references)

    params = raw.get("parameters") or {}
    props = load_schema()["properties"]
    if mode == "anchored":
        derived = [k for k in DERIVED if k in params]
        if derived:
            raise _fail(
                where,
                f"parameters.{derived[0]}",
                "is derived from steps in mode anchored: remove it, or use mode: free",
            )
    # Every value is checked on the defaults with the file's fixed values applied.
    base = load_config().to_dict()
    specs: dict[str, Spec] = {}
    for key, spec in params.items():
        specs[key] = _parse_param(where, key, spec, props[key], base)
    fixed = {k: v for k, v in specs.items() if not isinstance(v, Levels | Range)}
    try:
        load_config(overrides=fixed)
    except ConfigError as exc:
        raise SpaceError(
            f"space {where}: the fixed parameters are not valid together: {exc}"
        ) from None

    space = Space(
        preset=raw.get("preset", path.stem),
        method=method,
        samples=samples,
        seed=int(_get(raw, "seed")),
        mode=mode,
        pairing_seeds=pairing_seeds,
        parameters=specs,
        references=refs_path,
        num_levels=int(_get(raw, "num_levels")),
        second_order=bool(_get(raw, "second_order")),
        path=path,
        digest=hashlib.sha256(text.encode()).hexdigest(),
        _base=base,
    )
    if design is not None:
        space._cache["unit_design"] = _read_design(space, Path(design))
    space.points()  # every decoded point must be a valid config
    return space


def write_design(space: Space, path: str | Path) -> None:
    """Write the space's unit design to ``path`` (JSON, atomically), for :func:`load_space`.

    A sweep's chunks are separate processes, and drawing a Morris or Saltelli design
    imports SALib and pandas (about 0.6 CPU-s of a chunk's start-up, a fifth of a
    one-point chunk's). The workflow draws it once (rule ``sweep_design``) and every
    chunk reads it. JSON writes each float with its shortest round-trip repr, so the
    chunks decode exactly the points an in-process design gives. The file names the
    space file's SHA-256: a design is read only for the text it was drawn from.
    """
    unit = space.unit_design()
    record = {
        "format": DESIGN_FORMAT,
        "space": str(space.path) if space.path is not None else space.preset,
        "space_sha256": space.digest,
        "columns": space.varying,
        "rows": unit.tolist(),
    }
    atomic_write_text(path, json.dumps(record) + "\n")


def _read_design(space: Space, path: Path) -> NDArray[np.float64]:
    """Return the unit design of a design file, checked against ``space`` (:func:`write_design`)."""
    where = f"design file {str(path)!r}"
    try:
        record = json.loads(path.read_text())
    except OSError as exc:
        raise SpaceError(f"cannot read {where}: {exc.strerror}") from None
    except ValueError as exc:
        raise SpaceError(f"{where} is not valid JSON: {exc}") from None
    if not isinstance(record, dict) or record.get("format") != DESIGN_FORMAT:
        got = record.get("format") if isinstance(record, dict) else type(record).__name__
        raise SpaceError(f"{where}: format {got!r} is not allowed: must be {DESIGN_FORMAT}")
    if record.get("space_sha256") != space.digest:
        raise SpaceError(
            f"{where} was drawn for another text of space {space._where()}: "
            "draw it again (coal design, or rule sweep_design)"
        )
    n, d = space.n_points(), len(space.varying)
    try:
        unit = np.array(record["rows"], dtype=float)
    except (KeyError, TypeError, ValueError):
        unit = np.zeros(0)
    in_cube = unit.shape == (n, d) and bool(np.all((unit >= 0.0) & (unit <= 1.0)))
    if not in_cube or record.get("columns") != space.varying:
        raise SpaceError(
            f"{where}: rows are not allowed: must be {n} rows of the {d} columns "
            f"{space.varying} of space {space._where()}, in [0, 1]"
        )
    return unit


def chunk_ranges(path: str | Path, size: int) -> list[tuple[int, int]]:
    """Return ``(start, stop)`` of every chunk of a space file's design.

    A chunk is ``size`` consecutive points (the last one may be shorter), named by its
    half-open point range, so chunks of different sizes never share a name. The file is
    validated in full (:func:`load_space`).

    Raises
    ------
    SpaceError
        If the space file is not allowed, or ``size`` is not an integer >= 1.

    """
    if isinstance(size, bool) or not isinstance(size, int) or size < 1:
        raise SpaceError(f"chunk size {size!r} is not allowed: must be an integer >= 1")
    n = len(load_space(path).points())
    return [(a, min(a + size, n)) for a in range(0, n, size)]
