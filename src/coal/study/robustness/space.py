"""The parameter space of the robustness study: which unstated parameters vary, and how.

A space file (``config/sweep/*.yaml``, format in ``config/sweep.schema.yaml``)
names a sampling ``method``, its size ``samples``, and for any config key a
fixed value, a list of levels, or a range ``{low, high, log, integer}``. Every
key left out keeps its packaged default (``src/coal/config/defaults.yaml``).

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
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from coal.config import Config, ConfigError, load_config, load_schema, validate_mapping
from coal.study import precision

__all__ = [
    "DERIVED",
    "METHODS",
    "SCHEMA_FILE",
    "Levels",
    "Range",
    "Space",
    "SpaceError",
    "load_space",
]

#: The format of a space file (JSON Schema, shipped with the package).
SCHEMA_FILE = Path(__file__).with_name("sweep.schema.yaml")
#: Sampling methods. ``sobol_indices`` is another name for ``saltelli``.
METHODS: tuple[str, ...] = ("grid", "sobol", "lhs", "morris", "saltelli", "sobol_indices")
#: Keys that ``mode: anchored`` derives from ``steps`` (never sampled there).
DERIVED: tuple[str, ...] = ("state_weight", "source_max")
MODES: tuple[str, ...] = ("anchored", "free")
#: Default number of pairing seeds behind a ``pairing: random`` point.
DEFAULT_PAIRING_SEEDS = 10
_TOP_KEYS = frozenset(
    {
        "preset",
        "description",
        "method",
        "samples",
        "seed",
        "mode",
        "pairing_seeds",
        "references",
        "num_levels",
        "second_order",
        "parameters",
    }
)
_RANGE_KEYS = frozenset({"low", "high", "log", "integer"})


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
        Sampling method, one of :data:`METHODS` (``sobol_indices`` is stored as ``saltelli``).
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
        whatever its method.
        """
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


def _is_int(v: Any) -> bool:
    return not isinstance(v, bool) and (
        isinstance(v, int) or (isinstance(v, float) and v.is_integer())
    )


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _check_value(where: str, key: str, value: Any, base: Mapping[str, Any]) -> None:
    """Validate one value of ``key`` through coal.config (so the message names the key)."""
    try:
        load_config(overrides={**base, key: value})
    except ConfigError as exc:
        raise SpaceError(f"space {where}: parameters.{key}: {exc}") from None


def _parse_param(
    where: str, key: str, raw: Any, prop: Mapping[str, Any], base: Mapping[str, Any]
) -> Spec:
    kinds = [prop["type"]] if isinstance(prop.get("type"), str) else list(prop.get("type", []))
    integer = "integer" in kinds
    numeric = integer or "number" in kinds
    name = f"parameters.{key}"
    if isinstance(raw, list):
        if not raw:
            raise _fail(where, name, "is an empty list: give at least one level")
        for v in raw:
            if integer and not _is_int(v):
                raise _fail(where, name, f"has level {v!r}: {key} is an integer key")
            _check_value(where, key, v, base)
        levels = tuple(int(v) if integer else v for v in raw)
        if len(set(map(repr, levels))) != len(levels):
            raise _fail(where, name, f"repeats a level in {list(raw)!r}: levels must be distinct")
        return levels[0] if len(levels) == 1 else Levels(levels)
    if isinstance(raw, dict):
        extra = sorted(set(raw) - _RANGE_KEYS, key=str)
        if extra:
            raise _fail(
                where, name, f"has unknown range key {extra[0]!r}; allowed: low, high, log, integer"
            )
        if not numeric:
            raise _fail(where, name, "cannot be a range: it is not numeric; give a list of levels")
        for b in ("low", "high"):
            if b not in raw:
                raise _fail(
                    where, name, f"range needs {b!r} (a range is {{low, high, log, integer}})"
                )
            if not _is_num(raw[b]):
                raise _fail(
                    where, f"{name}.{b}", f"= {raw[b]!r} is not allowed: must be a finite number"
                )
        for flag in ("log", "integer"):
            if flag in raw and not isinstance(raw[flag], bool):
                raise _fail(
                    where,
                    f"{name}.{flag}",
                    f"= {raw[flag]!r} is not allowed: must be true or false",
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


def load_space(path: str | Path, references: str | Path | None = None) -> Space:
    """Read and validate a space file.

    Parameters
    ----------
    path
        The space YAML (format: ``config/sweep.schema.yaml``).
    references
        ``references.yaml`` to use instead of the file's ``references`` key
        (which is relative to the space file; default: ``references.yaml`` in
        the working directory).

    Returns
    -------
    Space
        The validated space.

    Raises
    ------
    SpaceError
        On the first offending key, naming it and what is allowed. Nothing is written.

    """
    path = Path(path)
    where = repr(str(path))
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise SpaceError(f"cannot read space file {where}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise SpaceError(f"space file {where} is not valid YAML: {exc}") from None
    if not isinstance(raw, dict):
        raise SpaceError(f"space file {where} must hold a mapping (method, samples, parameters)")
    unknown = sorted(set(raw) - _TOP_KEYS, key=str)
    if unknown:
        raise _fail(
            where, repr(unknown[0]), f"is not a space key; allowed: {', '.join(sorted(_TOP_KEYS))}"
        )

    method = raw.get("method")
    if method not in METHODS:
        raise _fail(
            where, "method", f"= {method!r} is not allowed: must be one of {', '.join(METHODS)}"
        )
    method = "saltelli" if method == "sobol_indices" else str(method)
    samples: Any = raw.get("samples")
    if not _is_int(samples) or int(samples) <= 0:
        raise _fail(where, "samples", f"= {samples!r} is not allowed: must be an integer > 0")
    samples = int(samples)
    if method in ("sobol", "saltelli") and samples & (samples - 1):
        raise _fail(
            where, "samples", f"= {samples} is not allowed: method {method} needs a power of 2"
        )
    seed = raw.get("seed", 0)
    if not _is_int(seed) or seed < 0:
        raise _fail(where, "seed", f"= {seed!r} is not allowed: must be an integer >= 0")
    mode = raw.get("mode", "anchored")
    if mode not in MODES:
        raise _fail(where, "mode", f"= {mode!r} is not allowed: must be one of {', '.join(MODES)}")
    num_levels = raw.get("num_levels", 6)
    if "num_levels" in raw and method != "morris":
        raise _fail(where, "num_levels", f"is a morris setting; method is {method}")
    if not _is_int(num_levels) or num_levels < 2:
        raise _fail(
            where, "num_levels", f"= {num_levels!r} is not allowed: must be an integer >= 2"
        )
    second_order = raw.get("second_order", False)
    if "second_order" in raw and method != "saltelli":
        raise _fail(where, "second_order", f"is a saltelli setting; method is {method}")
    if not isinstance(second_order, bool):
        raise _fail(
            where, "second_order", f"= {second_order!r} is not allowed: must be true or false"
        )

    ps = raw.get("pairing_seeds", DEFAULT_PAIRING_SEEDS)
    if _is_int(ps) and ps > 0:
        pairing_seeds = tuple(range(int(ps)))
    elif isinstance(ps, list) and ps and all(_is_int(s) and s >= 0 for s in ps):
        pairing_seeds = tuple(int(s) for s in ps)
        if len(set(pairing_seeds)) != len(pairing_seeds):
            raise _fail(where, "pairing_seeds", f"= {ps!r} is not allowed: seeds must be distinct")
    else:
        raise _fail(
            where,
            "pairing_seeds",
            f"= {ps!r} is not allowed: a count > 0 or a non-empty list of integers >= 0",
        )

    if references is not None:
        refs_path = Path(references)
    elif "references" in raw:
        if not isinstance(raw["references"], str):
            raise _fail(where, "references", "must be a path (text)")
        refs_path = path.parent / raw["references"]
    else:
        refs_path = Path("references.yaml")

    params = raw.get("parameters", {}) or {}
    if not isinstance(params, dict):
        raise _fail(where, "parameters", "must be a mapping of config keys to specs")
    props = load_schema()["properties"]
    bad = sorted((k for k in params if k not in props), key=str)
    if bad:
        raise _fail(
            where,
            f"parameters.{bad[0]}",
            f"is not a config key; allowed: {', '.join(sorted(props))}",
        )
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
    if mode == "anchored" and not refs_path.is_file():
        raise _fail(
            where, "references", f"= {str(refs_path)!r} is not a file (anchored mode needs it)"
        )

    preset = raw.get("preset", path.stem)
    if not isinstance(preset, str) or not preset:
        raise _fail(where, "preset", f"= {preset!r} is not allowed: must be a name")
    space = Space(
        preset=preset,
        method=method,
        samples=samples,
        seed=int(seed),
        mode=str(mode),
        pairing_seeds=pairing_seeds,
        parameters=specs,
        references=refs_path,
        num_levels=int(num_levels),
        second_order=second_order,
        path=path,
        _base=base,
    )
    space.points()  # every decoded point must be a valid config
    return space
