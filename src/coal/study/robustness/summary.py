"""The robustness study's summary: every number in one record, as JSON and Markdown.

:func:`analyse` runs the whole study on a sweep's points (the sets, pinning,
claim fractions, sensitivity and verdicts of the sibling modules);
:func:`build_summary` gathers it into one plain record, written by
:func:`write_summary` as JSON (6 significant digits, byte-stable) and
Markdown (:func:`summary_markdown`, the README's robustness section between
:data:`README_START` and :data:`README_END`). The figures
(:mod:`.plots`) draw from the same record.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from coal.results import atomic_write_text
from coal.study.precision import rounded
from coal.study.robustness.points import CLAIMS, Points
from coal.study.robustness.sensitivity import Sensitivity, indices, influence, influence_text
from coal.study.robustness.sets import (
    ALPHA,
    MIN_SET_SIZE,
    N_PERMUTATIONS,
    NEAR_TOL,
    PINNED_STATISTIC,
    PRINTED_DIGITS,
    RELATIVE_TOL,
    SEED,
    closest_point,
    consistent_masks,
    pinning,
    pinning_text,
    tolerance_intervals,
)
from coal.study.robustness.verdicts import (
    CONFIDENCE,
    REFUTED_UPPER,
    ROBUST_LOWER,
    claim_fraction,
    fmt_level,
    level_name,
    pct,
    verdicts,
)
from coal.study.tables import Reference

__all__ = [
    "README_END",
    "README_START",
    "SETS",
    "SET_NAMES",
    "analyse",
    "build_summary",
    "check_aligned",
    "load_statements",
    "pinning_basis",
    "summary_markdown",
    "write_summary",
]

#: Markers between which the README carries the generated summary (laptop preset).
README_START = "<!-- robustness:start -->"
README_END = "<!-- robustness:end -->"


def build_summary(
    points: Points,
    references: Mapping[str, Reference],
    *,
    preset: str,
    method: str,
    parameters: Sequence[str],
    sens: Mapping[str, Sensitivity] | None,
    statements: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """Every number of the robustness study, as one JSON-serialisable dict.

    Parameters
    ----------
    points
        The sweep's rows.
    references
        Table I's published values (``load_references``).
    preset, method
        The sweep preset and its sampling method (for the record).
    parameters
        The design's varying parameters.
    sens
        :func:`~coal.study.robustness.sensitivity.indices` output, or ``None`` (no
        sensitivity design).
    statements
        Claim column -> the paper's claim in words.

    """
    masks = consistent_masks(points, references)
    everywhere = np.ones(len(points), dtype=bool)
    sets = {"whole_space": everywhere, **masks}
    # parameters fixed by the design cannot be pinned; derived ones (anchored
    # state_weight, source_max) vary with the design and are included, after it
    derived = [
        c for c in points.config_keys if c not in parameters and len(set(points[c].tolist())) > 1
    ]
    varying = [*parameters, *derived]
    status = points["status"]
    failures: dict[str, int] = {}
    for s in status[~points.ok].tolist():
        failures[str(s)] = failures.get(str(s), 0) + 1
    v = verdicts(
        points, masks["within_1pct"], parameters, sens, statements, near=masks["within_5pct"]
    )
    pins = {k: [pinning(points, p, m) for p in varying] for k, m in masks.items()}
    ranked = influence(sens)
    closest = closest_point(points)
    return {
        "study": "robustness of the conclusions of Sec. V (Fele, Maestre & Camacho, ACC 2015)",
        "preset": preset,
        "method": method,
        "n_points": len(points),
        "n_ok": int(points.ok.sum()),
        "failures": dict(sorted(failures.items())),
        "parameters": list(parameters),
        "thresholds": {
            "relative_tol": RELATIVE_TOL,
            "near_tol": NEAR_TOL,
            "printed_digits": PRINTED_DIGITS,
            "confidence": CONFIDENCE,
            "robust_lower": ROBUST_LOWER,
            "refuted_upper": REFUTED_UPPER,
            "min_set_size": MIN_SET_SIZE,
            "pinned_statistic": PINNED_STATISTIC,
            "alpha": ALPHA,
            "n_permutations": N_PERMUTATIONS,
        },
        "intervals": {
            k: {lbl: list(iv) for lbl, iv in ivs.items()}
            for k, ivs in tolerance_intervals(references).items()
        },
        "consistent_set": {
            k: {"n": int(m.sum()), "points": np.flatnonzero(m).tolist()} for k, m in masks.items()
        },
        "closest": None if closest is None else {"point": closest[0], "max_abs_err": closest[1]},
        "pinning": {k: [asdict(p) for p in ps] for k, ps in pins.items()},
        "claims": {
            c: {k: asdict(claim_fraction(points, c, m)) for k, m in sets.items()} for c in CLAIMS
        },
        "statements": dict(statements or {}),
        "sensitivity": None
        if sens is None
        else {k: {**asdict(s), "ranking": s.ranking()} for k, s in sens.items()},
        "influence": ranked,
        "verdicts": [asdict(x) for x in v],
        "findings": [
            pinning_text(pins["within_1pct"], int(masks["within_1pct"].sum()), closest),
            pinning_text(pins["within_5pct"], int(masks["within_5pct"].sum()), closest, NEAR_TOL),
            influence_text(ranked, method),
        ],
        "verdict": [x.sentence for x in v],
    }


def _clean(x: Any) -> Any:
    """Floats at the committed precision (:mod:`coal.study.precision`), NaN -> null."""
    if isinstance(x, float | np.floating):
        f = float(x)
        return None if not math.isfinite(f) else rounded(f)
    if isinstance(x, np.integer | np.bool_):
        return x.item()
    if isinstance(x, Mapping):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x


SET_NAMES = {
    "whole_space": "whole space",
    "within_5pct": "near: Table I within 5 %",
    "within_1pct": "Table I within 1 %",
    "printed": "Table I at printed precision",
}
#: The sets of the claims table and figure, from the widest to the narrowest.
SETS = ("whole_space", "within_5pct", "within_1pct", "printed")


def _interval(f: Mapping[str, Any]) -> str:
    if not f["n_evaluated"]:
        return "—"
    s = (
        f"{f['n_holds']}/{f['n_evaluated']} = {pct(f['fraction'])} "
        f"[{pct(f['low'])}, {pct(f['high'])}]"
    )
    unknown = f["n_failed"] + f["n_missing"]
    return s + (f" (+{unknown} failed)" if unknown else "")


def pinning_basis(summary: Mapping[str, Any]) -> str:
    """Return the set whose pinning the table and the figure show (``within_1pct`` or 5 %).

    The 1 % consistent set, or the near set when the 1 % set has fewer than
    :data:`~coal.study.robustness.sets.MIN_SET_SIZE` points (too few for a distribution).
    """
    n_set = summary["consistent_set"]["within_1pct"]["n"]
    return "within_1pct" if n_set >= MIN_SET_SIZE else "within_5pct"


def summary_markdown(summary: Mapping[str, Any]) -> str:
    """Render the summary as Markdown: consistent set, pinning, claims, sensitivity, verdict."""
    s = summary
    n = s["n_points"]
    cs = s["consistent_set"]
    pin_set = pinning_basis(s)
    fails = ", ".join(f"{v} × {k}" for k, v in s["failures"].items())
    lines = [
        f"Preset `{s['preset']}`: {n} points ({s['method']} design over "
        f"{len(s['parameters'])} parameters: {', '.join(s['parameters'])}); "
        f"{s['n_ok']} ran{'' if not fails else f', failed: {fails}'}.",
        "",
        f"**The consistent set.** {cs['within_1pct']['n']} of {n} points reproduce all four "
        f"Table I entries within {100 * s['thresholds']['relative_tol']:g} %, and "
        f"{cs['printed']['n']} at the printed precision (every entry rounds to the printed "
        f"{s['thresholds']['printed_digits']} digits); {cs['within_5pct']['n']} are near it "
        f"(every entry within {100 * s['thresholds']['near_tol']:g} %).",
        "",
        f"| Parameter | Whole space | Inside the {SET_NAMES[pin_set]} set | Distance (KS/TV) "
        "| p | Table I |",
        "|---|---|---|---:|---:|---|",
    ]
    for p in s["pinning"][pin_set]:
        if p["ordered"]:
            whole = f"{fmt_level(p['whole'][0])} – {fmt_level(p['whole'][1])}"
            inside = (
                "—"
                if p["inside"] is None
                else (f"{fmt_level(p['inside'][0])} – {fmt_level(p['inside'][1])}")
            )
        else:
            whole = ", ".join(f"{level_name(k)} ({v})" for k, v in p["whole"].items())
            inside = ", ".join(f"{level_name(k)} ({v})" for k, v in p["inside"].items() if v)
        stat = "—" if p["statistic"] is None else f"{p['statistic']:.2f}"
        pv = "—" if p["p_value"] is None else f"{p['p_value']:.3f}"
        lines.append(
            f"| `{p['parameter']}` | {whole} | {inside or '—'} | {stat} | {pv} | {p['verdict']} |"
        )
    lines += [
        "",
        "**The claims.** Points where the claim's margin is positive, with 95 % Wilson intervals; "
        "failed runs are counted apart, not dropped.",
        "",
        "| Claim | " + " | ".join(SET_NAMES[k] for k in SETS) + " |",
        "|---|" + "---|" * len(SETS),
    ]
    for c in CLAIMS:
        cells = [_interval(s["claims"][c][k]) for k in SETS]
        lines.append(f"| {c.split('_')[1]} | " + " | ".join(cells) + " |")
    sens = s["sensitivity"]
    lines += ["", "**Sensitivity.**"]
    if sens is None:
        lines.append(f"The {s['method']} design supports no global sensitivity analysis.")
    else:
        first = next(iter(sens.values()))
        index = "Morris mu*" if first["method"] == "morris" else "Sobol total index ST"
        groups = "trajectories" if first["method"] == "morris" else "samples"
        lines += [
            f"The three most influential parameters of each output by {index}, "
            f"± the half-width of SALib's 95 % bootstrap interval ({first['n_groups']} {groups}; "
            "groups with a failed point dropped):",
            "",
            "| Output | Most influential | Dropped |",
            "|---|---|---:|",
        ]
        conf_key = "mu_star_conf" if first["method"] == "morris" else "ST_conf"
        for out, x in sens.items():
            moved = [(p, v) for p, v in x["ranking"] if v > 0]
            conf = dict(zip(x["parameters"], x["indices"].get(conf_key, []), strict=False))
            top = ", ".join(
                f"`{p}` ({v:.3g} ± {conf[p]:.2g})"
                if conf.get(p) is not None
                else f"`{p}` ({v:.3g})"
                for p, v in moved[:3]
            ) or (x["note"] or "none: the output does not move")
            lines.append(f"| `{out}` | {top} | {x['n_dropped']} |")
    lines += ["", "**The verdict.**", ""]
    lines += [f"- {t}" for t in [*s["findings"], *s["verdict"]]]
    return "\n".join(lines) + "\n"


def write_summary(summary: Mapping[str, Any], json_path: str | Path, md_path: str | Path) -> None:
    """Write the summary as JSON (12 significant digits) and Markdown, each atomically."""
    atomic_write_text(json_path, json.dumps(_clean(summary), indent=1) + "\n")
    atomic_write_text(md_path, summary_markdown(_clean(summary)))


def load_statements(path: str | Path) -> dict[str, str]:
    """Claim column -> the claim in words, from the ``results/claims.json`` of rule ``claims``."""
    data = json.loads(Path(path).read_text())
    return {f"claim_{int(c['id'])}": str(c["statement"]) for c in data["claims"]}


class _SpaceLike(Protocol):
    preset: str
    method: str
    num_levels: int
    second_order: bool

    @property
    def varying(self) -> list[str]: ...

    def salib_problem(self) -> dict[str, Any]: ...

    def unit_design(self) -> NDArray[np.float64]: ...

    def points(self) -> list[dict[str, Any]]: ...


def _matches(csv_value: Any, value: Any) -> bool:
    if value is None:
        return str(csv_value) in ("", "None", "null", "nan")
    if isinstance(value, bool):  # the sweep writes booleans as true/false
        return str(csv_value).lower() == str(value).lower()
    if isinstance(value, str):
        return str(csv_value) == value
    try:
        return math.isclose(float(csv_value), float(value), rel_tol=1e-10, abs_tol=0.0)
    except (TypeError, ValueError):
        return False


def check_aligned(space: _SpaceLike, points: Points) -> None:
    """Check that row ``i`` of ``points`` is point ``i`` of the space's design.

    The sensitivity analysis pairs rows with design rows by position, so a
    shuffled or foreign ``points.csv`` would give wrong indices silently.

    Raises
    ------
    ValueError
        Naming the first point and parameter that differ, or the two sizes.

    """
    expected = space.points()
    if len(expected) != len(points):
        raise ValueError(
            f"points.csv has {len(points)} rows; the {space.preset!r} design has {len(expected)}"
        )
    for name in space.varying:
        col = points[name]
        for i, p in enumerate(expected):
            if not _matches(col[i], p[name]):
                raise ValueError(
                    f"points.csv row {i}: {name} = {col[i]!r}, "
                    f"the design's point {i} has {p[name]!r}"
                )


def analyse(
    space: _SpaceLike,
    points: Points,
    references: Mapping[str, Reference],
    statements: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """Run the whole study on a sweep's points: the sensitivity indices, :func:`build_summary`.

    Parameters
    ----------
    space
        The sweep's :class:`~coal.study.robustness.space.Space` (method, design, varying names).
    points
        Its ``points.csv`` (:func:`~coal.study.robustness.points.read_points`), checked by
        :func:`check_aligned`.
    references
        Table I's published values.
    statements
        Claim column -> the claim in words (:func:`load_statements`).

    """
    check_aligned(space, points)
    sens = indices(
        space.method,
        space.salib_problem(),
        space.unit_design()[points.design_index],  # each row's design row, by its index
        points,
        confidence=CONFIDENCE,
        seed=SEED,
        num_levels=space.num_levels,
        calc_second_order=space.second_order,
    )
    return build_summary(
        points,
        references,
        preset=space.preset,
        method=space.method,
        parameters=space.varying,
        sens=sens,
        statements=statements,
    )
