"""The experiment's parameters: one frozen, validated record.

The defaults live in ``coal/config/defaults.yaml`` and the allowed values in
``coal/config/schema.yaml``, both shipped inside the package (in the source
tree, ``src/coal/config/``). The Snakemake workflow
validates against the same schema, so the CLI and the workflow accept exactly
the same configurations.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml

Part = Literal["grid", "plant", "mpc", "loop", "bargaining", "report"]

__all__ = [
    "DEFAULTS_PATH",
    "PARTS",
    "SCHEMA_PATH",
    "SOLVER_KEYS",
    "Config",
    "ConfigError",
    "load_config",
    "load_schema",
    "parse_overrides",
]

_PACKAGE_DIR = resources.files("coal") / "config"
DEFAULTS_PATH = Path(str(_PACKAGE_DIR / "defaults.yaml"))
SCHEMA_PATH = Path(str(_PACKAGE_DIR / "schema.yaml"))


class ConfigError(ValueError):
    """A configuration value that is not allowed; the message names key, value and rule."""


#: The parts of the model that read a config key, one tag per :class:`Config` field:
#:
#: * ``grid``: the paper's network (:func:`coal.network.network_from_config`); a custom
#:   network replaces these keys;
#: * ``plant``: the dynamics of eq. (15), read by the network and every player's model;
#: * ``mpc``: a player's QP, eq. (2)-(4) and (9)-(11), and how it is solved;
#: * ``loop``: the closed loop (:func:`coal.simulate.simulate`);
#: * ``bargaining``: who merges and when (Sec. III; :mod:`coal.bargaining`), COO and CIR only;
#: * ``report``: what Table I prints from a run; no run reads it.
PARTS: tuple[Part, ...] = ("grid", "plant", "mpc", "loop", "bargaining", "report")


def _read_by(part: Part, **kwargs: Any) -> Any:
    """Return a dataclass field tagged with the part of the model that reads it."""
    return dataclasses.field(metadata={"part": part}, **kwargs)


@dataclass(frozen=True)
class Config:
    """Every parameter of one closed-loop experiment (Sec. V of the paper).

    The allowed values are the package's ``coal/config/schema.yaml`` (``coal keys``
    lists them); the reasons behind the defaults are in ``coal/config/defaults.yaml``
    (both in ``src/coal/config/``). Build instances with :func:`load_config` or
    :meth:`replace`, which validate; the constructor validates as well. Each field
    is tagged once with the part of the model that reads it (:data:`PARTS`); every
    list of keys "read by X" derives from the tags (:meth:`keys_read_by`).

    Attributes
    ----------
    grid_size
        G: the network is a G x G grid of storage nodes (the paper: 4); ``None``
        when the network is given (``coal run --network``, ``simulate(network=...)``).
    sampling_time
        Ts of eq. (15), time units per step.
    horizon
        Np, the prediction horizon of every MPC, in steps (eq. (3), (9)).
    state_weight
        Q = state_weight * I in eq. (2).
    input_weight
        R = input_weight * I in eq. (2).
    setpoint
        x-bar, the level every node is regulated to (the paper: 0.5).
    initial_state
        x(0) of every node (the paper: 0.25).
    input_max
        Common upper bound of every neighbour-to-neighbour flow and of the sink;
        ``None`` for none.
    source_max
        Upper bound of the pump from the source into the grid's top-left node;
        ``None`` for none.
    steps
        T, the length of the closed-loop simulation, in steps.
    bargaining_period
        Steps between two bargaining instants (Sec. III).
    coalition_lifetime
        Steps after its last merger at which a coalition dissolves into singletons.
    pairing
        How players are paired at a bargaining instant: ``'random'``,
        ``'imbalance'`` or ``'sequential'`` (:data:`coal.bargaining.PAIRINGS`).
    seed
        Seed of the random pairing.
    standing_chi
        chi_i of a standing player in eq. (8): ``'index'`` applies the cost index
        to the player itself, ``'zero'`` charges nothing.
    table_cost
        The accumulated cost Table I reports: ``'stage'`` (eq. (16) summed) or
        ``'stage_plus_chi'`` (adds the cooperation costs paid).
    polish
        Polish every interior-point solution on its active set (removes the
        sqrt(tol) leak through inactive flows).
    qp_backend
        How each player's QP data are built: ``'direct'`` (numpy, the default) or
        ``'cvxpy'`` (the readable reference formulation); the same data either way. A
        solver key: it is not part of the run's record (:meth:`to_dict`).

    """

    # Each field is tagged once with the part of the model that reads it (:data:`PARTS`).
    grid_size: int | None = _read_by("grid")
    sampling_time: float = _read_by("plant")
    horizon: int = _read_by("mpc")
    state_weight: float = _read_by("mpc")
    input_weight: float = _read_by("mpc")
    setpoint: float = _read_by("mpc")
    initial_state: float = _read_by("loop")
    input_max: float | None = _read_by("grid")
    source_max: float | None = _read_by("grid")
    steps: int = _read_by("loop")
    bargaining_period: int = _read_by("bargaining")
    coalition_lifetime: int = _read_by("bargaining")
    pairing: Literal["random", "imbalance", "sequential"] = _read_by("bargaining")
    seed: int = _read_by("bargaining")
    standing_chi: Literal["index", "zero"] = _read_by("bargaining")
    table_cost: Literal["stage", "stage_plus_chi"] = _read_by("report")
    polish: bool = _read_by("mpc")
    #: A solver key (:data:`SOLVER_KEYS`): how the QP data are built, not what they are.
    qp_backend: Literal["direct", "cvxpy"] = _read_by("mpc", default="direct")

    def __post_init__(self) -> None:
        validate_mapping(dataclasses.asdict(self))

    def to_dict(self) -> dict[str, Any]:
        """Return the experiment's physical record as a plain, JSON-serialisable dict.

        :data:`SOLVER_KEYS` are left out: they choose how the same QPs are solved, not
        which, so a record (and every artifact written from it) is the same whatever
        solver produced it.
        """
        return {k: v for k, v in dataclasses.asdict(self).items() if k not in SOLVER_KEYS}

    @classmethod
    def part_of(cls, key: str) -> Part:
        """Return the part of the model that reads config ``key`` (:data:`PARTS`).

        Raises
        ------
        ConfigError
            If ``key`` is not a config key.

        """
        for f in dataclasses.fields(cls):
            if f.name == key:
                part: Part = f.metadata["part"]
                return part
        allowed = ", ".join(f.name for f in dataclasses.fields(cls))
        raise ConfigError(f"unknown config key {key!r}; allowed keys: {allowed}")

    @classmethod
    def keys_read_by(cls, *parts: Part) -> tuple[str, ...]:
        """Return the config keys tagged with any of ``parts``, in field order.

        Raises
        ------
        ConfigError
            If a part is not one of :data:`PARTS`.

        """
        for part in parts:
            if part not in PARTS:
                raise ConfigError(
                    f"unknown model part {part!r}; allowed: {', '.join(repr(p) for p in PARTS)}"
                )
        return tuple(f.name for f in dataclasses.fields(cls) if f.metadata["part"] in parts)

    def replace(self, **changes: Any) -> Config:
        """Return a validated copy with ``changes`` applied."""
        merged = {**dataclasses.asdict(self), **changes}
        return _from_mapping(merged)


#: The JSON Schema keywords a property of ``schema.yaml`` may use. coal checks them itself
#: (``import jsonschema`` costs ~2.5 s of CPU through its optional format checkers, paid by
#: every workflow job); the Snakefile validates the same schema with jsonschema, and a test
#: checks that both accept and refuse the same values.
SUPPORTED_KEYWORDS = frozenset(
    {"description", "type", "enum", "minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"}
)


#: Keys that choose the solver route only (``solver_properties`` of ``schema.yaml``): optional,
#: with the default of :class:`Config`, and not part of :meth:`Config.to_dict`'s record.
SOLVER_KEYS = ("qp_backend",)


@functools.cache
def _schema() -> dict[str, Any]:
    with SCHEMA_PATH.open() as fh:
        schema: dict[str, Any] = yaml.safe_load(fh)
    if set(schema.get("solver_properties", {})) != set(SOLVER_KEYS):
        raise RuntimeError("schema solver_properties do not match coal.config.SOLVER_KEYS")
    for key, prop in {**schema["properties"], **schema["solver_properties"]}.items():
        extra = set(prop) - SUPPORTED_KEYWORDS
        if extra:
            raise RuntimeError(f"schema property {key!r} uses unsupported keywords {sorted(extra)}")
    return schema


def load_schema() -> dict[str, Any]:
    """Return (a copy of) the JSON Schema that every configuration must satisfy."""
    return copy.deepcopy(_schema())


def _is_type(value: Any, kind: str) -> bool:
    """JSON Schema's type test (booleans are not numbers; 10.0 is an integer)."""
    if kind == "null":
        return value is None
    if kind == "boolean":
        return isinstance(value, bool)
    if isinstance(value, bool):
        return False
    if kind == "integer":
        return isinstance(value, int) or (isinstance(value, float) and value.is_integer())
    if kind == "number":
        return isinstance(value, int | float)
    if kind == "string":
        return isinstance(value, str)
    raise RuntimeError(f"unsupported schema type {kind!r}")


def violation(value: Any, prop: Mapping[str, Any]) -> str | None:
    """Return what ``prop`` allows if ``value`` breaks it, else ``None``.

    Implements the keywords in :data:`SUPPORTED_KEYWORDS` as JSON Schema (draft
    2020-12) defines them: bounds apply to numbers only, so ``null`` passes them.
    """
    if "type" in prop:
        kinds = [prop["type"]] if isinstance(prop["type"], str) else list(prop["type"])
        if not any(_is_type(value, k) for k in kinds):
            names = [
                "null" if k == "null" else ("an " if k[0] in "aeiou" else "a ") + k for k in kinds
            ]
            return "must be " + " or ".join(names)
    if "enum" in prop and not any(type(value) is type(e) and value == e for e in prop["enum"]):
        return "must be one of " + ", ".join(repr(a) for a in prop["enum"])
    if isinstance(value, int | float) and not isinstance(value, bool):
        if "minimum" in prop and not value >= prop["minimum"]:
            return f"must be >= {prop['minimum']}"
        if "exclusiveMinimum" in prop and not value > prop["exclusiveMinimum"]:
            return f"must be > {prop['exclusiveMinimum']}"
        if "maximum" in prop and not value <= prop["maximum"]:
            return f"must be <= {prop['maximum']}"
        if "exclusiveMaximum" in prop and not value < prop["exclusiveMaximum"]:
            return f"must be < {prop['exclusiveMaximum']}"
    return None


def validate_mapping(values: Mapping[str, Any]) -> None:
    """Check a raw configuration mapping against the schema.

    Raises
    ------
    ConfigError
        On the first offending key, naming the key, its value and what is allowed.

    """
    required: Mapping[str, Any] = _schema()["properties"]
    props: Mapping[str, Any] = {**required, **_schema()["solver_properties"]}
    unknown = sorted(set(values) - set(props), key=str)  # YAML keys need not be strings
    if unknown:
        raise ConfigError(
            f"unknown config key {unknown[0]!r} (value {values[unknown[0]]!r}); "
            f"allowed keys: {', '.join(sorted(props))}"
        )
    missing = sorted(set(required) - set(values))  # solver keys are optional
    if missing:
        raise ConfigError(
            f"config key {missing[0]!r} is missing; {required[missing[0]]['description']}"
        )
    for key in props:  # schema order, so the first error is deterministic
        if key not in values:
            continue
        value = values[key]
        # JSON Schema lets NaN through every bound; the experiment never wants it.
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(
                f"config key {key!r} = {value!r} is not allowed: must be a finite number"
            )
        allowed = violation(value, props[key])
        if allowed is not None:
            raise ConfigError(
                f"config key {key!r} = {value!r} is not allowed: {allowed} "
                f"({props[key]['description']})"
            )


def _coerce(values: Mapping[str, Any]) -> dict[str, Any]:
    """Normalise validated values to the field types (e.g. 10.0 -> 10 for integers)."""
    out = dict(values)
    for f in dataclasses.fields(Config):
        if f.name not in out:  # an optional solver key: the field's default
            continue
        v = out[f.name]
        if f.type in ("int", "int | None") and isinstance(v, float):
            out[f.name] = int(v)
        elif f.type in ("float", "float | None") and isinstance(v, int) and not isinstance(v, bool):
            out[f.name] = float(v)
    return out


def _from_mapping(values: Mapping[str, Any]) -> Config:
    validate_mapping(values)
    return Config(**_coerce(values))


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        with path.open() as fh:
            data = yaml.safe_load(fh)
    except OSError as exc:
        raise ConfigError(f"cannot read config file {str(path)!r}: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file {str(path)!r} is not UTF-8 text: {exc.reason}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"config file {str(path)!r} is not valid YAML: {exc}") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(
            f"config file {str(path)!r} must hold a mapping of keys to values, "
            f"not a {type(data).__name__}"
        )
    return data


def _packaged_defaults() -> dict[str, Any]:
    """Return a fresh copy of ``defaults.yaml``, parsed once per version of the file.

    PyYAML's parser is pure Python (about 20 ms for this file), and a space file's
    validation builds a config for every value it checks (two dozen per space, most of
    a sweep chunk's start-up). The parse is keyed by the file's size and mtime, so an
    edited file is read again.
    """
    try:
        st = DEFAULTS_PATH.stat()
    except OSError as exc:
        raise ConfigError(
            f"cannot read config file {str(DEFAULTS_PATH)!r}: {exc.strerror}"
        ) from exc
    return copy.deepcopy(_parse_defaults(st.st_mtime_ns, st.st_size))


@functools.lru_cache(maxsize=1)
def _parse_defaults(mtime_ns: int, size: int) -> dict[str, Any]:
    return _read_yaml(DEFAULTS_PATH)


def parse_overrides(items: Iterable[str]) -> dict[str, Any]:
    """Parse ``KEY=VALUE`` strings; each VALUE is read as YAML (so ``null``, ``4``, ``0.5``).

    ``none`` and ``None`` are read as null too.

    Raises
    ------
    ConfigError
        If an item has no ``=`` or its value is not valid YAML.

    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"override {item!r} must have the form KEY=VALUE")
        try:
            # 'none' and 'None' are Python's spelling of null; YAML reads them as text.
            out[key.strip()] = None if raw.strip() in ("none", "None") else yaml.safe_load(raw)
        except yaml.YAMLError as exc:
            raise ConfigError(f"override {item!r}: value {raw!r} is not valid YAML") from exc
    return out


def load_config(
    path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> Config:
    """Build a validated :class:`Config`.

    Parameters
    ----------
    path
        Optional YAML file whose keys replace the packaged defaults. It may be
        partial; a full file (such as the one the workflow writes) also works.
    overrides
        Key/value pairs applied last, e.g. from ``coal run --set``.

    Returns
    -------
    Config
        The resolved, validated parameter set.

    """
    values = _packaged_defaults()
    if path is not None:
        values.update(_read_yaml(Path(path)))
    if overrides:
        values.update(overrides)
    return _from_mapping(values)
